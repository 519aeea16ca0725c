"""The exact CPU reference of conservative voxelization, in double precision, for tests and
benchmarks (never used by the engine): every voxel whose closed box meets a triangle, found with
the separating-axis test (Akenine-Moller) on candidate voxels near each triangle's plane (the
core's ``svo_core::reference``, one copy for the Rust and the Python tests)."""

from __future__ import annotations

import numpy as np

from . import _svo


def to_voxel_space(vertices, faces, origin, size, resolution) -> np.ndarray:
    """(M, 3, 3) float64 triangle corners in voxel units."""
    v = (np.asarray(vertices, np.float64) - np.asarray(origin, np.float64)) * (resolution / float(size))
    return v[np.asarray(faces, np.int64)]


def eps(resolution: int) -> float:
    """The GPU's conservative tolerance in voxels (the core's ``conservative_eps``, the shaders'
    grid.eps). To absorb float32 rounding it may add voxels that come within twice this distance
    of a triangle without touching it (once for the grown box, once for the bound of the plane's
    depth error)."""
    return float(_svo.conservative_eps(int(resolution)))


def conservative_voxels(tris: np.ndarray, resolution: int, grow: float = 0.0) -> np.ndarray:
    """(K, 3) int64 sorted unique voxel coordinates meeting any triangle of ``tris`` ((M, 3, 3),
    voxel units), each voxel's box grown by ``grow`` voxels on every side (0: the exact answer).
    The core's reference (``svo_core::reference``, double precision): the separating-axis test
    on the candidate voxels of each triangle's columns along its dominant axis that its plane
    can reach."""
    tris = np.ascontiguousarray(tris, np.float64).reshape(-1, 3, 3)
    return _svo.reference_voxels(tris, int(resolution), float(grow))


def mesh_reference(mesh, resolution: int, origin, size, grow: float = 0.0) -> np.ndarray:
    """Reference voxels of an :class:`svo.Mesh` on the given grid."""
    tris = to_voxel_space(mesh.vertices, mesh.faces, origin, size, resolution)
    return conservative_voxels(tris, resolution, grow)


def keys(coords: np.ndarray, resolution: int) -> np.ndarray:
    """Set keys of voxel coordinates."""
    c = np.asarray(coords, np.int64)
    return (c[:, 0] * resolution + c[:, 1]) * resolution + c[:, 2]


def compare(gpu_coords: np.ndarray, ref_coords: np.ndarray, resolution: int) -> tuple[int, int]:
    """(missed, extra): reference voxels the GPU lacks, GPU voxels the reference lacks."""
    g, r = keys(gpu_coords, resolution), keys(ref_coords, resolution)
    return int(np.setdiff1d(r, g, assume_unique=True).size), int(np.setdiff1d(g, r, assume_unique=True).size)


# --- The octree's values (CPU reference of svo.Octree, dense, for small levels only) ---------


def octree_values(coords, colors, levels: int) -> list[np.ndarray]:
    """Premultiplied RGBA of every level as dense float64 arrays ``V[d]`` of shape (2^d,)*3 + (4,),
    indexed [x, y, z]: leaves hold their colour / 255 with opacity 1, each coarser level the mean of
    its 2x2x2 children (empty ones zero)."""
    r = 1 << levels
    v = np.zeros((r, r, r, 4))
    c = np.asarray(coords, np.int64)
    v[c[:, 0], c[:, 1], c[:, 2], :3] = np.asarray(colors, np.float64)[:, :3] / 255.0
    v[c[:, 0], c[:, 1], c[:, 2], 3] = 1.0
    out = [v]
    while r > 1:
        r //= 2
        out.append(out[-1].reshape(r, 2, r, 2, r, 2, 4).mean(axis=(1, 3, 5)))
    return out[::-1]


def brick_lattice(values: np.ndarray) -> np.ndarray:
    """The brick texels of one level: at each corner of its voxels, the mean of the 2x2x2 voxels
    around it (zero outside), shape (2^d + 1,)*3 + (4,)."""
    p = np.pad(values, ((1, 1), (1, 1), (1, 1), (0, 0)))
    s = sum(
        p[i : i + p.shape[0] - 1, j : j + p.shape[1] - 1, k : k + p.shape[2] - 1]
        for i in (0, 1)
        for j in (0, 1)
        for k in (0, 1)
    )
    return s / 8.0


def trilinear(lattice: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Trilinear interpolation of a lattice (values at integer points) at points q (P, 3)."""
    n = np.array(lattice.shape[:3]) - 1
    i0 = np.clip(np.floor(q).astype(np.int64), 0, n - 1)
    f = q - i0
    out = 0.0
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                w = (
                    (f[:, 0] if dx else 1 - f[:, 0])
                    * (f[:, 1] if dy else 1 - f[:, 1])
                    * (f[:, 2] if dz else 1 - f[:, 2])
                )
                out = out + w[:, None] * lattice[i0[:, 0] + dx, i0[:, 1] + dy, i0[:, 2] + dz]
    return out


def octree_sample(values: list[np.ndarray], u: np.ndarray, level: int, quantize: bool = True) -> np.ndarray:
    """What :meth:`svo.Octree.sample` returns for level ``level`` (1 ..= L) at points ``u`` given
    in finest-voxel units: trilinear interpolation of that level's brick lattice (quantised to
    8 bits as the texture stores it), zero where the node of level - 1 holding the point is empty
    or the point lies outside the grid."""
    levels = len(values) - 1
    r = 1 << levels
    u = np.asarray(u, np.float64)
    lattice = brick_lattice(values[level])
    if quantize:
        lattice = np.round(lattice * 255.0) / 255.0
    out = trilinear(lattice, u / (1 << (levels - level)))
    inside = np.all((u >= 0) & (u < r), axis=1)
    parent = np.clip(np.floor(u / (1 << (levels - level + 1))).astype(np.int64), 0, (1 << (level - 1)) - 1)
    occupied = values[level - 1][parent[:, 0], parent[:, 1], parent[:, 2], 3] > 0
    out[~(inside & occupied)] = 0.0
    return out
