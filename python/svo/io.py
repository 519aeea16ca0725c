"""Writing voxels: .npz, .ply (binary, a point per voxel), .binvox (run-length, written from the
sparse voxels without a dense grid) and .png (a shaded picture)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import _svo
from .errors import ArgumentError, FileError

SUFFIXES = (".npz", ".ply", ".binvox", ".png")


def save(voxels, path: str | os.PathLike) -> Path:
    p = Path(path)
    suffix = p.suffix.lower()
    writers = {".npz": write_npz, ".ply": write_ply, ".binvox": write_binvox, ".png": write_png}
    if suffix not in writers:
        raise ArgumentError(f"{p}: unknown output type {suffix!r}; use one of {', '.join(SUFFIXES)}")
    try:
        writers[suffix](voxels, p)
    except OSError as e:
        raise FileError(f"{p}: cannot write ({e.strerror or e})") from e
    return p


def _decimal(x) -> str:
    """A plain decimal for a header: ``repr`` of numpy 2's scalars is ``np.float32(...)``, which
    readers cannot parse. The float64 repr of a float32 value reads back as that value exactly."""
    return repr(float(x))


def write_npz(voxels, path: Path) -> None:
    np.savez_compressed(
        path,
        coords=voxels.coords,
        colors=voxels.colors,
        normals=voxels.normals,
        coverage=voxels.coverage,
        resolution=np.int64(voxels.resolution),
        origin=voxels.origin,
        voxel_size=np.float64(voxels.voxel_size),
    )


def write_ply(voxels, path: Path) -> None:
    k = len(voxels)
    rec = np.empty(
        k,
        dtype=[
            ("x", "<f4"), ("y", "<f4"), ("z", "<f4"),
            ("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4"),
            ("red", "u1"), ("green", "u1"), ("blue", "u1"), ("alpha", "u1"),
        ],
    )  # fmt: skip
    c = voxels.centers()
    rec["x"], rec["y"], rec["z"] = c[:, 0], c[:, 1], c[:, 2]
    rec["nx"], rec["ny"], rec["nz"] = voxels.normals.T
    rec["red"], rec["green"], rec["blue"], rec["alpha"] = voxels.colors.T
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"comment svo voxels resolution {voxels.resolution} voxel_size {_decimal(voxels.voxel_size)}\n"
        f"element vertex {k}\n"
        "property float x\nproperty float y\nproperty float z\n"
        "property float nx\nproperty float ny\nproperty float nz\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n"
        "end_header\n"
    )
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(rec.tobytes())


def binvox_runs(voxels) -> np.ndarray:
    """binvox's (value, count) byte pairs, from the sorted occupied indices (x slowest, then z,
    then y), without allocating the dense grid."""
    r = voxels.resolution
    c = voxels.coords.astype(np.int64)
    idx = np.unique(c[:, 0] * r * r + c[:, 2] * r + c[:, 1])
    total = r**3
    # Runs of consecutive occupied indices, and the empty gaps around them.
    breaks = np.flatnonzero(np.diff(idx) != 1) + 1
    starts = idx[np.concatenate([[0], breaks])] if len(idx) else np.zeros(0, np.int64)
    ends = idx[np.concatenate([breaks - 1, [len(idx) - 1]])] + 1 if len(idx) else np.zeros(0, np.int64)
    seg_start = np.concatenate([[0], ends])
    seg_end = np.concatenate([starts, [total]])
    values = np.concatenate([np.zeros(len(seg_start), np.uint8), np.ones(len(starts), np.uint8)])
    lengths = np.concatenate([seg_end - seg_start, ends - starts])
    order = np.argsort(np.concatenate([seg_start, starts]), kind="stable")
    values, lengths = values[order], lengths[order]
    keep = lengths > 0
    values, lengths = values[keep], lengths[keep]
    # binvox counts are bytes: split long runs into 255s.
    pieces = (lengths + 254) // 255
    vals = np.repeat(values, pieces)
    counts = np.full(len(vals), 255, np.int64)
    last = np.cumsum(pieces) - 1
    counts[last] = lengths - 255 * (pieces - 1)
    return np.stack([vals, counts.astype(np.uint8)], axis=1).ravel()


def write_binvox(voxels, path: Path) -> None:
    r = voxels.resolution
    t = " ".join(_decimal(v) for v in voxels.origin)
    header = f"#binvox 1\ndim {r} {r} {r}\ntranslate {t}\nscale {_decimal(voxels.size)}\ndata\n"
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(binvox_runs(voxels).tobytes())


def read_binvox_indices(path: str | os.PathLike) -> tuple[int, np.ndarray]:
    """(resolution, occupied (x, y, z) coords) of a binvox file; for round-trip tests."""
    data = Path(path).read_bytes()
    end = data.index(b"data\n") + 5
    dims = [line for line in data[:end].decode().splitlines() if line.startswith("dim")][0]
    r = int(dims.split()[1])
    pairs = np.frombuffer(data[end:], np.uint8).reshape(-1, 2).astype(np.int64)
    stops = np.cumsum(pairs[:, 1])
    starts = stops - pairs[:, 1]
    occ = [np.arange(s, e) for v, s, e in zip(pairs[:, 0], starts, stops) if v]
    idx = np.concatenate(occ) if occ else np.zeros(0, np.int64)
    x, rem = np.divmod(idx, r * r)
    z, y = np.divmod(rem, r)
    return r, np.stack([x, y, z], axis=1)


def write_png(voxels, path: Path) -> None:
    from . import _svo
    from .preview import render_voxels

    _svo.write_png(render_voxels(voxels), str(path))


IMAGE_SUFFIXES = (".png", ".exr", ".npy")
TONEMAPS = ("aces", "clip")


def tonemap(image: np.ndarray, kind: str = "aces", exposure: float = 1.0) -> np.ndarray:
    """Linear radiance to display values in [0, 1]: ``aces`` (Narkowicz's fit of the ACES
    filmic curve: highlights roll off instead of clipping) or ``clip``."""
    x = np.maximum(np.asarray(image, np.float32) * exposure, 0.0)
    if kind == "clip":
        return np.minimum(x, 1.0)
    if kind == "aces":
        return np.clip(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0)
    raise ArgumentError(f"tonemap must be one of {', '.join(TONEMAPS)}, not {kind!r}")


def save_image(image, path: str | os.PathLike, tonemap_kind: str = "aces", exposure: float = 1.0) -> Path:
    """Writes an (H, W, 3) float linear RGB image: ``.png`` as 8-bit sRGB after ``exposure`` and
    the tone map (``aces`` or ``clip``), ``.exr`` (OpenEXR, 32-bit float) and ``.npy`` as linear
    radiance itself."""
    from .preview import srgb

    path = Path(path)
    img = np.asarray(image, np.float32)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ArgumentError(f"image must have shape (H, W, 3), not {img.shape}")
    suffix = path.suffix.lower()
    if suffix == ".png":
        _svo.write_png(np.ascontiguousarray(srgb(tonemap(img, tonemap_kind, exposure))), str(path))
    elif suffix == ".exr":
        _svo.write_exr(np.ascontiguousarray(img), str(path))
    elif suffix == ".npy":
        try:
            np.save(path, img)
        except OSError as e:
            raise FileError(f"cannot write {path}: {e.strerror or e}") from None
    else:
        raise ArgumentError(f"unknown image type {path.suffix!r}: use one of {', '.join(IMAGE_SUFFIXES)}")
    return path
