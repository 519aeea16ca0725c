"""A path-traced reference for svo scenes, rendered by Mitsuba 3, and image comparison with HDR-FLIP.

For tests and benchmarks only (the engine never uses it); needs ``pip install mitsuba flip-evaluator``::

    from svo.mitsuba_ref import compare, render_reference
    ref = render_reference(scene, 256, 256, spp=256, max_depth=3)
    compare(svo_image, ref)  # {"flip": ..., "rel_rmse": ...}

The units are svo's (see :mod:`svo.scene`): linear radiance, point and spot intensities in W/sr,
directional intensities as irradiance in W/m^2. Images are (H, W, 3) float32, row 0 at the top.
Surfaces are two-sided, the background is black. ``max_depth`` counts path vertices as Mitsuba's
``path`` integrator does: 1 shows only emitters, 2 adds direct light, 3 one indirect bounce, and so on.

What Mitsuba cannot model exactly: a spot light's glTF falloff is projected as a texture (exact up to
bilinear filtering; light beyond 89 degrees off the axis is dropped), lights with a ``range`` are
refused, non-Lambertian materials use Mitsuba's ``principled`` BSDF (Disney diffuse, not glTF's
Lambertian lobe), vertex colour alpha is ignored and meshes are shaded with their face normals.
"""

from __future__ import annotations

import functools
import math
import os
import subprocess
import sys
from numbers import Integral

import numpy as np

from .errors import ArgumentError
from .scene import Camera, Light, Material, Part, Scene

VARIANTS = ("llvm_ad_rgb", "scalar_rgb")  # in order of preference
VARIANT_ENV = "SVO_MITSUBA_VARIANT"  # overrides the choice, e.g. "scalar_rgb" or "cuda_ad_rgb"
MAX_SIZE = 16384
SPOT_MAX_CUTOFF_DEG = 89.0  # tan(90 degrees) would collapse the spot texture's uv mapping
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])  # FLIP's linear RGB to luminance
FLIP_MIN_PEAK = 1e-6  # FLIP aborts the process when the reference's peak luminance is below ~1.2e-7

# A render touching the plugins svo uses; the LLVM backend can abort the process (an LLVM older than
# Dr.Jit needs fails to select instructions), so it is tried in a child process.
_PROBE = """
import mitsuba as mi
mi.set_variant("llvm_ad_rgb")
d = mi.cornell_box()
d["sensor"]["film"]["width"] = d["sensor"]["film"]["height"] = 8
d["white"] = {"type": "twosided", "bsdf": {"type": "principled", "metallic": 0.5, "specular": 0.5}}
d["spot"] = {"type": "spot", "cutoff_angle": 40.0, "beam_width": 40.0,
             "texture": {"type": "bitmap", "data": mi.TensorXf([[[1.0]]]), "raw": True}}
d["sun"] = {"type": "directional", "direction": [0.0, -1.0, 0.0]}
mi.render(mi.load_dict(d), spp=2)
"""


def _import_mitsuba():
    try:
        import mitsuba
    except ImportError as e:
        raise ImportError("the Mitsuba reference needs Mitsuba 3: pip install mitsuba") from e
    return mitsuba


@functools.cache
def mitsuba_variant() -> str:
    """The Mitsuba variant the reference renders with, chosen once per process: ``$SVO_MITSUBA_VARIANT``
    if set, else ``llvm_ad_rgb`` if it renders on this machine, else ``scalar_rgb``."""
    mi = _import_mitsuba()
    available = mi.variants()
    forced = os.environ.get(VARIANT_ENV)
    if forced:
        if forced not in available or not forced.endswith("_rgb"):
            raise ArgumentError(f"{VARIANT_ENV}={forced!r} is not an RGB variant of this Mitsuba: {available}")
        return forced
    if "llvm_ad_rgb" in available:
        try:
            probe = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, timeout=300)
            if probe.returncode == 0:
                return "llvm_ad_rgb"
        except (OSError, subprocess.TimeoutExpired):
            pass
    if "scalar_rgb" in available:
        return "scalar_rgb"
    raise ArgumentError(f"this Mitsuba has neither of the variants {VARIANTS}: {available}")


def _mitsuba():
    """The mitsuba module, switched to :func:`mitsuba_variant` (other code may have switched it)."""
    mi = _import_mitsuba()
    variant = mitsuba_variant()
    if mi.variant() != variant:
        mi.set_variant(variant)
    return mi


def _rgb(v) -> dict:
    return {"type": "rgb", "value": [float(c) for c in v]}


def _int(v, name: str, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, Integral) or not lo <= int(v) <= hi:
        raise ArgumentError(f"{name} must be an integer in [{lo}, {hi}], not {v!r}")
    return int(v)


def _look_at(mi, origin, target, up):
    return mi.ScalarTransform4f().look_at(origin=list(origin), target=list(target), up=list(up))


_WRAPS = {"repeat": "repeat", "clamp": "clamp", "mirror": "mirror"}


def _base_texture(mi, material: Material) -> dict:
    """The base-colour map as a Mitsuba bitmap texture: its texels decoded from sRGB and times the
    base colour factor (Mitsuba has no texture product), with its filter and wrap mode (one for
    both axes: Mitsuba has no other). Mitsuba does not mip-map: its supersampling filters instead."""
    t = material.base_color_texture
    if t.wrap[0] != t.wrap[1]:
        raise ArgumentError(f"the Mitsuba reference wraps both axes alike, not {t.wrap}")
    c = t.image[..., :3].astype(np.float64) / 255.0
    linear = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4) * np.asarray(material.base_color)
    return {
        "type": "bitmap",
        "bitmap": mi.Bitmap(np.ascontiguousarray(linear, np.float32)),
        "raw": True,
        "filter_type": "bilinear" if t.mag_filter == "linear" else "nearest",
        "wrap_mode": _WRAPS[t.wrap[0]],
    }


def _bsdf(mi, material: Material, colored: bool):
    """Two-sided diffuse (metallic = specular = 0) or principled BSDF; ``colored``: the base colour
    is the mesh's ``vertex_color`` attribute (with the material's base colour multiplied in), else
    the base-colour map where the material has one."""
    if material.base_color_texture is not None:
        base = _base_texture(mi, material)
    elif colored:
        base = {"type": "mesh_attribute", "name": "vertex_color"}
    else:
        base = _rgb(material.base_color)
    if material.metallic == 0.0 and material.specular == 0.0:
        inner = {"type": "diffuse", "reflectance": base}
    else:
        # Mitsuba's specular is glTF's: dielectric F0 = 0.08 * specular; alpha = roughness^2 in both.
        inner = {
            "type": "principled",
            "base_color": base,
            "metallic": material.metallic,
            "roughness": material.roughness,
            "specular": material.specular,
        }
    return mi.load_dict({"type": "twosided", "bsdf": inner})


def _mesh(mi, name: str, vertices: np.ndarray, faces: np.ndarray, colors, bsdf, emissive=None, normals=None, uvs=None):
    """A Mitsuba mesh from arrays, with ``bsdf``, an optional area emitter of radiance ``emissive``,
    optional shading ``normals`` (per vertex; without them Mitsuba shades it flat) and texture
    coordinates ``uvs`` (glTF's: v = 0 at the image's top row, as Mitsuba's)."""
    props = mi.Properties()
    props["bsdf"] = bsdf
    if emissive is not None:
        props["emitter"] = mi.load_dict({"type": "area", "radiance": _rgb(emissive)})
    mesh = mi.Mesh(name, len(vertices), len(faces), props=props, has_vertex_texcoords=uvs is not None)
    params = mi.traverse(mesh)
    params["vertex_positions"] = type(params["vertex_positions"])(np.ascontiguousarray(vertices, np.float32).ravel())
    params["faces"] = type(params["faces"])(np.ascontiguousarray(faces, np.uint32).ravel())
    if normals is not None:
        params["vertex_normals"] = type(params["vertex_positions"])(np.ascontiguousarray(normals, np.float32).ravel())
    if uvs is not None:
        params["vertex_texcoords"] = type(params["vertex_positions"])(np.ascontiguousarray(uvs, np.float32).ravel())
    params.update()
    if colors is not None:
        mesh.add_attribute("vertex_color", 3, np.ascontiguousarray(colors, np.float32).ravel())
    return mesh


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (zero where they cancel)."""
    v = vertices.astype(np.float64)
    f = faces.astype(np.int64)
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    acc = np.zeros_like(v)
    for k in range(3):
        np.add.at(acc, f[:, k], n)
    length = np.linalg.norm(acc, axis=1, keepdims=True)
    return np.divide(acc, length, out=np.zeros_like(acc), where=length > 0)


def _reference_uvs(part: Part) -> np.ndarray | None:
    """The UVs the part's base-colour map reads (through its transform), None without one; the
    maps the reference does not model (metallic-roughness, normal, occlusion, emissive, alpha,
    unlit) are refused rather than left out."""
    m = part.material
    others = [
        k for k in ("metallic_roughness", "normal", "occlusion", "emissive") if getattr(m, f"{k}_texture") is not None
    ]
    if others or m.alpha_mode != "opaque" or m.unlit:
        raise ArgumentError(
            f"the Mitsuba reference models base-colour maps only, not {', '.join(others) or 'alpha or unlit'}"
        )
    t = m.base_color_texture
    if t is None:
        return None
    uv = part.mesh.uvs if t.uv_set == 0 else part.mesh.uvs1
    if uv is None:
        raise ArgumentError("a textured part needs the UVs its texture reads")
    uv = uv.astype(np.float64)
    if t.transform is not None:
        uv = uv @ t.transform[:, :2].T + t.transform[:, 2]
    return uv


def _part_shapes(mi, i: int, part: Part, offset: float) -> dict:
    """The Mitsuba meshes of one part. Mitsuba's area emitters light only the side their normal faces,
    so an emissive part gets a reversed copy, moved back by ``offset``, that emits from the other side."""
    m = part.material
    v = part.world_vertices()
    f = np.asarray(part.mesh.faces, np.uint32)
    colors = None
    if part.mesh.colors is not None:
        colors = part.mesh.colors[:, :3].astype(np.float32) / 255.0 * np.asarray(m.base_color, np.float32)
    uvs = _reference_uvs(part)
    if uvs is not None and colors is not None and not np.allclose(part.mesh.colors[:, :3], 255):
        raise ArgumentError("the Mitsuba reference cannot multiply vertex colours with a texture")
    bsdf = _bsdf(mi, m, colors is not None)
    emissive = m.emissive if max(m.emissive) > 0.0 else None
    normals = None
    if part.mesh.normals is not None:
        # Turned as the renderer turns them; a mesh with a zero normal stays flat in both.
        linear = np.asarray(part.transform, np.float64)[:3, :3]
        n = part.mesh.normals.astype(np.float64) @ np.linalg.inv(linear)
        length = np.linalg.norm(n, axis=1, keepdims=True)
        normals = n / length if (length > 1e-12).all() else None
    shapes = {f"part{i}": _mesh(mi, f"part{i}", v, f, colors, bsdf, emissive, normals, uvs)}
    if emissive is not None:
        back = v - (_vertex_normals(v, f) * offset).astype(np.float32)
        shapes[f"part{i}_back"] = _mesh(mi, f"part{i}_back", back, f[:, ::-1], colors, bsdf, emissive)
    return shapes


def _spot_falloff(light: Light, n: int, tan_cutoff: float) -> np.ndarray:
    """glTF's spot falloff (KHR_lights_punctual) on an n x n grid spanning Mitsuba's spot texture,
    whose uv is 0.5 + 0.5 * (x, y) / (z * tan(cutoff)) for a direction (x, y, z) in the light's frame."""
    cos_inner, cos_outer = math.cos(light.inner_cone), math.cos(light.outer_cone)
    scale = 1.0 / max(1e-3, cos_inner - cos_outer)
    t = ((np.arange(n) + 0.5) / n * 2.0 - 1.0) * tan_cutoff
    cos_theta = 1.0 / np.sqrt(1.0 + t[:, None] ** 2 + t[None, :] ** 2)
    return (np.clip((cos_theta - cos_outer) * scale, 0.0, 1.0) ** 2).astype(np.float32)


def _light(mi, light: Light) -> dict | None:
    if light.range > 0.0:
        raise ArgumentError("the Mitsuba reference cannot fade lights out by range: use lights with range 0")
    d = np.asarray(light.direction, np.float64) / np.linalg.norm(light.direction)
    radiant = [light.intensity * c for c in light.color]
    if light.kind == "point":
        return {"type": "point", "position": list(light.position), "intensity": _rgb(radiant)}
    if light.kind == "directional":
        return {"type": "directional", "direction": d.tolist(), "irradiance": _rgb(radiant)}
    if light.outer_cone <= 0.0:
        return None  # an empty cone emits nothing
    # Mitsuba's own falloff is linear in angle between beam_width and cutoff_angle; with the two equal
    # it is 1 inside the cone, and a texture projected along the axis carries glTF's falloff instead.
    cutoff = min(math.degrees(light.outer_cone), SPOT_MAX_CUTOFF_DEG)
    tan_cutoff = math.tan(math.radians(cutoff))
    n = int(min(2048, max(256, 256 * tan_cutoff)))  # about 256 texels per unit of tan(angle)
    texture = mi.TensorXf(_spot_falloff(light, n, tan_cutoff)[..., None])
    up = (1.0, 0.0, 0.0) if abs(d[1]) > 0.9 else (0.0, 1.0, 0.0)
    return {
        "type": "spot",
        "intensity": _rgb(radiant),
        "cutoff_angle": cutoff,
        "beam_width": cutoff,
        "to_world": _look_at(mi, light.position, np.add(light.position, d), up),
        "texture": {"type": "bitmap", "data": texture, "raw": True, "filter_type": "bilinear", "wrap_mode": "clamp"},
    }


def _check(scene, width, height, camera, spp, max_depth, seed):
    if not isinstance(scene, Scene):
        raise ArgumentError(f"the Mitsuba reference needs an svo Scene, not {type(scene).__name__}")
    if not scene.parts:
        raise ArgumentError("the scene has no meshes: add one with Scene.add_mesh")
    if camera is not None and not isinstance(camera, Camera):
        raise ArgumentError(f"camera must be an svo Camera or None, not {type(camera).__name__}")
    _int(width, "width", 1, MAX_SIZE)
    _int(height, "height", 1, MAX_SIZE)
    _int(spp, "spp", 1, 1 << 20)
    _int(max_depth, "max_depth", 1, 1024)
    _int(seed, "seed", 0, (1 << 32) - 1)


def to_mitsuba(
    scene: Scene,
    width: int,
    height: int,
    camera: Camera | None = None,
    spp: int = 64,
    max_depth: int = 2,
    seed: int = 0,
) -> dict:
    """The scene as a :func:`mitsuba.load_dict` dictionary (its meshes already Mitsuba objects),
    seen by ``camera`` (default: :meth:`Scene.default_camera`) on a ``width`` x ``height`` film, with
    ``spp`` samples per pixel and Mitsuba's ``path`` integrator of ``max_depth`` (2: direct light only)."""
    _check(scene, width, height, camera, spp, max_depth, seed)
    mi = _mitsuba()
    cam = camera or scene.default_camera()
    lo, hi = scene.bounds()
    diagonal = max(float(np.linalg.norm(hi - lo)), 1e-6)
    far = float(np.linalg.norm(np.asarray(cam.eye) - (lo + hi) / 2)) + diagonal
    d = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": int(max_depth)},
        "sensor": {
            "type": "perspective",
            "fov": float(cam.fov),
            "fov_axis": "y",
            "near_clip": far * 1e-6,
            "far_clip": far * 2.0,
            # look_at puts the camera's left on local +x, which Mitsuba's film shows on the left.
            "to_world": _look_at(mi, cam.eye, cam.target, cam.up),
            "film": {
                "type": "hdrfilm",
                "width": int(width),
                "height": int(height),
                "pixel_format": "rgb",
                "component_format": "float32",
                "rfilter": {"type": "box"},  # each pixel averages its own area, no wider
            },
            "sampler": {"type": "independent", "sample_count": int(spp), "seed": int(seed)},
        },
    }
    for i, part in enumerate(scene.parts):
        d.update(_part_shapes(mi, i, part, offset=1e-4 * diagonal))
    for i, light in enumerate(scene.lights):
        emitter = _light(mi, light)
        if emitter is not None:
            d[f"light{i}"] = emitter
    env = scene.environment
    if env is not None and env.path is None:
        d["sky"] = {"type": "constant", "radiance": _rgb(env.radiance)}
    elif env is not None:
        # Mitsuba's envmap reads the file with the renderer's convention; a tint multiplies it.
        image = np.asarray(mi.Bitmap(env.path).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32))
        d["sky"] = {
            "type": "envmap",
            "bitmap": mi.Bitmap(np.ascontiguousarray(image * np.asarray(env.radiance, np.float32))),
            "to_world": mi.ScalarTransform4f().rotate([0.0, 1.0, 0.0], float(env.rotation)),
        }
    return d


def render_reference(
    scene: Scene,
    width: int,
    height: int,
    camera: Camera | None = None,
    spp: int = 64,
    max_depth: int = 2,
    seed: int = 0,
) -> np.ndarray:
    """The path-traced (H, W, 3) float32 linear radiance image of ``scene`` (see :func:`to_mitsuba`)."""
    d = to_mitsuba(scene, width, height, camera, spp, max_depth, seed)
    mi = _mitsuba()
    image = mi.render(mi.load_dict(d), spp=int(spp), seed=int(seed))
    return np.array(image, dtype=np.float32).reshape(int(height), int(width), 3)


def _image(a, name: str) -> np.ndarray:
    img = np.asarray(a)
    if img.ndim != 3 or img.shape[2] != 3 or img.shape[0] < 1 or img.shape[1] < 1:
        raise ArgumentError(f"{name} must be an (H, W, 3) image, not shape {img.shape}")
    if not np.issubdtype(img.dtype, np.floating) and not np.issubdtype(img.dtype, np.integer):
        raise ArgumentError(f"{name} must hold numbers, not {img.dtype}")
    img = np.ascontiguousarray(img, dtype=np.float32)
    if not np.all(np.isfinite(img)) or img.min() < 0.0:
        raise ArgumentError(f"{name} must be finite and not negative (linear radiance)")
    return img


def compare(test, reference) -> dict:
    """How far the linear HDR image ``test`` is from ``reference`` (both (H, W, 3)): ``flip``, the mean
    HDR-FLIP error (0: identical; FLIP's default 67 pixels per degree and ACES tone mapper, exposures
    chosen from the reference), ``flip_map``, its (H, W) per-pixel map, and ``rel_rmse``,
    sqrt(mean((test - reference)^2)) / sqrt(mean(reference^2))."""
    t = _image(test, "test")
    r = _image(reference, "reference")
    if t.shape != r.shape:
        raise ArgumentError(f"test and reference differ in shape: {t.shape} and {r.shape}")
    if float((r.astype(np.float64) @ LUMINANCE).max()) < FLIP_MIN_PEAK:
        raise ArgumentError("the reference image is black: HDR-FLIP cannot choose exposures for it")
    try:
        import flip_evaluator
    except ImportError as e:
        raise ImportError("compare needs NVIDIA FLIP: pip install flip-evaluator") from e
    flip_map, flip_mean, _ = flip_evaluator.evaluate(r, t, "HDR", applyMagma=False)
    t64, r64 = t.astype(np.float64), r.astype(np.float64)
    rel_rmse = math.sqrt(np.mean((t64 - r64) ** 2)) / math.sqrt(np.mean(r64**2))
    return {"flip": float(flip_mean), "flip_map": np.asarray(flip_map, np.float32)[..., 0], "rel_rmse": rel_rmse}


__all__ = ["compare", "mitsuba_variant", "render_reference", "to_mitsuba"]
