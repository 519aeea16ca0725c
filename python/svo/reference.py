"""The exact CPU reference of conservative voxelization, in double precision, for tests and
benchmarks (never used by the engine): every voxel whose closed box meets a triangle, found with
the separating-axis test (Akenine-Moller) on candidate voxels near each triangle's plane."""

from __future__ import annotations

import numpy as np

from . import _svo

HALF = 0.5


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


def _sat(v0, v1, v2, half=HALF) -> np.ndarray:
    """Boolean overlap of triangles (corners relative to the box centres, (K, 3) each) with boxes
    of half-size HALF. Zero axes (degenerate triangles) never separate, which keeps the test exact
    for segments and points."""
    ok = np.ones(len(v0), bool)
    for a in range(3):
        lo = np.minimum(np.minimum(v0[:, a], v1[:, a]), v2[:, a])
        hi = np.maximum(np.maximum(v0[:, a], v1[:, a]), v2[:, a])
        ok &= (lo <= half) & (hi >= -half)
    e = (v1 - v0, v2 - v1, v0 - v2)
    axes = [np.cross(e[0], e[1])]
    for f in e:
        zero = np.zeros(len(f))
        axes += [
            np.stack([zero, -f[:, 2], f[:, 1]], 1),
            np.stack([f[:, 2], zero, -f[:, 0]], 1),
            np.stack([-f[:, 1], f[:, 0], zero], 1),
        ]
    for ax in axes:
        p0, p1, p2 = (np.einsum("ij,ij->i", ax, v) for v in (v0, v1, v2))
        r = half * np.abs(ax).sum(axis=1)
        ok &= (np.minimum(np.minimum(p0, p1), p2) <= r) & (np.maximum(np.maximum(p0, p1), p2) >= -r)
    return ok


def _spans(lo, hi, resolution, grow=0.0):
    """First and last voxel index whose closed unit interval, grown by ``grow``, meets [lo, hi],
    clipped to the grid."""
    first = np.maximum(np.ceil(lo - grow) - 1, 0).astype(np.int64)
    last = np.minimum(np.floor(hi + grow), resolution - 1).astype(np.int64)
    return first, last


def _expand(counts):
    """Index of the owner of each of sum(counts) items, and each item's rank within its owner."""
    owner = np.repeat(np.arange(len(counts)), counts)
    starts = np.cumsum(counts) - counts
    return owner, np.arange(counts.sum()) - starts[owner]


def conservative_voxels(tris: np.ndarray, resolution: int, grow: float = 0.0, batch: int = 4_000_000) -> np.ndarray:
    """(K, 3) int64 sorted unique voxel coordinates meeting any triangle of ``tris`` (voxel units),
    each voxel's box grown by ``grow`` voxels on every side (0: the exact answer).

    Candidates: for each triangle, the columns of its bounding box along its dominant axis, and in
    each column only the voxels the triangle's plane can reach over that column."""
    tris = np.asarray(tris, np.float64)
    r = int(resolution)
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    degenerate = ~(np.abs(n).max(axis=1) > 0)
    ext = tris.max(axis=1) - tris.min(axis=1)
    axis = np.where(degenerate, np.argmin(ext, axis=1), np.argmax(np.abs(n), axis=1))
    perm = np.array([[1, 2, 0], [2, 0, 1], [0, 1, 2]])[axis]  # (u, v, w) axes per triangle
    lo, hi = tris.min(axis=1), tris.max(axis=1)
    edges = np.stack([tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 1], tris[:, 0] - tris[:, 2]], axis=1)
    emax2 = (edges**2).sum(axis=2).max(axis=1)
    ulp = 8 * np.finfo(np.float64).eps * (np.abs(tris).max(axis=(1, 2)) + 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth_err = np.where(degenerate, np.inf, 6.0 * emax2 * ulp / np.linalg.norm(n, axis=1))
    take = lambda a, k: np.take_along_axis(a, perm[:, k : k + 1], axis=1)[:, 0]  # noqa: E731
    u0, u1 = _spans(take(lo, 0), take(hi, 0), r, grow)
    v0, v1 = _spans(take(lo, 1), take(hi, 1), r, grow)
    nu, nv = np.maximum(u1 - u0 + 1, 0), np.maximum(v1 - v0 + 1, 0)
    ncol = nu * nv
    found = []
    # Process triangles in groups whose column counts fit one batch.
    csum = np.cumsum(ncol)
    group_start = 0
    while group_start < len(tris):
        base = csum[group_start - 1] if group_start else 0
        group_end = int(np.searchsorted(csum, base + batch, side="right"))
        group_end = max(group_end, group_start + 1)
        ids = np.arange(group_start, group_end)
        owner, rank = _expand(ncol[ids])
        t = ids[owner]
        cu = u0[t] + rank % nu[t]
        cv = v0[t] + rank // nu[t]
        nn = np.take_along_axis(n[t], perm[t], axis=1)
        p0 = np.take_along_axis(tris[t, 0], perm[t], axis=1)
        wlo, whi = take(lo, 2)[t], take(hi, 2)[t]
        plane = ~degenerate[t]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            wc = p0[:, 2] - (nn[:, 0] * (cu + 0.5 - p0[:, 0]) + nn[:, 1] * (cv + 0.5 - p0[:, 1])) / nn[:, 2]
            # Plus a bound of the depth error of a rounded normal (large only for slivers).
            halfw = (0.5 + grow) * (np.abs(nn[:, 0]) + np.abs(nn[:, 1])) / np.abs(nn[:, 2]) + depth_err[t]
        a = np.where(plane, np.maximum(wlo, wc - halfw), wlo)
        b = np.where(plane, np.minimum(whi, wc + halfw), whi)
        k0, k1 = _spans(a, b, r, grow)
        nk = np.maximum(k1 - k0 + 1, 0)
        col, kr = _expand(nk)
        uvw = np.stack([cu[col], cv[col], k0[col] + kr], axis=1)
        tt = t[col]
        # Back from (u, v, w) to (x, y, z).
        inv = np.argsort(perm[tt], axis=1)
        xyz = np.take_along_axis(uvw, inv, axis=1)
        c = xyz + 0.5
        keep = _sat(tris[tt, 0] - c, tris[tt, 1] - c, tris[tt, 2] - c, HALF + grow)
        found.append(xyz[keep])
        group_start = group_end
    if not found:
        return np.zeros((0, 3), np.int64)
    allv = np.concatenate(found)
    key = allv[:, 0] * r * r + allv[:, 1] * r + allv[:, 2]
    _, first = np.unique(key, return_index=True)
    return allv[first]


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
