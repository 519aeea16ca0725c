"""Batches of meshes: :func:`voxelize_many` and :func:`build_octree_many` voxelize (or build the
octree of) each mesh of a list on its own grid, in order, with progress over the whole list, a
bad mesh reported by its index (or its error returned in its place)."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import TypeVar

from .errors import ArgumentError, SvoError

T = TypeVar("T")

ERRORS = ("raise", "collect")


def _run(
    meshes: Iterable,
    one: Callable[[object, Callable[[str, float], None] | None], T],
    errors: str,
    progress: Callable[[str, float], None] | None,
) -> list[T | SvoError]:
    items = _items(meshes, errors)
    out: list[T | SvoError] = []
    for i, mesh in enumerate(items):
        # Each mesh's own stages report as its share of the whole list.
        inner = None
        if progress is not None:

            def inner(stage: str, fraction: float, i: int = i) -> None:
                progress(f"mesh {i + 1}/{len(items)}: {stage}", (i + min(max(fraction, 0.0), 1.0)) / len(items))

        try:
            out.append(one(mesh, inner))
        except ArgumentError:
            raise  # the call's arguments, not this mesh: every mesh would fail alike
        except SvoError as e:
            named = type(e)(f"mesh {i}: {e}")
            if errors == "raise":
                raise named from e
            out.append(named)
    if progress is not None:
        progress("done", 1.0)
    return out


def _items(meshes: Iterable, errors: str) -> list:
    if errors not in ERRORS:
        raise ArgumentError(f"errors must be one of {', '.join(ERRORS)}, not {errors!r}")
    if isinstance(meshes, (str, bytes)) or not isinstance(meshes, Iterable):
        raise ArgumentError(f"meshes must be a list of meshes (or paths), not {type(meshes).__name__}")
    return list(meshes)


def voxelize_many(
    meshes: Iterable,
    resolution: int,
    mode: str = "conservative",
    *,
    errors: str = "raise",
    progress: Callable[[str, float], None] | None = None,
) -> list:
    """:func:`svo.voxelize` of each of ``meshes`` (:class:`svo.Mesh`, ``trimesh.Trimesh`` or
    paths) at ``resolution``, each on its own grid (its bounding cube with the default margin),
    returned in order. The meshes are voxelized together, in as few GPU builds as fit (each
    mesh's grid in a slot of one octree): a result equals the single call's, voxel for voxel.
    A mesh that cannot be voxelized raises its error (an :class:`svo.SvoError` subclass) naming
    its index; with ``errors="collect"`` the error is returned in its place and the rest go on
    (bad arguments, such as the resolution, raise :class:`svo.ArgumentError` either way).
    ``progress(stage, fraction)`` covers the list."""
    import numpy as np

    from . import _svo
    from .voxels import Voxels, as_mesh, grid_arguments

    items = _items(meshes, errors)
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)):
        raise ArgumentError(f"resolution must be an integer, not {resolution!r}")
    mode, _, _ = grid_arguments(mode, None, None)
    out: list = [None] * len(items)
    ready = []
    for i, mesh in enumerate(items):
        try:
            ready.append((i, as_mesh(mesh)))
        except ArgumentError:
            raise
        except SvoError as e:
            out[i] = e
    results = _svo.voxelize_many([m for _, m in ready], int(resolution), mode, progress)
    for (i, _), r in zip(ready, results):
        if isinstance(r, ArgumentError):
            raise r  # the call's arguments, not this mesh: every mesh fails alike
        out[i] = r if isinstance(r, SvoError) else Voxels(
            r["coords"], r["colors"], r["normals"], r["coverage"], r["resolution"], r["origin"], r["size"],
            mode, r["fragments"], r["timings"],
        )  # fmt: skip
    for i, r in enumerate(out):
        if isinstance(r, SvoError):
            named = type(r)(f"mesh {i}: {r}")
            if errors == "raise":
                raise named from r
            out[i] = named
    if progress is not None:
        progress("done", 1.0)
    return out


def build_octree_many(
    meshes: Iterable,
    levels: int,
    mode: str = "conservative",
    *,
    errors: str = "raise",
    progress: Callable[[str, float], None] | None = None,
) -> list:
    """:func:`svo.build_octree` of each of ``meshes`` with ``2**levels`` voxels a side, each on its
    own grid, in order; errors and progress as in :func:`voxelize_many`."""
    from .octree import build_octree

    return _run(meshes, lambda m, p: build_octree(m, levels, mode, progress=p), errors, progress)
