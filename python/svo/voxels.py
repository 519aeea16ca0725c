"""Sparse voxelization through the GPU rasterizer, and the :class:`Voxels` it returns."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from . import _svo
from ._args import number, vec3
from .errors import ArgumentError
from .mesh import Mesh, load_mesh

MODES = ("thin", "conservative")


class Voxels:
    """The occupied voxels of a grid, one row each, sorted by (x, y, z).

    Voxel ``(i, j, k)`` is the closed box ``origin + voxel_size * [i, i+1] x [j, j+1] x [k, k+1]``.

    Attributes: ``coords`` (K, 3) uint32; ``colors`` (K, 4) uint8, the mean colour of the voxel's
    fragments; ``normals`` (K, 3) float32, their normalised mean face normal; ``coverage`` (K,)
    float32, the fraction of the standard 4x MSAA sample positions of the voxel's pixel (in each
    triangle's dominant projection) that its triangles cover, 0 where they only graze the pixel;
    ``resolution``; ``origin``
    (3,) float32; ``size`` (the grid cube's edge); ``voxel_size``; ``mode``; ``fragments``, the
    voxel fragments the rasterizer emitted; ``timings``, GPU milliseconds per stage from timestamp
    queries plus ``total`` (their sum) and ``wall`` (the whole call).
    """

    def __init__(self, coords, colors, normals, coverage, resolution, origin, size, mode, fragments=0, timings=None):
        self.coords = np.ascontiguousarray(coords, dtype=np.uint32).reshape(-1, 3)
        self.colors = np.ascontiguousarray(colors, dtype=np.uint8).reshape(-1, 4)
        self.normals = np.ascontiguousarray(normals, dtype=np.float32).reshape(-1, 3)
        self.coverage = np.ascontiguousarray(coverage, dtype=np.float32).reshape(-1)
        self.resolution = int(resolution)
        self.origin = np.asarray(origin, dtype=np.float32).reshape(3)
        self.size = float(size)
        self.mode = mode
        self.fragments = int(fragments)
        self.timings = dict(timings or {})

    @property
    def voxel_size(self) -> float:
        return self.size / self.resolution

    def __len__(self) -> int:
        return len(self.coords)

    def __repr__(self) -> str:
        return f"Voxels({len(self)} voxels, {self.resolution}^3, {self.mode})"

    def centers(self) -> np.ndarray:
        """(K, 3) float64 world-space voxel centres."""
        return self.origin.astype(np.float64) + (self.coords + 0.5) * self.voxel_size

    def linear_indices(self) -> np.ndarray:
        """(K,) int64 index x + R * (y + R * z) of each voxel (a set key, not a dense array)."""
        c = self.coords.astype(np.int64)
        r = self.resolution
        return c[:, 0] + r * (c[:, 1] + r * c[:, 2])

    def save(self, path: str | os.PathLike) -> Path:
        """Writes ``.npz`` (every array), ``.ply`` (a coloured point per voxel), ``.binvox`` or
        ``.png`` (a shaded picture), chosen by the file's suffix."""
        from . import io

        return io.save(self, path)


def as_mesh(mesh) -> Mesh:
    """A :class:`Mesh` from an svo.Mesh, a ``trimesh.Trimesh`` or a path."""
    if isinstance(mesh, (str, os.PathLike)):
        return load_mesh(mesh)
    if isinstance(mesh, Mesh):
        return mesh
    try:
        import trimesh
    except ImportError:  # pragma: no cover - trimesh is a dependency
        trimesh = None
    if trimesh is not None and isinstance(mesh, trimesh.Trimesh):
        return Mesh.from_trimesh(mesh)
    raise ArgumentError(f"mesh must be an svo.Mesh, a trimesh.Trimesh or a path, not {type(mesh).__name__}")


def grid_arguments(mode, origin, size):
    """Checked ``mode``, ``origin`` (a 3-tuple or None) and ``size`` (a float or None)."""
    if mode not in MODES:
        raise ArgumentError(f"mode must be one of {MODES}, not {mode!r}")
    if origin is not None:
        origin = vec3(origin, "origin")
    if size is not None:
        size = number(size, "size")
    return mode, origin, size


def voxelize(
    mesh,
    resolution: int,
    mode: str = "conservative",
    origin=None,
    size: float | None = None,
    progress: Callable[[str, float], None] | None = None,
) -> Voxels:
    """Voxelizes ``mesh`` (a :class:`Mesh`, a ``trimesh.Trimesh`` or a path) into a ``resolution``^3
    grid, on the GPU, in one pass of the hardware rasterizer.

    ``mode="conservative"`` returns every voxel whose closed box meets a triangle; ``"thin"`` the
    voxels whose three axis-aligned centre lines a triangle crosses (rasterization at pixel centres
    along the dominant axis plus the other two axes), a 6-separating subset: a closed mesh gives a
    watertight shell. The grid is the cube at ``origin`` with edge
    ``size``; by default the mesh's bounding cube with 1.5 voxels of margin on each side.
    ``progress(stage, fraction)`` is called as the work advances.
    """
    mesh = as_mesh(mesh)
    mode, origin, size = grid_arguments(mode, origin, size)
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)):
        raise ArgumentError(f"resolution must be an integer, not {resolution!r}")
    out = _svo.voxelize(mesh, int(resolution), mode, origin, size, progress)
    return Voxels(
        out["coords"],
        out["colors"],
        out["normals"],
        out["coverage"],
        out["resolution"],
        out["origin"],
        out["size"],
        mode,
        out["fragments"],
        out["timings"],
    )
