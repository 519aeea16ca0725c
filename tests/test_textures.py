"""Per-pixel material maps (svo.Texture): the G-buffer's albedo against a CPU bilinear / trilinear
sample of the texture at each pixel's UV through the same sampler, normal maps (vertex tangents
and derived frames), alpha MASK and BLEND, KHR_materials_unlit, occlusion and emissive maps, and the
glTF loader's textures (samplers, MikkTSpace tangents, TEXCOORD_1, a missing image file)."""

import base64
import io
import json

import numpy as np
import pytest
from PIL import Image

import svo
from svo import reference as ref

# A square filling a 45-degree view from z = 1 / tan(22.5 deg): pixel centres map to UVs linearly.
SQUARE = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float64)
FACES = np.array([[0, 1, 2], [0, 2, 3]])
EYE = 1.0 / np.tan(np.radians(22.5))
CAMERA = svo.Camera((0.0, 0.0, EYE), (0.0, 0.0, 0.0), fov=45.0)


def square(uv_lo=(0.0, 0.0), uv_hi=(1.0, 1.0), **mesh):
    """The square with UVs from uv_lo at its top-left corner to uv_hi at its bottom-right."""
    (u0, v0), (u1, v1) = uv_lo, uv_hi
    uvs = np.array([[u0, v1], [u1, v1], [u1, v0], [u0, v0]], np.float64)
    return svo.Mesh(SQUARE, FACES, uvs=uvs, **mesh)


def render(material, output="albedo", size=32, mesh=None, light=True):
    scene = svo.Scene().add_mesh(mesh or square(), material=material)
    if light:
        scene.add_light(svo.Light("directional", 3.0, direction=(0.0, 0.0, -1.0)))
    scene.camera = CAMERA
    return svo.Renderer(scene, levels=4).render(size, size, output=output)


def pixel_uvs(size, uv_lo=(0.0, 0.0), uv_hi=(1.0, 1.0)):
    t = (np.arange(size) + 0.5) / size
    u = uv_lo[0] + t[None, :] * (uv_hi[0] - uv_lo[0])
    v = uv_lo[1] + t[:, None] * (uv_hi[1] - uv_lo[1])
    return np.broadcast_to(u, (size, size)), np.broadcast_to(v, (size, size))


def srgb_decode(c):
    c = np.asarray(c, np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def srgb_encode(lin):
    s = np.where(lin <= 0.0031308, lin * 12.92, 1.055 * np.maximum(lin, 0) ** (1 / 2.4) - 0.055)
    return np.round(np.clip(s, 0, 1) * 255).astype(np.uint8)


def wrap(i, n, mode):
    if mode == "clamp":
        return np.clip(i, 0, n - 1)
    if mode == "mirror":
        m = np.mod(i, 2 * n)
        return np.where(m >= n, 2 * n - 1 - m, m)
    return np.mod(i, n)


def bilinear(level_linear, u, v, modes, linear=True):
    """The reference lookup: texels decoded first, then wrapped and filtered, in double precision."""
    h, w = level_linear.shape[:2]
    if not linear:
        x, y = np.floor(u * w).astype(int), np.floor(v * h).astype(int)
        return level_linear[wrap(y, h, modes[1]), wrap(x, w, modes[0])]
    s, t = u * w - 0.5, v * h - 0.5
    x0, y0 = np.floor(s).astype(int), np.floor(t).astype(int)
    fx, fy = (s - x0)[..., None], (t - y0)[..., None]

    def at(dx, dy):
        return level_linear[wrap(y0 + dy, h, modes[1]), wrap(x0 + dx, w, modes[0])]

    return (at(0, 0) * (1 - fx) + at(1, 0) * fx) * (1 - fy) + (at(0, 1) * (1 - fx) + at(1, 1) * fx) * fy


def checker(n, a=(230, 40, 60), b=(20, 200, 90)):
    k = (np.arange(n)[:, None] + np.arange(n)[None, :]) % 2 == 1
    img = np.where(k[..., None], np.array(a, np.uint8), np.array(b, np.uint8))
    return np.concatenate([img, np.full((n, n, 1), 255, np.uint8)], axis=2)


@pytest.mark.parametrize(
    ("wrap_modes", "filter_", "uv_lo", "uv_hi"),
    [
        (("repeat", "repeat"), "linear", (0.0, 0.0), (1.0, 1.0)),
        (("repeat", "repeat"), "nearest", (-0.5, 0.25), (1.5, 1.25)),
        (("clamp", "mirror"), "linear", (-0.5, -1.0), (1.5, 1.0)),
        (("mirror", "clamp"), "linear", (-1.0, -0.25), (1.0, 1.25)),
    ],
)
def test_albedo_is_the_bilinear_sample_at_each_pixel(wrap_modes, filter_, uv_lo, uv_hi):
    """Magnified (8 texels over 48 pixels): every pixel's albedo is the texture's sample at its
    UV through the sampler, within 1/255 (the frame stores albedo as 8 bits)."""
    img = checker(8)
    tex = svo.Texture(img, wrap=wrap_modes, mag_filter=filter_, min_filter=filter_)
    material = svo.Material(base_color=(1, 1, 1), base_color_texture=tex, roughness=1.0, specular=0.0)
    size = 48
    got = render(material, mesh=square(uv_lo, uv_hi), size=size)
    u, v = pixel_uvs(size, uv_lo, uv_hi)
    want = bilinear(srgb_decode(img[..., :3]), u, v, wrap_modes, linear=filter_ == "linear")
    # Pixels whose UV sits on a texel edge with nearest filtering may round either way.
    ok = np.ones((size, size), bool)
    if filter_ == "nearest":
        for c in (u * 8, v * 8):
            ok &= np.abs(c - np.round(c)) > 1e-3
    np.testing.assert_allclose(got[ok], want[ok], atol=1.0 / 255)


def box_mips(img_srgb):
    """The reference mip chain: 2x2 means of linear light, stored as sRGB bytes."""
    levels = [img_srgb]
    while levels[-1].shape[0] > 1:
        lin = srgb_decode(levels[-1])
        h, w = lin.shape[:2]
        mean = lin.reshape(h // 2, 2, w // 2, 2, 3).mean(axis=(1, 3))
        levels.append(srgb_encode(mean))
    return levels


def test_minified_texture_reads_the_mip_levels_trilinearly():
    """A 128-texel noise texture over 32 pixels (4 texels a pixel: level 2 exactly): each pixel
    equals the reference trilinear lookup of box-filtered mips."""
    rng = np.random.default_rng(3)
    img = np.concatenate(
        [rng.integers(0, 256, (128, 128, 3), dtype=np.uint8), np.full((128, 128, 1), 255, np.uint8)], 2
    )
    tex = svo.Texture(img)
    got = render(svo.Material(base_color=(1, 1, 1), base_color_texture=tex), size=32)
    u, v = pixel_uvs(32)
    mips = box_mips(img[..., :3])
    want = bilinear(srgb_decode(mips[2]), u, v, ("repeat", "repeat"))
    np.testing.assert_allclose(got, want, atol=1.5 / 255)
    # Without mipmaps the same pixels alias the full-resolution texels instead.
    flat = render(svo.Material(base_color=(1, 1, 1), base_color_texture=svo.Texture(img, mipmaps="none")), size=32)
    assert np.abs(flat - want).mean() > 5 * np.abs(got - want).mean()


def test_base_color_factor_and_vertex_colours_multiply_the_map():
    img = checker(4)
    colors = np.tile([[255, 128, 255, 255]], (4, 1)).astype(np.uint8)
    material = svo.Material(base_color=(0.5, 1.0, 1.0), base_color_texture=svo.Texture(img, mag_filter="nearest"))
    got = render(material, mesh=square(colors=colors), size=16)
    u, v = pixel_uvs(16)
    want = bilinear(srgb_decode(img[..., :3]), u, v, ("repeat", "repeat"), linear=False)
    want = want * np.array([0.5, 128 / 255, 1.0])
    np.testing.assert_allclose(got, want, atol=1.5 / 255)


def tilted_normal_map(angle):
    """A constant tangent-space normal tilted by `angle` towards +u."""
    n = np.array([np.sin(angle), 0.0, np.cos(angle)])
    px = np.round((n * 0.5 + 0.5) * 255).astype(np.uint8)
    return np.tile(np.append(px, 255), (4, 4, 1)).astype(np.uint8)


@pytest.mark.parametrize("tangents", ["given", "derived"])
def test_normal_map_bends_the_normal_in_the_tangent_frame(tangents):
    """+u runs along +x on the square: a map tilted 40 degrees towards +u gives the world normal
    (sin 40, 0, cos 40), whether the mesh's tangents say so or the UVs' derivatives do; the
    normal scale tilts it further."""
    angle = np.radians(40.0)
    nm = svo.Texture(tilted_normal_map(angle), mag_filter="nearest")
    kw = {"normals": np.tile([0.0, 0.0, 1.0], (4, 1))}
    if tangents == "given":
        kw["tangents"] = np.tile([1.0, 0.0, 0.0, 1.0], (4, 1))
    got = render(svo.Material(normal_texture=nm), output="normal", mesh=square(**kw), size=16)
    m = (np.round((np.array([np.sin(angle), 0, np.cos(angle)]) * 0.5 + 0.5) * 255) / 255) * 2 - 1
    want = m / np.linalg.norm(m)
    np.testing.assert_allclose(got[2:-2, 2:-2].reshape(-1, 3), np.broadcast_to(want, (144, 3)), atol=0.02)
    scaled = render(svo.Material(normal_texture=nm, normal_scale=2.0), output="normal", mesh=square(**kw), size=16)
    bent = np.array([2 * m[0], 0, m[2]]) / np.linalg.norm([2 * m[0], 0, m[2]])
    np.testing.assert_allclose(scaled[8, 8], bent, atol=0.02)


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_a_mapped_normal_turned_from_the_eye_is_mirrored(side):
    """The map tilts the normal 40 degrees towards +x. Seen at grazing from the -x side that
    normal faces away from the eye (it would light a facet the eye cannot see): the G-buffer
    mirrors it about the unmapped normal, to (-sin 40, 0, cos 40) (Schuessler et al.'s flip, as
    Mitsuba's normalmap does). Seen from the +x side it faces the eye and is kept."""
    angle = np.radians(40.0)
    nm = svo.Texture(tilted_normal_map(angle), mag_filter="nearest")
    scene = svo.Scene().add_mesh(
        square(normals=np.tile([0.0, 0.0, 1.0], (4, 1))), material=svo.Material(normal_texture=nm)
    )
    scene.add_light(svo.Light("directional", 3.0, direction=(0.0, 0.0, -1.0)))
    eye = np.array([6.0 * side, 0.0, 1.0])
    got = svo.Renderer(scene, levels=4).render(16, 16, svo.Camera(eye, (0.0, 0.0, 0.0), fov=20.0), output="normal")
    m = (np.round((np.array([np.sin(angle), 0, np.cos(angle)]) * 0.5 + 0.5) * 255) / 255) * 2 - 1
    m /= np.linalg.norm(m)
    want = m if side > 0 else np.array([-m[0], 0.0, m[2]])
    assert (np.array([m[0], 0, m[2]]) @ eye < 0) == (side < 0)  # the unmirrored normal's side
    np.testing.assert_allclose(got[7:9, 7:9].reshape(-1, 3), np.broadcast_to(want, (4, 3)), atol=0.02)


@pytest.mark.parametrize("degrees", [90.0, -30.0, 180.0])
def test_a_texture_transform_turns_the_tangent_frame(degrees):
    """A map tilted towards its +u, read through KHR_texture_transform's rotation (and a mirroring
    scale at 180 degrees): the mesh's own tangents (along the untransformed +u) are turned into the
    map's UVs, so they bend the normal as the frame derived from the transformed UVs' derivatives
    does. Measured: both agree within 0.01; the untransformed tangent would lean 40 degrees the other
    way."""
    angle = np.radians(40.0)
    a = np.radians(degrees)
    flip = -1.0 if degrees == 180.0 else 1.0
    transform = np.array([[np.cos(a), np.sin(a), 0.25], [-np.sin(a) * flip, np.cos(a) * flip, 0.5]])
    nm = svo.Texture(tilted_normal_map(angle), mag_filter="nearest", transform=transform)
    normals = np.tile([0.0, 0.0, 1.0], (4, 1))
    given = square(normals=normals, tangents=np.tile([1.0, 0.0, 0.0, 1.0], (4, 1)))
    got = render(svo.Material(normal_texture=nm), output="normal", mesh=given, size=16)[8, 8]
    derived = render(svo.Material(normal_texture=nm), output="normal", mesh=square(normals=normals), size=16)[8, 8]
    np.testing.assert_allclose(got, derived, atol=0.01)
    plain = render(svo.Material(normal_texture=svo.Texture(tilted_normal_map(angle))), "normal", 16, mesh=given)[8, 8]
    assert np.linalg.norm(got - plain) > 0.3, (got, plain)


def test_a_flipped_uv_flips_the_derived_bitangent():
    """A map tilted towards its +y (green, up the image as glTF says): with v running down the
    image and the image upright on the square (the default UVs) the normal leans to +y; with v
    mirrored, to -y."""
    n = np.array([0.0, np.sin(0.6), np.cos(0.6)])
    px = np.append(np.round((n * 0.5 + 0.5) * 255), 255).astype(np.uint8)
    nm = svo.Texture(np.tile(px, (4, 4, 1)), mag_filter="nearest")
    down = render(svo.Material(normal_texture=nm), output="normal", size=16)[8, 8]
    up = render(svo.Material(normal_texture=nm), output="normal", mesh=square((0, 1), (1, 0)), size=16)[8, 8]
    assert down[1] > 0.4 and up[1] < -0.4


def test_alpha_mask_cuts_holes_and_blend_keeps_a_share():
    """MASK: texels below the cutoff are not there (the background shows); BLEND keeps about
    alpha of the pixels."""
    img = checker(2)
    img[:, 0, 3] = 40  # the left half nearly transparent
    tex = svo.Texture(img, mag_filter="nearest")
    masked = render(svo.Material(base_color_texture=tex, alpha_mode="mask", alpha_cutoff=0.5), size=32)
    assert (masked[:, :16] == 0).all() and (masked[:, 16:].max(axis=2) > 0.01).all()
    opaque = render(svo.Material(base_color_texture=tex), size=32)
    assert (opaque.max(axis=2) > 0.001).all()
    half = render(svo.Material(alpha=0.5, alpha_mode="blend"), size=64)
    kept = (half.max(axis=2) > 0).mean()
    assert 0.4 < kept < 0.6


def test_unlit_shows_its_base_colour_without_light():
    """KHR_materials_unlit: the colour output is the base colour times the map, lit or not."""
    img = checker(4)
    material = svo.Material(
        base_color=(0.5, 0.5, 0.5), base_color_texture=svo.Texture(img, mag_filter="nearest"), unlit=True
    )
    for light in (True, False):
        got = render(material, output="color", size=16, light=light)
        u, v = pixel_uvs(16)
        want = 0.5 * bilinear(srgb_decode(img[..., :3]), u, v, ("repeat", "repeat"), linear=False)
        np.testing.assert_allclose(got, want, rtol=2e-3, atol=1e-4)


def test_emissive_and_occlusion_maps():
    """The emissive map times its factor is the direct light of an unlit-by-lights surface; an
    occlusion map of 0 (strength 1) removes indirect light and leaves direct light alone."""
    img = checker(4, a=(255, 255, 255), b=(0, 0, 0))
    emit = svo.Material(
        base_color=(0, 0, 0), emissive=(2.0, 1.0, 0.5), emissive_texture=svo.Texture(img, mag_filter="nearest")
    )
    got = render(emit, output="direct", size=16, light=False)
    u, v = pixel_uvs(16)
    want = bilinear(srgb_decode(img[..., :3]), u, v, ("repeat", "repeat"), linear=False) * [2.0, 1.0, 0.5]
    np.testing.assert_allclose(got, want, rtol=2e-3, atol=1e-3)
    # A wall beside a glowing floor: it gets indirect light unless its occlusion map is 0.
    black = svo.Texture(np.zeros((2, 2, 4), np.uint8))
    results = {}
    for occluded in (False, True):
        wall = svo.Material((0.8, 0.8, 0.8), roughness=1.0, specular=0.0, occlusion_texture=black if occluded else None)
        scene = svo.Scene().add_mesh(square(), material=wall)
        floor = svo.Mesh(np.array([[-1, -1, 0], [1, -1, 0], [1, -1, 2], [-1, -1, 2]], float), FACES)
        scene.add_mesh(floor, material=svo.Material((0.0, 0.0, 0.0), emissive=(3.0, 3.0, 3.0)))
        scene.add_light(svo.Light("directional", 1.0, direction=(0.0, 0.0, -1.0)))
        scene.camera = CAMERA
        r = svo.Renderer(scene, levels=5)
        results[occluded] = (r.render(32, 32, output="direct"), r.render(32, 32, output="indirect_diffuse"))
    wall_px = np.s_[8:28, 4:28]
    np.testing.assert_allclose(results[True][0][wall_px], results[False][0][wall_px], atol=1e-6)
    assert results[False][1][wall_px].mean() > 1e-2 and (results[True][1][wall_px] == 0).all()


def test_textures_are_checked():
    with pytest.raises(svo.ArgumentError, match="wrap"):
        svo.Texture(checker(2), wrap=("repeat", "tile"))
    with pytest.raises(svo.ArgumentError, match="uv_set"):
        svo.Texture(checker(2), uv_set=2)
    with pytest.raises(svo.ArgumentError, match="transform"):
        svo.Texture(checker(2), transform=np.full((2, 3), np.nan))
    with pytest.raises(svo.ArgumentError, match="alpha_mode"):
        svo.Material(alpha_mode="cutout")
    with pytest.raises(svo.ArgumentError):
        svo.Material(alpha=1.5)
    with pytest.raises(svo.MeshError, match="uv"):
        svo.Mesh(SQUARE, FACES, uvs=np.zeros((3, 2)))
    # Greyscale and float images are widened to RGBA8.
    assert svo.Texture(np.zeros((3, 5))).image.shape == (3, 5, 4)
    assert svo.Texture(np.ones((2, 2, 3))).image.dtype == np.uint8


def png_uri(img):
    out = io.BytesIO()
    Image.fromarray(img).save(out, format="PNG")
    return "data:image/png;base64," + base64.b64encode(out.getvalue()).decode()


def textured_gltf(path, material, images, samplers=None, with_uv1=False, image_uri=None):
    """The square with normals and UVs (TEXCOORD_0, and _1 mirrored in u where asked), no tangents."""
    uv0 = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)
    uv1 = uv0[:, ::-1].copy() if with_uv1 else None
    arrays = [SQUARE.astype(np.float32), np.tile(np.float32([0, 0, 1]), (4, 1)), uv0]
    if uv1 is not None:
        arrays.append(uv1)
    arrays.append(FACES.astype(np.uint16).ravel())
    blob, views, accessors, offset = b"", [], [], 0
    for k, a in enumerate(arrays):
        data = a.tobytes()
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(data)})
        if a.dtype == np.uint16:
            accessors.append({"bufferView": k, "componentType": 5123, "count": a.size, "type": "SCALAR"})
        else:
            acc = {"bufferView": k, "componentType": 5126, "count": len(a), "type": f"VEC{a.shape[1]}"}
            if k == 0:
                acc.update(min=[-1, -1, 0], max=[1, 1, 0])
            accessors.append(acc)
        blob += data + b"\0" * (-len(data) % 4)
        offset = len(blob)
    attributes = {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2}
    if uv1 is not None:
        attributes["TEXCOORD_1"] = 3
    doc = {
        "asset": {"version": "2.0"},
        "buffers": [
            {"byteLength": len(blob), "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}
        ],
        "bufferViews": views,
        "accessors": accessors,
        "images": [{"uri": image_uri or png_uri(img)} for img in images],
        "samplers": samplers or [{}],
        "textures": [{"source": k, "sampler": 0} for k in range(len(images))],
        "materials": [material],
        "meshes": [{"primitives": [{"attributes": attributes, "indices": len(arrays) - 1, "material": 0}]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
        "scene": 0,
    }
    path.write_text(json.dumps(doc))
    return path


def test_gltf_maps_samplers_and_generated_tangents(tmp_path):
    """The loader keeps each map with the file's sampler and UV set, and generates MikkTSpace
    tangents for a normal map where the file has none (along +u here: +x)."""
    maps = {
        "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicRoughnessTexture": {"index": 1}},
        "normalTexture": {"index": 1, "scale": 0.5},
        "occlusionTexture": {"index": 0, "texCoord": 1, "strength": 0.25},
        "alphaMode": "MASK",
        "alphaCutoff": 0.3,
    }
    samplers = [{"magFilter": 9728, "minFilter": 9984, "wrapS": 33071, "wrapT": 33648}]
    path = textured_gltf(tmp_path / "maps.gltf", maps, [checker(4), tilted_normal_map(0.0)], samplers, with_uv1=True)
    part = svo.load_scene(path).parts[0]
    m = part.material
    assert m.base_color_texture.wrap == ("clamp", "mirror")
    assert (m.base_color_texture.mag_filter, m.base_color_texture.min_filter, m.base_color_texture.mipmaps) == (
        "nearest",
        "nearest",
        "nearest",
    )
    assert m.occlusion_texture.uv_set == 1 and m.occlusion_strength == 0.25 and m.normal_scale == 0.5
    assert m.normal_texture.image is m.metallic_roughness_texture.image
    assert (m.alpha_mode, m.alpha_cutoff) == ("mask", pytest.approx(0.3))
    np.testing.assert_array_equal(m.base_color_texture.image, checker(4))
    assert part.mesh.uvs1 is not None
    t = part.mesh.tangents
    assert t is not None
    np.testing.assert_allclose(t, np.tile([1.0, 0.0, 0.0, 1.0], (len(t), 1)), atol=1e-5)


def test_gltf_external_non_power_of_two_images_srgb_and_linear(tmp_path):
    """An external 7x5 PNG (non-power-of-two) as the base-colour map and an external 5x3
    metallic-roughness map: the loaded images are the files' bytes, and the albedo is the base
    map's bilinear sample at each pixel's UV, decoded from sRGB (within 1/255). (The data maps
    are read linear: test_voxels_take_the_metallic_map_per_fragment.)"""
    rng = np.random.default_rng(3)
    base = np.concatenate([rng.integers(0, 256, (5, 7, 3), dtype=np.uint8), np.full((5, 7, 1), 255, np.uint8)], 2)
    mr = np.zeros((3, 5, 4), np.uint8)
    mr[..., 1], mr[..., 3] = 128, 255
    Image.fromarray(base).save(tmp_path / "base.png")
    Image.fromarray(mr).save(tmp_path / "mr.png")
    maps = {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicRoughnessTexture": {"index": 1}}}
    path = textured_gltf(tmp_path / "ext.gltf", maps, [base, mr])
    doc = json.loads(path.read_text())
    doc["images"] = [{"uri": "base.png"}, {"uri": "mr.png"}]
    path.write_text(json.dumps(doc))
    scene = svo.load_scene(path)
    m = scene.parts[0].material
    np.testing.assert_array_equal(m.base_color_texture.image, base)
    np.testing.assert_array_equal(m.metallic_roughness_texture.image, mr)
    scene.camera = CAMERA
    size = 40
    got = svo.Renderer(scene, levels=4).render(size, size, output="albedo")
    u, v = pixel_uvs(size)
    want = bilinear(srgb_decode(base[..., :3]), u, v, ("repeat", "repeat"))
    np.testing.assert_allclose(got, want, atol=1.0 / 255)


def test_gltf_unlit_and_a_missing_image_file(tmp_path):
    path = textured_gltf(
        tmp_path / "u.gltf",
        {"extensions": {"KHR_materials_unlit": {}}, "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}},
        [checker(2)],
    )
    doc = json.loads(path.read_text())
    doc["extensionsUsed"] = ["KHR_materials_unlit"]
    path.write_text(json.dumps(doc))
    assert svo.load_scene(path).parts[0].material.unlit
    missing = textured_gltf(
        tmp_path / "m.gltf",
        {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}},
        [checker(2)],
        image_uri="wood%20grain.png",
    )
    with pytest.raises(svo.FileError, match="wood grain.png"):
        svo.load_scene(missing)


def test_masked_holes_let_light_through_the_shadow_maps():
    """An occluder over a floor, its left half alpha 0: MASKed, the floor under that half is lit
    (the shadow map cut the hole too) and under the other half shadowed; opaque, both shadowed."""
    img = np.full((2, 2, 4), 200, np.uint8)
    img[:, 0, 3] = 0
    tex = svo.Texture(img, mag_filter="nearest")
    occluder = svo.Mesh(
        np.array([[-1, 1, 1], [1, 1, 1], [1, 1, -1], [-1, 1, -1]], float),
        FACES,
        uvs=np.array([[0, 1], [1, 1], [1, 0], [0, 0]], float),
    )
    floor = svo.Mesh(np.array([[-3, 0, 3], [3, 0, 3], [3, 0, -3], [-3, 0, -3]], float), FACES)
    seen = {}
    for mode in ("mask", "opaque"):
        scene = svo.Scene().add_mesh(floor, material=svo.Material((0.8, 0.8, 0.8), roughness=1.0, specular=0.0))
        scene.add_mesh(occluder, material=svo.Material((0.5, 0.5, 0.5), base_color_texture=tex, alpha_mode=mode))
        scene.add_light(svo.Light("directional", 3.0, direction=(0.0, -1.0, 0.0)))
        scene.camera = svo.Camera((0.0, 0.5, 4.0), (0.0, 0.3, 0.0), fov=40)
        seen[mode] = svo.Renderer(scene, levels=5).render(64, 64, output="direct")
    # Floor just in front of the occluder's middle, left (x < 0) and right of the centre line.
    row = slice(36, 42)
    left, right = np.s_[row, 20:28], np.s_[row, 36:44]
    lit = 0.8 / np.pi * 3.0
    assert seen["mask"][left].mean() == pytest.approx(lit, rel=0.1)
    assert seen["mask"][right].mean() < 0.1 * lit and seen["opaque"][left].mean() < 0.1 * lit


def voxel_quad(texture, z=0.45):
    """The unit square at height z, u along x and v along y, for an 8^3 grid over the unit cube."""
    v = np.array([[0, 0, z], [1, 0, z], [1, 1, z], [0, 1, z]], np.float64)
    return svo.Mesh(v, FACES, uvs=v[:, :2], texture=texture)


def test_voxel_colours_are_the_textures_mean_over_each_voxels_footprint():
    """A 64-texel noise texture on a square voxelized at 8^3: each voxel covers 8x8 texels, and
    its colour is their box-filtered mean (of linear light; within 2/255 of the 8-bit linear
    colours), not the texture at the square's four corners."""
    rng = np.random.default_rng(11)
    img = np.concatenate([rng.integers(0, 256, (64, 64, 3), dtype=np.uint8), np.full((64, 64, 1), 255, np.uint8)], 2)
    vox = svo.voxelize(voxel_quad(svo.Texture(img)), 8, origin=(0, 0, 0), size=1.0)
    assert len(vox.coords) == 64 and (vox.coords[:, 2] == 3).all()
    means = srgb_decode(img[..., :3]).reshape(8, 8, 8, 8, 3).mean(axis=(1, 3))  # [v block, u block]
    got = vox.colors[:, :3] / 255.0
    want = means[vox.coords[:, 1], vox.coords[:, 0]]
    np.testing.assert_allclose(got, want, atol=2.5 / 255)
    assert got.std(axis=0).min() > 0.02  # the texture's detail, not one colour


def test_voxels_take_the_metallic_map_per_fragment(tmp_path):
    """A noise base-colour map and a noise metallic map (blue) on a square filling an 8^3 grid:
    each leaf's colour is the box-filtered mean over its 8x8 texels of base x (1 - metallic x
    blue), the diffuse albedo texel by texel (within 3/255), not the maps at the corners."""
    rng = np.random.default_rng(5)
    opaque = np.full((64, 64, 1), 255, np.uint8)
    base = np.concatenate([rng.integers(0, 256, (64, 64, 3), dtype=np.uint8), opaque], 2)
    metal = np.concatenate([rng.integers(0, 256, (64, 64, 3), dtype=np.uint8), opaque], 2)
    material = svo.Material(
        base_color=(1, 1, 1),
        metallic=0.7,
        base_color_texture=svo.Texture(base),
        metallic_roughness_texture=svo.Texture(metal),
    )
    v = np.array([[0, 0, 0.4375], [1, 0, 0.4375], [1, 1, 0.4375], [0, 1, 0.4375]], np.float64)
    scene = svo.Scene().add_mesh(svo.Mesh(v, FACES, uvs=v[:, :2]), material=material)
    scene.build_octree(3, tmp_path / "q.svo", tile_levels=3, origin=(0, 0, 0), size=1.0)
    octree = svo.load_octree(tmp_path / "q.svo")
    leaves = octree.leaf_coords()
    assert len(leaves) == 64 and (leaves[:, 2] == 3).all()
    diffuse = srgb_decode(base[..., :3]) * (1 - 0.7 * metal[..., 2:3] / 255.0)
    means = diffuse.reshape(8, 8, 8, 8, 3).mean(axis=(1, 3))  # [v block, u block]
    # The leaves' values as the reference octree holds them; sampled through the brick lattice.
    values = [np.zeros((1 << d,) * 3 + (4,)) for d in range(4)]
    values[3][leaves[:, 0], leaves[:, 1], leaves[:, 2], :3] = means[leaves[:, 1], leaves[:, 0]]
    values[3][leaves[:, 0], leaves[:, 1], leaves[:, 2], 3] = 1.0
    values[2][..., 3] = values[3][..., 3].reshape(4, 2, 4, 2, 4, 2).max(axis=(1, 3, 5))
    u = leaves + 0.5
    got = octree.sample(octree.origin + u * octree.voxel_size)
    want = ref.octree_sample(values, u, 3, quantize=False)
    np.testing.assert_allclose(got, want, atol=3 / 255 + 0.01)
    # The voxels differ far more than the tolerance: their detail is what is compared.
    assert np.abs(got[:, :3] - want[:, :3]).max() < 0.5 * np.abs(want[:, :3] - want[:, :3].mean(0)).max()


def test_an_emissive_maps_detail_glows_into_the_cones():
    """A glowing wall whose emissive map is black at its corners and white in a stripe down the
    middle lights the floor below it: the voxels take the map per fragment (read at the
    vertices, the wall would glow not at all)."""
    img = np.zeros((16, 16, 4), np.uint8)
    img[..., 3] = 255
    img[:, 6:10, :3] = 255
    wall = svo.Material((0, 0, 0), emissive=(4.0, 4.0, 4.0), emissive_texture=svo.Texture(img))
    lit = {}
    for glowing in (True, False):
        scene = svo.Scene().add_mesh(square(), material=wall if glowing else svo.Material((0, 0, 0)))
        floor = svo.Mesh(np.array([[-1, -1, 0], [1, -1, 0], [1, -1, 2], [-1, -1, 2]], float), FACES)
        scene.add_mesh(floor, material=svo.Material((0.8, 0.8, 0.8), roughness=1.0, specular=0.0))
        scene.camera = svo.Camera((0.0, 0.6, 3.2), (0.0, -0.6, 0.0), fov=50.0)
        lit[glowing] = svo.Renderer(scene, levels=5).render(48, 48, output="indirect_diffuse")
    floor_px = np.s_[34:46, 8:40]
    assert lit[True][floor_px].mean() > 0.02 and lit[False][floor_px].max() == 0.0, lit[True][floor_px].mean()


def test_masked_texels_leave_no_voxels_and_files_carry_their_textures(tmp_path):
    """glTF MASK: the transparent half of the texture makes no voxels; an OBJ's map_Kd and a
    glTF's base-colour texture colour the voxels per fragment."""
    img = np.zeros((8, 8, 4), np.uint8)
    img[:, :, 0] = 255
    img[:, 4:, 3] = 255  # right half opaque
    path = textured_gltf(
        tmp_path / "mask.gltf", {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}, "alphaMode": "MASK"}, [img]
    )
    vox = svo.voxelize(path, 8, origin=(-1, -1, -1), size=2.0)
    assert len(vox.coords) > 0 and (vox.coords[:, 0] >= 4).all()
    # OBJ + MTL with map_Kd: half red, half blue along u.
    tex = np.zeros((4, 4, 3), np.uint8)
    tex[:, :2, 0] = 255
    tex[:, 2:, 2] = 255
    Image.fromarray(tex).save(tmp_path / "half.png")
    (tmp_path / "q.mtl").write_text("newmtl m\nKd 1 1 1\nmap_Kd half.png\n")
    obj = ["mtllib q.mtl", "v 0 0 0.45", "v 1 0 0.45", "v 1 1 0.45", "v 0 1 0.45"]
    obj += ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1", "usemtl m", "f 1/1 2/2 3/3", "f 1/1 3/3 4/4"]
    (tmp_path / "q.obj").write_text("\n".join(obj) + "\n")
    vox = svo.voxelize(tmp_path / "q.obj", 8, origin=(0, 0, 0), size=1.0)
    x = vox.coords[:, 0]  # away from u = 0 and 1, where repeat wrapping blends the two edges
    left, right = vox.colors[(x >= 1) & (x <= 2)], vox.colors[(x >= 5) & (x <= 6)]
    assert (left[:, 0] > 200).all() and (left[:, 2] < 30).all()
    assert (right[:, 2] > 200).all() and (right[:, 0] < 30).all()
    (tmp_path / "half.png").unlink()
    with pytest.raises(svo.FileError, match="half.png"):
        svo.load_mesh(tmp_path / "q.obj")


def textured_room():
    """The Cornell box with checker-textured floor and back wall (a 16-texel checker repeated 4
    times: 64 checks a side, trilinear: the camera's pixel footprint filters it, as Mitsuba's
    supersampling does); the point light."""
    box = svo.Scene.cornell_box(mesh=None)
    checks = ((np.arange(16)[:, None] + np.arange(16)[None, :]) % 2 == 1)[..., None]
    img = np.where(checks, np.array([235, 225, 210, 255], np.uint8), np.array([90, 60, 40, 255], np.uint8))
    tex = svo.Texture(img)
    material = svo.Material(base_color=(1, 1, 1), roughness=1.0, specular=0.0, base_color_texture=tex)
    scene = svo.Scene()
    for part in box.parts:
        v = part.mesh.vertices
        mesh, mat = part.mesh, part.material
        if np.ptp(v[:, 1]) == 0 and v[0, 1] == 0:  # the floor: u along x, v along z
            mesh, mat = svo.Mesh(v, mesh.faces, uvs=np.stack([(v[:, 0] + 1) * 2, (v[:, 2] + 1) * 2], axis=1)), material
        elif np.ptp(v[:, 2]) == 0:  # the back wall: u along x, v down from the top
            mesh, mat = svo.Mesh(v, mesh.faces, uvs=np.stack([(v[:, 0] + 1) * 2, (2 - v[:, 1]) * 2], axis=1)), material
        scene.add_mesh(mesh, part.transform, mat)
    for light in box.lights:
        scene.add_light(light)
    scene.camera = box.camera
    return scene


def test_textured_room_against_mitsuba():
    """The textured room against Mitsuba 3's path tracer (the same scene, its bitmap texture the
    map's texels), our frame supersampled 2x2 as Mitsuba's pixels average 64-128 samples over
    their area: the issue's goals, direct light HDR-FLIP below 0.05 and the full image below 0.1.
    Measured: 0.033 and 0.094 (0.034 before anisotropic filtering; one sample a pixel: 0.060
    and 0.104; 4x4: 0.020 and 0.090)."""
    from svo import mitsuba_ref

    scene = textured_room()
    size = 96
    r = svo.Renderer(scene, levels=7)
    direct = mitsuba_ref.compare(
        r.render(size, size, output="direct", supersample=2),
        mitsuba_ref.render_reference(scene, size, size, spp=64, max_depth=2),
    )
    full = mitsuba_ref.compare(
        r.render(size, size, supersample=2), mitsuba_ref.render_reference(scene, size, size, spp=128, max_depth=3)
    )
    print("textured room FLIP: direct", direct["flip"], "full", full["flip"])
    assert direct["flip"] < 0.05 and full["flip"] < 0.1, (direct["flip"], full["flip"])


def test_a_floor_seen_at_a_grazing_angle_keeps_its_stripes():
    """Anisotropic filtering: stripes across a long floor (varying along u, constant along v, the
    view's depth) keep their contrast where the pixel's footprint is several texels deep but about
    one wide, which one trilinear tap at the long side's level blurs to grey; both keep the mean."""
    img = np.zeros((64, 64, 4), np.uint8)
    img[..., 3] = 255
    img[:, (np.arange(64) // 4) % 2 == 1, :3] = 255  # stripes 4 texels wide along u
    tex = svo.Texture(img)
    v = np.array([[-1, 0, 0], [1, 0, 0], [1, 0, -20], [-1, 0, -20]], float)
    uvs = np.array([[0, 0], [1, 0], [1, 8], [0, 8]], float)
    floor = svo.Mesh(v, FACES, uvs=uvs)
    scene = svo.Scene().add_mesh(floor, material=svo.Material(base_color=(1, 1, 1), base_color_texture=tex))
    scene.add_light(svo.Light("directional", 3.0, direction=(0.0, -1.0, 0.0)))
    camera = svo.Camera((0.0, 0.25, 0.3), (0.0, 0.0, -6.0), fov=40)
    # The same shaders with one tap a lookup: the isotropic filter.
    line = "    let n = select(1u, u32(clamp(ceil(ratio - 1e-3), 1.0, f32(MAX_ANISO))), major > 1.0);"
    isotropic = f"{line}\n----\n    let n = 1u;"

    def albedo(patch=None):
        with svo.override_settings(shader_patch=patch):
            return svo.Renderer(scene, levels=4).render(96, 96, camera, output="albedo")[..., 1]

    aniso, iso = albedo(), albedo(isotropic)
    # Rows between the horizon (row 44) and the near floor, where the footprint is 2-8 texels
    # deep; the middle columns are on the floor in each (about 4 pixels a stripe there).
    far = np.s_[50:64, 40:56]
    assert np.abs(aniso[far].mean(axis=1) - 0.5).max() < 0.12  # on the floor, the stripes' mean
    contrast = [float(a[far].std(axis=1).mean()) for a in (aniso, iso)]
    assert contrast[0] > 0.35 and contrast[0] > 1.5 * contrast[1], contrast
    np.testing.assert_allclose(aniso[far].mean(), iso[far].mean(), rtol=0.1)
