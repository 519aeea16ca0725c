"""A path-traced reference for svo scenes, rendered by Mitsuba 3, and image comparison with HDR-FLIP.

For tests and benchmarks only (the engine never uses it); needs ``pip install mitsuba flip-evaluator``::

    from svo.mitsuba_ref import compare, render_reference
    ref = render_reference(scene, 256, 256, spp=256, max_depth=3)
    compare(svo_image, ref)  # {"flip": ..., "rel_rmse": ...}

The units are svo's (see :mod:`svo.scene`): linear radiance, point and spot intensities in W/sr,
directional intensities as irradiance in W/m^2. Images are (H, W, 3) float32, row 0 at the top.
Surfaces are two-sided, the background is black. ``max_depth`` counts path vertices as Mitsuba's
``path`` integrator does: 1 shows only emitters, 2 adds direct light, 3 one indirect bounce, and so on.

Materials: base colour, metallic-roughness (blue and green as single-channel textures), normal
and emissive maps (emission sRGB-decoded times its factor, on an area emitter), alpha MASK and
BLEND (Mitsuba's ``mask`` BSDF, traced with ``volpath``, whose shadow rays pass its holes) and
unlit (an emitter of its base colour that reflects nothing), each map with its sampler's filter
and wrap mode and its KHR_texture_transform (Mitsuba's ``to_uv``). Lambertian materials (metallic
and specular 0) are Mitsuba's ``diffuse``, the others glTF's metallic-roughness BRDF as the
renderer evaluates it (a Python plugin, :data:`GLTF_BSDF`: Lambert plus GGX with height-correlated
Smith visibility and Schlick's Fresnel; Mitsuba's ``principled`` has Disney's diffuse and
separable masking, which differ at grazing angles). Normal maps wrap the two-sided
BSDF in ``normalmap`` with Mitsuba's bump-terminator shadowing off (the renderer has none) and
its flip of mapped normals turned from the eye on (the renderer mirrors them too), their xy
times ``normal_scale``. Mitsuba builds the map's frame from the mesh's UV
parametrisation, x along dp/du and y = n x dp/du, which is glTF's +y (green up the image) where
the image is upright on the surface: no green flip; faces whose UVs are mirrored get their own
mesh with the green negated.

What Mitsuba cannot model exactly: a spot light's glTF falloff is projected as a texture (exact up
to bilinear filtering; light beyond 89 degrees off the axis is dropped), lights with a ``range`` are
refused, vertex colour alpha is ignored (refused with MASK or BLEND) and meshes are shaded with
their face normals. Mitsuba does not mip-map: it supersamples the full-resolution texels where the
renderer filters mip levels (a minified normal map flattens in the renderer, not in Mitsuba).
Occlusion maps are ignored: a path tracer finds occlusion itself. The normal map's frame is the UVs'
(per face dp/du, turned to the shading normal, as the renderer derives it where a mesh has no
tangents): a mesh whose glTF TANGENTs run otherwise (beyond a reversed sign, which is honoured) is
out of scope. The maps of a part must read one UV set (one mesh has one); a normal map's transform
sets the mesh's UVs. MASK is tested after the renderer's bilinear filter, so the reference
thresholds the alpha bilinearly upsampled (up to 8x, MASK_UPSAMPLE_MAX texels a side), read with the
nearest filter: edges may still differ by a fraction of a texel, and more where the renderer
mip-maps the alpha. BLEND is an opacity of alpha here (fractional shadows too), screen-door
transparency in the renderer's camera (and opaque in its shadow maps). Emitters (emissive or unlit)
with MASK or BLEND are refused: Mitsuba's area emitters would glow through the holes.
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


GLTF_BSDF = "svo_gltf"  # the glTF BRDF as a Mitsuba plugin (registered per variant)


@functools.cache
def _register_gltf_bsdf(variant: str) -> None:
    """Registers :data:`GLTF_BSDF` for ``variant``: glTF 2.0's metallic-roughness BRDF (its
    specification's appendix B) on the front side, as the renderer evaluates it term for term: a
    Lambertian lobe of base colour x (1 - metallic), and GGX with height-correlated Smith visibility
    and Schlick's Fresnel from f0 = mix(dielectric f0, base colour, metallic), alpha = roughness^2.
    Like the renderer it leaves out the specification's (1 - F) on the dielectric's diffuse lobe
    (a few percent at glTF's default f0 0.04), and has no lobe where metallic (after its map) and
    specular are both 0: a purely Lambertian texel. Mitsuba's principled BSDF differs more at grazing
    angles (Disney's diffuse and retro-reflection, separable Smith masking). Sampling: GGX's
    visible normals with probability 0.25 + 0.75 metallic where there is a lobe, else the
    cosine-weighted hemisphere (both pdfs mixed, so MIS with area emitters is exact). A Python
    plugin: in the scalar variant it is called once a direction, and a reference takes longer
    (measured: the material room's 45x, the DamagedHelmet's 9x)."""
    import drjit as dr

    mi = _import_mitsuba()

    def _constant(v):
        """A texture as it is, a colour or number as a one-texel raw bitmap."""
        if isinstance(v, mi.Texture):
            return v
        texel = np.asarray(v, np.float32).reshape(1, 1, -1)
        return mi.load_dict({"type": "bitmap", "data": mi.TensorXf(texel), "raw": True, "filter_type": "nearest"})

    class GltfBSDF(mi.BSDF):
        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            self.base, self.metallic, self.roughness = (
                _constant(props[k]) for k in ("base_color", "metallic", "roughness")
            )
            self.f0 = props["dielectric_f0"]
            reflection = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
            glossy = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide
            self.m_components = [reflection, glossy]
            self.m_flags = reflection | glossy

        def _params(self, si, active):
            metallic = dr.clip(self.metallic.eval_1(si, active), 0.0, 1.0)
            r = dr.clip(self.roughness.eval_1(si, active), 0.0, 1.0)
            return self.base.eval(si, active), metallic, r * r

        def _eval(self, si, wo, active):
            base, metallic, alpha = self._params(si, active)
            cos_i, cos_o = mi.Frame3f.cos_theta(si.wi), mi.Frame3f.cos_theta(wo)
            active = active & (cos_i > 0.0) & (cos_o > 0.0)
            h = dr.normalize(si.wi + wo)
            a2 = dr.maximum(alpha * alpha, 1e-6)
            q = h.z * h.z * (a2 - 1.0) + 1.0
            d = a2 / (dr.pi * q * q)
            vis = 0.5 / dr.maximum(
                cos_o * dr.sqrt(cos_i * cos_i * (1.0 - a2) + a2) + cos_i * dr.sqrt(cos_o * cos_o * (1.0 - a2) + a2),
                1e-12,
            )
            f0 = dr.lerp(mi.Color3f(self.f0), base, metallic)
            f = f0 + (1.0 - f0) * dr.power(1.0 - dr.clip(dr.dot(si.wi, h), 0.0, 1.0), 5.0)
            lobe = dr.select(self._has_lobe(metallic), d * vis, 0.0)
            value = (base * (1.0 - metallic) / dr.pi + lobe * f) * cos_o
            return dr.select(active, value, 0.0), metallic, alpha, active

        def _has_lobe(self, metallic):
            # No lobe at all where metallic and specular are both 0 (Lambertian, as the renderer).
            return (metallic > 0.0) | (self.f0 > 0.0)

        def _glossy_share(self, metallic):
            """How often `sample` follows the lobe."""
            return dr.select(self._has_lobe(metallic), 0.25 + 0.75 * metallic, 0.0)

        def _pdf(self, si, wo, metallic, alpha, active):
            h = dr.normalize(si.wi + wo)
            distr = mi.MicrofacetDistribution(mi.MicrofacetType.GGX, dr.maximum(alpha, 1e-4), True)
            glossy = distr.pdf(si.wi, h) / dr.maximum(4.0 * dr.dot(wo, h), 1e-12)
            p = self._glossy_share(metallic)
            pdf = p * glossy + (1.0 - p) * mi.warp.square_to_cosine_hemisphere_pdf(wo)
            return dr.select(active, pdf, 0.0)

        def eval(self, ctx, si, wo, active=True):
            return self._eval(si, wo, active)[0]

        def pdf(self, ctx, si, wo, active=True):
            _, metallic, alpha, active = self._eval(si, wo, active)
            return self._pdf(si, wo, metallic, alpha, active)

        def eval_pdf(self, ctx, si, wo, active=True):
            value, metallic, alpha, active = self._eval(si, wo, active)
            return value, self._pdf(si, wo, metallic, alpha, active)

        def sample(self, ctx, si, sample1, sample2, active=True):
            _, metallic, alpha = self._params(si, active)
            glossy = sample1 < self._glossy_share(metallic)
            distr = mi.MicrofacetDistribution(mi.MicrofacetType.GGX, dr.maximum(alpha, 1e-4), True)
            m, _ = distr.sample(si.wi, sample2)
            wo = dr.select(glossy, mi.reflect(si.wi, m), mi.warp.square_to_cosine_hemisphere(sample2))
            value, metallic, alpha, ok = self._eval(si, wo, active)
            pdf = self._pdf(si, wo, metallic, alpha, ok)
            bs = dr.zeros(mi.BSDFSample3f)
            bs.wo = wo
            bs.pdf = pdf
            bs.eta = 1.0
            bs.sampled_component = dr.select(glossy, mi.UInt32(1), mi.UInt32(0))
            bs.sampled_type = dr.select(
                glossy, mi.UInt32(+mi.BSDFFlags.GlossyReflection), mi.UInt32(+mi.BSDFFlags.DiffuseReflection)
            )
            return bs, dr.select(ok & (pdf > 0.0), value / dr.maximum(pdf, 1e-12), 0.0)

        def eval_diffuse_reflectance(self, si, active=True):
            base, metallic, _ = self._params(si, active)
            return base * (1.0 - metallic)

        def to_string(self):
            return "SvoGltfBSDF[]"

    mi.register_bsdf(GLTF_BSDF, lambda props: GltfBSDF(props))


def _rgb(v) -> dict:
    return {"type": "rgb", "value": [float(c) for c in v]}


def _int(v, name: str, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, Integral) or not lo <= int(v) <= hi:
        raise ArgumentError(f"{name} must be an integer in [{lo}, {hi}], not {v!r}")
    return int(v)


def _look_at(mi, origin, target, up):
    return mi.ScalarTransform4f().look_at(origin=list(origin), target=list(target), up=list(up))


_WRAPS = {"repeat": "repeat", "clamp": "clamp", "mirror": "mirror"}
_MAPS = ("base_color", "metallic_roughness", "normal", "emissive")  # occlusion: a path tracer's own
MASK_UPSAMPLE_MAX = 2048  # the most texels a side of a MASK's thresholded, upsampled alpha


def _srgb_decode(c8: np.ndarray) -> np.ndarray:
    c = c8.astype(np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _affine(t) -> np.ndarray:
    """A texture's (2, 3) UV transform (None: identity) as a 3x3 matrix."""
    m = np.eye(3)
    if t is not None:
        m[:2] = np.asarray(t, np.float64)
    return m


def _bitmap(mi, data: np.ndarray, texture, to_uv: np.ndarray | None, nearest: bool = False) -> dict:
    """``data`` ((H, W, 1 | 3) linear values, row 0 the image's top) as a raw Mitsuba bitmap texture
    with ``texture``'s filter and wrap mode (one for both axes: Mitsuba has no other), read through
    ``to_uv`` (3x3, None: the mesh's UVs as they are). Mitsuba does not mip-map: its supersampling
    filters instead."""
    if texture.wrap[0] != texture.wrap[1]:
        raise ArgumentError(f"the Mitsuba reference wraps both axes alike, not {texture.wrap}")
    d = {
        "type": "bitmap",
        "bitmap": mi.Bitmap(np.ascontiguousarray(data, np.float32)),
        "raw": True,
        "filter_type": "nearest" if nearest or texture.mag_filter == "nearest" else "bilinear",
        "wrap_mode": _WRAPS[texture.wrap[0]],
    }
    if to_uv is not None:
        d["to_uv"] = mi.ScalarTransform3f(np.asarray(to_uv, np.float64).tolist())  # (u, v, 1) to the map's
    return d


class _Maps:
    """A part's maps and the one UV mapping Mitsuba's mesh carries for them: ``uvs`` (the UV set
    every map reads, through the normal map's transform, or the first map's) and each map's
    ``to_uv``, its own transform relative to that one (None where the same)."""

    def __init__(self, part: Part):
        m = part.material
        names = ("base_color",) if m.unlit else _MAPS
        self.textures = {k: getattr(m, f"{k}_texture") for k in names if getattr(m, f"{k}_texture") is not None}
        self.uvs = None
        self.to_uv: dict[str, np.ndarray | None] = {}
        if not self.textures:
            return
        sets = sorted({t.uv_set for t in self.textures.values()})
        if len(sets) > 1:
            used = ", ".join(f"{k} reads uv_set {t.uv_set}" for k, t in self.textures.items())
            raise ArgumentError(f"the Mitsuba reference gives a mesh one UV set, but the part's maps differ: {used}")
        uv = part.mesh.uvs if sets[0] == 0 else part.mesh.uvs1
        if uv is None:
            raise ArgumentError(f"a textured part needs the UVs its maps read (uv_set {sets[0]})")
        # The normal map's tangent frame follows its UVs' derivatives (dp/du): the mesh carries those.
        primary = self.textures.get("normal", next(iter(self.textures.values())))
        p = _affine(primary.transform)
        self.uvs = uv.astype(np.float64) @ p[:2, :2].T + p[:2, 2]
        for k, t in self.textures.items():
            mk = _affine(t.transform)
            if np.allclose(mk, p, rtol=0.0, atol=1e-12):
                self.to_uv[k] = None
                continue
            if abs(np.linalg.det(p[:2, :2])) < 1e-12:
                raise ArgumentError(f"the part's {k} map's UV transform differs from a degenerate one the mesh carries")
            self.to_uv[k] = mk @ np.linalg.inv(p)

    def texture(self, mi, name: str, data: np.ndarray, nearest: bool = False) -> dict:
        return _bitmap(mi, data, self.textures[name], self.to_uv[name], nearest)


def _base(mi, material: Material, maps: _Maps, colored: bool):
    """The base colour: the map's texels decoded from sRGB and times the factor (Mitsuba has no
    texture product), the mesh's ``vertex_color`` attribute (the factor multiplied in), or the factor."""
    if "base_color" in maps.textures:
        tex = maps.textures["base_color"]
        return maps.texture(mi, "base_color", _srgb_decode(tex.image[..., :3]) * np.asarray(material.base_color))
    if colored:
        return {"type": "mesh_attribute", "name": "vertex_color"}
    return _rgb(material.base_color)


def _bilinear_upsampled(a: np.ndarray, k: int, wrap: tuple[str, str]) -> np.ndarray:
    """The (H, W) image ``a`` bilinearly sampled (as the renderer's filter does, through ``wrap``)
    at the centres of a k-times finer grid."""
    h, w = a.shape

    def axis(n, mode):
        s = (np.arange(n * k) + 0.5) / k - 0.5
        i0 = np.floor(s).astype(np.int64)
        f = s - i0
        idx = np.stack([i0, i0 + 1])
        if mode == "clamp":
            idx = np.clip(idx, 0, n - 1)
        elif mode == "mirror":
            m = np.mod(idx, 2 * n)
            idx = np.where(m >= n, 2 * n - 1 - m, m)
        else:
            idx = np.mod(idx, n)
        return idx, f

    (y, fy), (x, fx) = axis(h, wrap[1]), axis(w, wrap[0])
    rows = a[y[0]] * (1 - fy)[:, None] + a[y[1]] * fy[:, None]
    return rows[:, x[0]] * (1 - fx)[None, :] + rows[:, x[1]] * fx[None, :]


def _opacity(mi, material: Material, maps: _Maps):
    """The ``mask`` BSDF's opacity: BLEND's alpha; MASK's alpha tested against the cutoff, 1 or 0
    (the renderer tests the bilinearly filtered alpha: the map is upsampled so before the test, up
    to MASK_UPSAMPLE_MAX texels a side, and read with the nearest filter)."""
    tex = maps.textures.get("base_color")
    if tex is None:
        a = material.alpha
        if material.alpha_mode == "mask":
            a = 1.0 if a >= material.alpha_cutoff else 0.0
        return float(a)
    a = tex.image[..., 3].astype(np.float64) / 255.0 * material.alpha
    if material.alpha_mode == "blend":
        return maps.texture(mi, "base_color", a[..., None])
    k = 1
    if tex.mag_filter == "linear":
        k = max(1, min(8, MASK_UPSAMPLE_MAX // max(a.shape)))
        a = _bilinear_upsampled(a, k, tex.wrap)
    return maps.texture(mi, "base_color", (a >= material.alpha_cutoff).astype(np.float64)[..., None], nearest=True)


def _normal_texels(material: Material, flip: tuple[bool, bool]) -> np.ndarray:
    """The normal map's texels for Mitsuba's ``normalmap``: decoded, x and y times the normal scale
    (and negated where ``flip`` says: the renderer's tangent or bitangent runs against Mitsuba's on
    those faces), encoded again as (n + 1) / 2 but not clamped nor renormalised, so that Mitsuba's
    bilinear filter, decode and normalisation give what the renderer computes."""
    m = material.normal_texture.image[..., :3].astype(np.float64) / 255.0 * 2.0 - 1.0
    for axis in (0, 1):
        m[..., axis] *= material.normal_scale * (-1.0 if flip[axis] else 1.0)
    return m * 0.5 + 0.5


def _bsdf(mi, material: Material, maps: _Maps, colored: bool, flip: tuple[bool, bool] = (False, False)):
    """Two-sided diffuse (metallic = specular = 0) or glTF BSDF (:data:`GLTF_BSDF`); ``colored``: the base colour
    is the mesh's ``vertex_color`` attribute (with the material's base colour multiplied in), else
    the base-colour map where the material has one. The metallic-roughness map gives metallic
    (blue) and roughness (green), times their factors, as single-channel textures. A normal map
    wraps the two-sided BSDF in ``normalmap`` (outside ``twosided``: the back's normal is the
    front's negated, as the renderer's), alpha MASK and BLEND all of it in ``mask``. Unlit: black."""
    if material.unlit:
        inner = {"type": "diffuse", "reflectance": _rgb((0.0, 0.0, 0.0))}
    elif material.metallic == 0.0 and material.specular == 0.0:
        inner = {"type": "diffuse", "reflectance": _base(mi, material, maps, colored)}
    else:
        # The renderer's specular: dielectric F0 = 0.08 * specular (0.04 at glTF's default 0.5).
        metallic, roughness = float(material.metallic), float(material.roughness)
        if "metallic_roughness" in maps.textures:
            mr = maps.textures["metallic_roughness"].image.astype(np.float64) / 255.0
            metallic = maps.texture(mi, "metallic_roughness", mr[..., 2:3] * material.metallic)
            roughness = maps.texture(mi, "metallic_roughness", mr[..., 1:2] * material.roughness)
        _register_gltf_bsdf(mi.variant())
        inner = {
            "type": GLTF_BSDF,
            "base_color": _base(mi, material, maps, colored),
            "metallic": metallic,
            "roughness": roughness,
            "dielectric_f0": 0.08 * float(material.specular),
        }
    bsdf = {"type": "twosided", "bsdf": inner}
    if "normal" in maps.textures:
        bsdf = {
            "type": "normalmap",
            "normalmap": maps.texture(mi, "normal", _normal_texels(material, flip)),
            # The renderer has no bump-terminator term: Mitsuba's (Chiang et al. 2019), on by
            # default, darkens what a bent normal sees towards the surface's grazing angles.
            "use_shadowing_function": False,
            # A mapped normal turned from the eye is mirrored about the unmapped one, as the
            # renderer's G-buffer does (Mitsuba's default, said here as the renderer relies on it).
            "flip_invalid_normals": True,
            "bsdf": bsdf,
        }
    if material.alpha_mode != "opaque":
        bsdf = {"type": "mask", "opacity": _opacity(mi, material, maps), "bsdf": bsdf}
    return mi.load_dict(bsdf)


def _radiance(mi, material: Material, maps: _Maps, colored: bool):
    """What the part emits (a Mitsuba texture or spectrum), None if nothing: an unlit part its base
    colour, else the emissive factor times the emissive map (decoded from sRGB)."""
    if material.unlit:
        return _base(mi, material, maps, colored)
    if max(material.emissive) <= 0.0:
        return None
    if "emissive" in maps.textures:
        tex = maps.textures["emissive"]
        return maps.texture(mi, "emissive", _srgb_decode(tex.image[..., :3]) * np.asarray(material.emissive))
    return _rgb(material.emissive)


def _mesh(mi, name: str, vertices: np.ndarray, faces: np.ndarray, colors, bsdf, radiance=None, normals=None, uvs=None):
    """A Mitsuba mesh from arrays, with ``bsdf``, an optional area emitter of ``radiance`` (a
    texture or spectrum dict), optional shading ``normals`` (per vertex; without them Mitsuba
    shades it flat) and texture coordinates ``uvs`` (glTF's: v = 0 at the image's top row, as
    Mitsuba's)."""
    props = mi.Properties()
    props["bsdf"] = bsdf
    if radiance is not None:
        props["emitter"] = mi.load_dict({"type": "area", "radiance": radiance})
    mesh = mi.Mesh(
        name,
        len(vertices),
        len(faces),
        props=props,
        has_vertex_normals=normals is not None,
        has_vertex_texcoords=uvs is not None,
    )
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


def _normal_map_flips(part: Part, v: np.ndarray, f: np.ndarray, uvs: np.ndarray, smooth: bool) -> np.ndarray:
    """Per face, whether the renderer's normal-map tangent (x) and bitangent (y) run against
    Mitsuba's, (F, 2) bool. Mitsuba's frame is x along dp/du, y = n x dp/du, whichever way v runs;
    the renderer's y is n x T times the sign glTF's TANGENT carries, or, derived from the UVs, the
    sign that puts it against dp/dv (the map's +y runs up the image, v down it). A face whose UVs
    are mirrored has y flipped in Mitsuba: the map's green is negated on it."""
    p = v[f].astype(np.float64)
    t = uvs[f]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    safe = np.where(np.abs(det) > 1e-30, det, 1.0)[:, None]
    dp_du = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) / safe
    dp_dv = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) / safe
    n = np.cross(e1, e2)
    y_mitsuba = np.cross(n, dp_du)
    tangents = part.mesh.tangents
    if tangents is not None and smooth:
        linear = np.asarray(part.transform, np.float64)[:3, :3]
        tw = tangents.astype(np.float64)
        tw = np.concatenate([tw[:, :3] @ linear.T, tw[:, 3:4]], axis=1)[f].mean(axis=1)
        x_svo = tw[:, :3]
        y_svo = np.cross(n, x_svo) * np.where(tw[:, 3] < 0.0, -1.0, 1.0)[:, None]
        flip_x = np.einsum("ij,ij->i", x_svo, dp_du) < 0.0
    else:
        y_svo = -dp_dv
        flip_x = np.zeros(len(f), bool)
    flip_y = np.einsum("ij,ij->i", y_svo, y_mitsuba) < 0.0
    return np.stack([flip_x, flip_y], axis=1)


def _part_shapes(mi, i: int, part: Part, offset: float) -> dict:
    """The Mitsuba meshes of one part (one for each way its faces' normal-map frames run against
    Mitsuba's, see :func:`_normal_map_flips`). Mitsuba's area emitters light only the side their
    normal faces, so an emissive part gets a reversed copy, moved back by ``offset``, that emits
    from the other side."""
    m = part.material
    v = part.world_vertices()
    f = np.asarray(part.mesh.faces, np.uint32)
    colors = None
    if part.mesh.colors is not None:
        colors = part.mesh.colors[:, :3].astype(np.float32) / 255.0 * np.asarray(m.base_color, np.float32)
        if m.alpha_mode != "opaque" and (part.mesh.colors.shape[1] == 4 and (part.mesh.colors[:, 3] < 255).any()):
            raise ArgumentError("the Mitsuba reference ignores vertex colour alpha: it cannot MASK or BLEND with it")
    maps = _Maps(part)
    if maps.uvs is not None and colors is not None and not np.allclose(part.mesh.colors[:, :3], 255):
        raise ArgumentError("the Mitsuba reference cannot multiply vertex colours with a texture")
    radiance = _radiance(mi, m, maps, colors is not None)
    if radiance is not None and m.alpha_mode != "opaque":
        raise ArgumentError(
            "the Mitsuba reference cannot cut alpha holes in an emitter: emissive or unlit with MASK/BLEND"
        )
    normals = None
    if part.mesh.normals is not None:
        # Turned as the renderer turns them; a mesh with a zero normal stays flat in both.
        linear = np.asarray(part.transform, np.float64)[:3, :3]
        n = part.mesh.normals.astype(np.float64) @ np.linalg.inv(linear)
        length = np.linalg.norm(n, axis=1, keepdims=True)
        normals = n / length if (length > 1e-12).all() else None
    smooth = part.mesh.normals is not None and bool((np.linalg.norm(part.mesh.normals, axis=1) > 0.5).all())
    groups = [((False, False), f)]
    if "normal" in maps.textures:
        flips = _normal_map_flips(part, v, f, maps.uvs, smooth)
        keys = flips[:, 0].astype(int) * 2 + flips[:, 1].astype(int)
        groups = [((bool(k & 2), bool(k & 1)), f[keys == k]) for k in np.unique(keys)]
    shapes = {}
    for g, (flip, faces) in enumerate(groups):
        name = f"part{i}" if g == 0 else f"part{i}_{g}"
        bsdf = _bsdf(mi, m, maps, colors is not None, flip)
        shapes[name] = _mesh(mi, name, v, faces, colors, bsdf, radiance, normals, maps.uvs)
        if radiance is not None:
            # Its reversed winding turns Mitsuba's normal and bitangent: the renderer's back, the
            # front's bent normal negated, needs the map's x negated against the front's.
            back = v - (_vertex_normals(v, f) * offset).astype(np.float32)
            back_bsdf = (
                _bsdf(mi, m, maps, colors is not None, (not flip[0], flip[1])) if "normal" in maps.textures else bsdf
            )
            shapes[f"{name}_back"] = _mesh(
                mi, f"{name}_back", back, faces[:, ::-1], colors, back_bsdf, radiance, None, maps.uvs
            )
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
    transparent = any(p.material.alpha_mode != "opaque" for p in scene.parts)
    d = {
        "type": "scene",
        # volpath is path on surfaces, but passes null scattering (the mask BSDF's holes) without
        # counting a bounce, and lets shadow rays through it.
        "integrator": {"type": "volpath" if transparent else "path", "max_depth": int(max_depth)},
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
