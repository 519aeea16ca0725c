"""A quick look at voxels: an orthographic, z-buffered splat of every voxel as a shaded square,
done in numpy on the CPU (the GPU ray-cast view comes with the octree renderer)."""

from __future__ import annotations

import numpy as np


def _basis(azimuth: float, elevation: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    a, e = np.radians(azimuth), np.radians(elevation)
    forward = -np.array([np.cos(e) * np.sin(a), np.sin(e), np.cos(e) * np.cos(a)])
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return forward, right, up


def srgb(linear: np.ndarray) -> np.ndarray:
    """Linear [0, 1] -> sRGB-encoded uint8."""
    x = np.clip(linear, 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return np.round(s * 255.0).astype(np.uint8)


def render_voxels(voxels, width: int = 960, height: int = 720, azimuth: float = 35.0, elevation: float = 28.0):
    """(height, width, 3) uint8 sRGB picture of ``voxels`` seen from the given direction (degrees;
    y is up)."""
    forward, right, up = _basis(azimuth, elevation)
    img = np.empty((height, width, 3), np.float64)
    ramp = np.linspace(0.0, 1.0, height)[:, None]
    img[:] = (0.035 + 0.05 * ramp)[..., None] * np.array([0.9, 0.95, 1.1])
    if len(voxels) == 0:
        return srgb(img)
    c = voxels.centers()
    sx, sy, depth = c @ right, c @ up, c @ forward
    h = voxels.voxel_size
    span = max(np.ptp(sx), np.ptp(sy) * width / height, h) * 1.1
    scale = width / span
    px = (sx - (sx.min() + sx.max()) / 2) * scale + width / 2
    py = height / 2 - (sy - (sy.min() + sy.max()) / 2) * scale
    # A cube's silhouette is about |r|_1 voxel edges wide; splat squares that wide.
    half = max(0.5 * h * scale * np.abs(right).sum(), 0.5)
    radius = int(np.ceil(half))
    albedo = voxels.colors[:, :3].astype(np.float64) / 255.0
    n = voxels.normals.astype(np.float64)
    flat = np.linalg.norm(n, axis=1) < 0.5
    n[flat] = -forward
    light = np.array([-0.45, 0.8, 0.4])
    light /= np.linalg.norm(light)
    diffuse = np.clip(n @ light, 0.0, None)
    fill = np.clip(n @ -forward, 0.0, None)
    shade = albedo * (0.12 + 0.7 * diffuse + 0.25 * fill)[:, None]
    best_depth = np.full(height * width, np.inf)
    best = np.full(height * width, -1, np.int64)
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            if max(abs(dx), abs(dy)) > half + 0.5:
                continue
            x = np.floor(px + dx).astype(np.int64)
            y = np.floor(py + dy).astype(np.int64)
            ok = (x >= 0) & (x < width) & (y >= 0) & (y < height)
            pix = y[ok] * width + x[ok]
            d = depth[ok]
            ids = np.flatnonzero(ok)
            # Nearest voxel per pixel: sort by (pixel, depth) and keep each pixel's first.
            order = np.lexsort((d, pix))
            pix, d, ids = pix[order], d[order], ids[order]
            first = np.concatenate([[True], pix[1:] != pix[:-1]])
            pix, d, ids = pix[first], d[first], ids[first]
            closer = d < best_depth[pix]
            best_depth[pix[closer]] = d[closer]
            best[pix[closer]] = ids[closer]
    hit = best >= 0
    out = img.reshape(-1, 3)
    out[hit] = shade[best[hit]]
    # Darken depth discontinuities slightly so that voxel edges read.
    dmap = best_depth.reshape(height, width)
    edge = np.zeros((height, width), bool)
    finite = np.isfinite(dmap)
    jump = 0.6 * h
    edge[:, 1:] |= finite[:, 1:] & (np.abs(np.diff(np.where(finite, dmap, 1e30), axis=1)) > jump)
    edge[1:, :] |= finite[1:, :] & (np.abs(np.diff(np.where(finite, dmap, 1e30), axis=0)) > jump)
    out = out.reshape(height, width, 3)
    out[edge] *= 0.55
    return srgb(out)
