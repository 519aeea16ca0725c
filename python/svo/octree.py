"""The sparse voxel octree built on the GPU (Crassin & Green), and :func:`build_octree`."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from . import _svo
from .errors import ArgumentError
from .scene import Camera
from .voxels import Voxels, as_mesh, grid_arguments


class Octree:
    """A sparse voxel octree held on the GPU: a node pool of 2x2x2 tiles (one child pointer per
    node) and a brick pool, a 3D rgba8 texture of 3x3x3 node-centred bricks with shared borders, so
    that :meth:`sample` gets continuous values from the hardware trilinear filter.

    Level 0 is the root, level ``levels`` the leaves (``resolution = 2**levels`` voxels a side).
    Leaves hold the mean colour of their voxel fragments with opacity 1; interior values are box
    filtered (the mean of the 8 children, empty ones counting as zero). Colours are premultiplied
    by opacity.

    Attributes: ``levels``, ``resolution``, ``origin`` (3,) float32, ``size`` (the grid cube's
    edge), ``voxel_size``, ``level_nodes`` (occupied nodes per level), ``node_count``,
    ``brick_count`` (one brick per occupied non-leaf node), ``memory_bytes`` (GPU bytes of the node
    pool and the brick texture), ``fragments``, and ``timings``: GPU milliseconds in the seed
    paper's breakdown (``fragment_list``, ``flag``, ``create``, ``init``, ``octree``, ``write``,
    ``mipmap``, ``total``) and ``wall``.
    """

    def __init__(self, handle):
        self._h = handle
        self._levels = None

    levels = property(lambda self: self._h.levels)
    resolution = property(lambda self: 1 << self._h.levels)
    origin = property(lambda self: np.asarray(self._h.origin, np.float32))
    size = property(lambda self: float(self._h.size))
    voxel_size = property(lambda self: self.size / self.resolution)
    level_nodes = property(lambda self: list(self._h.level_nodes))
    node_count = property(lambda self: int(sum(self._h.level_nodes)))
    brick_count = property(lambda self: int(self._h.brick_count))
    memory_bytes = property(lambda self: int(self._h.memory_bytes))
    fragments = property(lambda self: int(self._h.fragments))
    timings = property(lambda self: dict(self._h.timings))

    def __repr__(self) -> str:
        return (
            f"Octree({self.levels} levels, {self.resolution}^3, {self.level_nodes[-1]} leaves, "
            f"{self.node_count} nodes, {self.memory_bytes / 2**20:.1f} MiB)"
        )

    def level_coords(self, level: int) -> np.ndarray:
        """(K, 3) uint32 coordinates (in that level's 2**level grid) of the occupied nodes of
        ``level``, sorted by (x, y, z)."""
        if isinstance(level, bool) or not isinstance(level, (int, np.integer)) or not 0 <= level <= self.levels:
            raise ArgumentError(f"level must be an integer from 0 to {self.levels}, not {level!r}")
        if self._levels is None:
            self._levels = self._h.level_coords()
        return self._levels[int(level)]

    def leaf_coords(self) -> np.ndarray:
        """(K, 3) uint32 voxel coordinates of the leaves, sorted by (x, y, z)."""
        return self.level_coords(self.levels)

    def sample(self, points, lod: float = 0.0) -> np.ndarray:
        """(P, 4) float32 premultiplied RGBA at world ``points`` (P, 3), through the brick pool's
        hardware trilinear filter, in one GPU dispatch. ``lod`` 0 is the finest level, ``lod`` k
        the level ``levels - k``; a fractional lod blends the two levels around it. Points outside
        the grid or in empty nodes give zero."""
        try:
            pts = np.ascontiguousarray(np.asarray(points, np.float32).reshape(-1, 3))
            lod = float(lod)
        except (TypeError, ValueError):
            raise ArgumentError("points must be (P, 3) numbers and lod a number") from None
        if not np.isfinite(pts).all():
            raise ArgumentError("points must be finite")
        if not np.isfinite(lod) or lod < 0:
            raise ArgumentError(f"lod must be a finite number >= 0, not {lod}")
        return self._h.sample(pts, lod)

    def bricks(self) -> np.ndarray:
        """The brick texture read back, (D, H, W, 4) uint8 indexed [z, y, x]."""
        return self._h.bricks()

    def nodes(self) -> np.ndarray:
        """The node pool read back, (tiles, 8) uint32: bit 31 occupied, bits 0-30 the child tile
        (at the leaves: the voxel's index during the build). Tile 0 holds only the root (word 0)."""
        return self._h.nodes()

    def default_camera(self) -> Camera:
        """The camera :meth:`render` uses by default: outside the grid, looking at its centre."""
        eye, target, up, fov = self._h.default_camera()
        return Camera(eye, target, up, fov)

    def render(
        self, width: int = 512, height: int = 512, camera: Camera | None = None, level: int | None = None
    ) -> np.ndarray:
        """Ray-casts the octree on the GPU: one primary ray per pixel through the node pool to the
        first leaf, shaded by its brick colour and the filtered opacity's normal. Returns
        (height, width, 3) float32 linear RGB, row 0 at the top. ``camera``: an
        :class:`svo.Camera` (default: :meth:`default_camera`; ``dataclasses.replace`` of it
        changes a part). ``level`` (1 to :attr:`levels`; default the leaves): draw that level's
        occupied nodes instead, each as its cube in its MIP-mapped colour."""
        if level is not None and (
            isinstance(level, bool) or not isinstance(level, (int, np.integer)) or not 1 <= level <= self.levels
        ):
            raise ArgumentError(f"level must be an integer from 1 to {self.levels}, not {level!r}")
        cam = self.default_camera() if camera is None else camera
        if not isinstance(cam, Camera):
            raise ArgumentError(f"camera must be an svo.Camera, not {type(cam).__name__}")
        for name, v in (("width", width), ("height", height)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ArgumentError(f"{name} must be a positive integer, not {v!r}")
        img = self._h.render_voxels(int(width), int(height), cam, None if level is None else int(level))
        return img[..., :3]

    def save(self, path: str | os.PathLike) -> Path:
        """Writes the octree to ``path`` in svo's versioned binary format (header, node pool,
        brick texture, CRC-32; see ``crates/svo_core/src/octree/format.rs``)."""
        path = Path(path)
        self._h.save(path)
        return path


def build_octree(
    mesh: object,
    levels: int,
    mode: str = "conservative",
    origin=None,
    size: float | None = None,
    progress: Callable[[str, float], None] | None = None,
    *,
    out: str | os.PathLike | None = None,
    tile_levels: int | None = None,
    memory_limit: int | str | None = None,
):
    """Builds the sparse voxel octree of ``mesh`` (an :class:`svo.Mesh`, a ``trimesh.Trimesh``
    or a path) with ``2**levels`` voxels a side, entirely on the GPU: the rasterizer's voxel
    fragment list, then top-down per level flag / create / init (indirect dispatches), the leaves
    merged from the fragments, interior nodes MIP-mapped bottom-up, and the brick pool written.
    ``mode``, ``origin`` and ``size`` are as in :func:`svo.voxelize`.

    ``mesh`` may also be :class:`svo.Voxels` of a ``2**levels`` grid (from :func:`svo.voxelize` or
    built by hand): each voxel is then one fragment, and the grid is the voxels' own.

    **Out of core**: with ``out=`` the octree is built tile by tile into that file and an
    :class:`svo.OctreeFile` (its metadata) is returned. Tiles are ``2**tile_levels`` voxels a
    side, or the largest whose estimated build fits ``memory_limit`` (bytes, or a size such as
    ``"4GiB"``: GPU and host memory of one tile's build, beyond the mesh itself); a limit too small
    for even 16^3 tiles raises :class:`svo.OutOfMemoryError` naming the smallest that works.
    :func:`load_octree` reads the file back (whole, to fewer levels, or a region); loaded whole it
    equals this function's in-core octree in every node, value and brick texel."""
    if isinstance(levels, bool) or not isinstance(levels, (int, np.integer)):
        raise ArgumentError(f"levels must be an integer, not {levels!r}")
    if out is None and (tile_levels is not None or memory_limit is not None):
        raise ArgumentError("tile_levels and memory_limit tile a build into a file: pass out= as well")
    if isinstance(mesh, Voxels):
        if origin is not None or size is not None or out is not None:
            raise ArgumentError("the voxels define the grid: do not pass origin, size or out with Voxels")
        return Octree(_svo.build_octree_from_voxels(mesh, int(levels)))
    mesh = as_mesh(mesh)
    mode, origin, size = grid_arguments(mode, origin, size)
    if out is not None:
        from .tiled import build_tiled

        return build_tiled(mesh, levels, out, mode, origin, size, tile_levels, memory_limit, progress)
    handle = _svo.build_octree(mesh, int(levels), mode, origin, size, progress)
    return Octree(handle)


def load_octree(path: str | os.PathLike, max_levels: int | None = None, region=None) -> Octree:
    """Loads an octree written by :meth:`Octree.save` or built into a file
    (``build_octree(..., out=...)``); a truncated or corrupt file raises
    :class:`svo.FormatError`, a missing one :class:`svo.FileError`.

    A tiled file may be loaded in part: ``max_levels=N`` loads levels 0..N only (an octree of N
    levels of the same scene whose finest nodes keep their MIP-mapped values: its nodes, values
    and bricks equal the full octree's levels 0..N; levels above the file's tiles are MIP-mapped
    from the tiles' roots on the GPU), ``region=(lo, hi)`` (world-space corners) the tiles that box meets, with one tile
    around them: nodes at and below the tiles' level inside the region equal the whole octree's.
    The bricks are written on the GPU from the nodes loaded."""
    path = Path(path)
    if max_levels is not None:
        if (
            isinstance(max_levels, bool)
            or not isinstance(max_levels, (int, np.integer))
            or not 1 <= max_levels < 1 << 31
        ):
            raise ArgumentError(f"max_levels must be a positive integer, not {max_levels!r}")
        max_levels = int(max_levels)
    if region is not None:
        from .tiled import region_arg

        region = region_arg(region)
    return Octree(_svo.load_octree(path, max_levels, region))
