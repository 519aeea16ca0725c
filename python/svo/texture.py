"""Textures: an RGBA8 image and how it is sampled (glTF's texture and sampler), for materials'
maps and for meshes the voxelizer colours per fragment."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ArgumentError

TEXTURE_WRAPS = ("repeat", "clamp", "mirror")


@dataclass(frozen=True, eq=False)
class Texture:
    """An image a material reads, and how (glTF's texture and its sampler).

    ``image``: (H, W, 4) uint8 RGBA (also (H, W, 3) or (H, W) grey, and floats in [0, 1]), rows
    from the top: v = 0 is the first row. Colour maps (base colour, emissive) hold sRGB-encoded
    values, the others linear data, as glTF says; alpha is linear. ``wrap``: along u and v,
    each ``"repeat"``, ``"clamp"`` or ``"mirror"``; ``mag_filter`` and ``min_filter``:
    ``"linear"`` (bilinear) or ``"nearest"``; ``mipmaps``: ``"linear"`` (trilinear),
    ``"nearest"`` or ``"none"``. ``uv_set``: 0 reads the mesh's ``uvs``, 1 its ``uvs1``;
    ``transform``: (2, 3) matrix taking (u, v, 1) to the texture's UV (KHR_texture_transform's;
    None: identity).
    """

    image: np.ndarray
    wrap: tuple[str, str] = ("repeat", "repeat")
    mag_filter: str = "linear"
    min_filter: str = "linear"
    mipmaps: str = "linear"
    uv_set: int = 0
    transform: np.ndarray | None = None

    def __post_init__(self):
        img = np.asarray(self.image)
        if img.ndim == 2:
            img = img[:, :, None]
        if img.ndim != 3 or img.shape[2] not in (1, 2, 3, 4) or img.shape[0] == 0 or img.shape[1] == 0:
            raise ArgumentError(f"a texture image must be (H, W, 1|2|3|4), not {np.shape(self.image)}")
        if np.issubdtype(img.dtype, np.floating):
            if not np.all(np.isfinite(img)):
                raise ArgumentError("a texture image must be finite")
            img = np.round(np.clip(img, 0.0, 1.0) * 255.0).astype(np.uint8)
        elif img.dtype != np.uint8:
            raise ArgumentError(f"a texture image must be uint8 (or floats in [0, 1]), not {img.dtype}")
        if img.shape[2] in (1, 2):
            grey = np.repeat(img[:, :, :1], 3, axis=2)
            alpha = img[:, :, 1:2] if img.shape[2] == 2 else np.full_like(img[:, :, :1], 255)
            img = np.concatenate([grey, alpha], axis=2)
        elif img.shape[2] == 3:
            img = np.concatenate([img, np.full_like(img[:, :, :1], 255)], axis=2)
        object.__setattr__(self, "image", np.ascontiguousarray(img))
        wrap = tuple(self.wrap) if not isinstance(self.wrap, str) else (self.wrap, self.wrap)
        if len(wrap) != 2 or any(w not in TEXTURE_WRAPS for w in wrap):
            raise ArgumentError(f"wrap must be two of {', '.join(TEXTURE_WRAPS)}, not {self.wrap!r}")
        object.__setattr__(self, "wrap", wrap)
        for name, allowed in (
            ("mag_filter", ("nearest", "linear")),
            ("min_filter", ("nearest", "linear")),
            ("mipmaps", ("none", "nearest", "linear")),
        ):
            if getattr(self, name) not in allowed:
                raise ArgumentError(f"{name} must be one of {', '.join(allowed)}, not {getattr(self, name)!r}")
        if self.uv_set not in (0, 1) or isinstance(self.uv_set, bool):
            raise ArgumentError(f"uv_set must be 0 (the mesh's uvs) or 1 (its uvs1), not {self.uv_set!r}")
        object.__setattr__(self, "uv_set", int(self.uv_set))
        if self.transform is not None:
            t = np.asarray(self.transform, dtype=np.float64)
            if t.shape != (2, 3) or not np.all(np.isfinite(t)):
                raise ArgumentError(
                    f"a texture's transform must be a finite (2, 3) matrix, not {np.shape(self.transform)}"
                )
            object.__setattr__(self, "transform", t)

    def __repr__(self) -> str:
        h, w = self.image.shape[:2]
        return f"Texture({w}x{h}, wrap={self.wrap}, uv_set={self.uv_set})"


def _texture(value, name: str) -> Texture | None:
    if value is None or isinstance(value, Texture):
        return value
    if isinstance(value, np.ndarray):
        return Texture(value)
    raise ArgumentError(f"{name} must be an svo.Texture (or an image array), not {type(value).__name__}")
