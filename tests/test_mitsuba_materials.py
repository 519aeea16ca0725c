"""The renderer's material maps against Mitsuba 3's path tracer (svo.mitsuba_ref): normal maps,
metallic-roughness maps, alpha MASK, a textured Cornell box with all of them, a glTF box and the
DamagedHelmet under a sky. Each test states the HDR-FLIP it measured (llvmpipe, in pytest, with
the Mitsuba variant mitsuba_ref.mitsuba_variant() picks) and checks that a deliberately wrong
reference (the normal map's green flipped, the metallic map ignored, the mask ignored) fails the
tolerance, so that the tolerance could catch a real bug."""

import dataclasses

import numpy as np
import pytest
from test_textures import CAMERA, FACES, square, textured_room

import svo
from conftest import shared
from svo import mitsuba_ref


def flip(test, scene, size, spp, max_depth, camera=None):
    ref = mitsuba_ref.render_reference(scene, size, size, camera=camera, spp=spp, max_depth=max_depth)
    return mitsuba_ref.compare(test, ref)["flip"]


def with_material(scene, index, **changes):
    """A copy of ``scene`` whose part ``index`` has its material changed."""
    out = svo.Scene(environment=scene.environment)
    for i, part in enumerate(scene.parts):
        m = dataclasses.replace(part.material, **changes) if i == index else part.material
        out.add_mesh(part.mesh, part.transform, m)
    for light in scene.lights:
        out.add_light(light)
    out.camera = scene.camera
    return out


def encode_normals(n):
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    rgb = np.round((n * 0.5 + 0.5) * 255).astype(np.uint8)
    return np.concatenate([rgb, np.full(n.shape[:-1] + (1,), 255, np.uint8)], axis=-1)


def bumpy_normal_map(size=32, bumps=3):
    """Ridges across the image, tilted up and down the image (green) and, weaker, left and right
    (red): a green flip swaps the lit and the shaded sides of each ridge."""
    t = (np.arange(size) + 0.5) / size
    u, v = np.meshgrid(t, t)
    x = 0.3 * np.sin(2 * np.pi * bumps * u)
    y = 0.6 * np.sin(2 * np.pi * bumps * v)
    return encode_normals(np.stack([x, y, np.ones_like(x)], axis=-1))


def flipped_green(texture):
    img = texture.image.copy()
    img[..., 1] = 255 - img[..., 1]
    return dataclasses.replace(texture, image=img)


def wall_scene(material, mesh=None):
    scene = svo.Scene().add_mesh(mesh or square(), material=material)
    scene.add_light(svo.Light("point", 4.0, position=(0.4, 1.6, 1.6)))
    scene.camera = CAMERA
    return scene


def test_normal_map_green_convention_matches_mitsuba():
    """A constant map tilted towards the image's +y (green up, glTF's convention) under a light
    from +y, on the square with its image upright and with its v mirrored: Mitsuba's normalmap
    builds its frame as (dp/du, n x dp/du), so the upright image needs no green flip and the
    mirrored faces get a negated green (the reference splits the mesh by handedness). Both pixels
    agree with the renderer within 0.1% (measured 0.02%); the plain, unsplit Mitsuba frame gives
    0.76 instead of 0.39 on the mirrored square."""
    n = np.array([0.0, np.sin(0.5), np.cos(0.5)])
    tex = svo.Texture(np.tile(encode_normals(n), (4, 4, 1)), mag_filter="nearest")
    lit = {}
    for mirrored in (False, True):
        mesh = square((0, 1), (1, 0)) if mirrored else square()
        scene = svo.Scene().add_mesh(
            mesh, material=svo.Material((0.8,) * 3, roughness=1.0, specular=0.0, normal_texture=tex)
        )
        scene.add_light(svo.Light("directional", 3.0, direction=(0.0, -0.5, -0.866)))
        scene.camera = CAMERA
        got = svo.Renderer(scene, levels=4).render(16, 16, output="direct")[8, 8]
        ref = mitsuba_ref.render_reference(scene, 16, 16, spp=4, max_depth=2)[8, 8]
        print("green tilt, mirrored" if mirrored else "green tilt, upright", got[0], ref[0])
        np.testing.assert_allclose(got, ref, rtol=1e-3)
        lit[mirrored] = got[0]
    assert lit[False] > 1.5 * lit[True]  # the mirrored image tilts the normal away from the light


def test_normal_mapped_wall_against_mitsuba():
    """Ridges of a bilinear 32-texel normal map over 64 pixels (magnified: no mip-mapping to tell
    the two apart), a point light above and to the right, direct light. A Lambertian wall measures
    HDR-FLIP 0.008, with the normal scale 1.5 0.014, a rough metal one 0.020, a dielectric with
    glTF's specular 0.008 (tolerance 0.035). The reference with the green flipped measures 0.49
    and fails. (Against Mitsuba's principled BSDF, the reference's before its glTF plugin, the
    dielectric measured 0.063: the bent normals put much of the wall at grazing angles to the
    light, where Disney's diffuse lobe is up to 30% brighter than glTF's Lambertian one.)"""
    tex = svo.Texture(bumpy_normal_map())
    lambert = svo.Material((0.8, 0.75, 0.7), roughness=1.0, specular=0.0, normal_texture=tex)
    metal = svo.Material((0.8, 0.75, 0.7), metallic=1.0, roughness=0.6, normal_texture=tex)
    size = 64
    results = {}
    for name, material in (
        ("lambert", lambert),
        ("scale 1.5", dataclasses.replace(lambert, normal_scale=1.5)),
        ("metal", metal),
        ("dielectric", dataclasses.replace(lambert, specular=0.5)),
    ):
        scene = wall_scene(material)
        got = svo.Renderer(scene, levels=5).render(size, size, output="direct")
        results[name] = flip(got, scene, size, spp=32, max_depth=2)
        if name == "lambert":
            wrong = flip(got, with_material(scene, 0, normal_texture=flipped_green(tex)), size, spp=32, max_depth=2)
    print("normal-mapped wall FLIP", results, "green flipped", wrong)
    assert max(results.values()) < 0.035, results
    assert wrong > 0.035, wrong


def metallic_roughness_map():
    """2x2 checks: metallic and rough (blue 255, green 230), dielectric and smooth (0, 70)."""
    img = np.zeros((2, 2, 4), np.uint8)
    img[..., 3] = 255
    metal = np.array([[True, False], [False, True]])
    img[..., 2] = np.where(metal, 255, 0)
    img[..., 1] = np.where(metal, 230, 70)
    return svo.Texture(img, mag_filter="nearest")


def test_metallic_roughness_panel_against_mitsuba():
    """A checker of metallic/rough and dielectric/smooth quarters (the factors 1 and 1 times the
    map), a gold-ish base colour, a point light glinting in the smooth quarters, direct light:
    measured HDR-FLIP 0.0041 (tolerance 0.03; 0.0095 against Mitsuba's principled BSDF, whose
    diffuse lobe is Disney's, not glTF's Lambertian). With the metallic map ignored (metallic and roughness the factors,
    1 and 1, everywhere) the reference measures 0.41, with roughness alone ignored 0.21: both fail."""
    mr = metallic_roughness_map()
    material = svo.Material((0.9, 0.65, 0.3), metallic=1.0, roughness=1.0, metallic_roughness_texture=mr)
    scene = wall_scene(material)
    size = 64
    got = svo.Renderer(scene, levels=5).render(size, size, output="direct")
    right = flip(got, scene, size, spp=64, max_depth=2)
    ignored = flip(got, with_material(scene, 0, metallic_roughness_texture=None), size, spp=64, max_depth=2)
    img = mr.image.copy()
    img[..., 1] = 255
    rough = flip(
        got, with_material(scene, 0, metallic_roughness_texture=svo.Texture(img, mag_filter="nearest")), size, 64, 2
    )
    print("metallic-roughness panel FLIP", right, "map ignored", ignored, "roughness ignored", rough)
    assert right < 0.03, right
    assert ignored > 0.03 and rough > 0.03, (ignored, rough)


def leaf_alpha(size=32):
    """A leaf: an ellipse tilted 30 degrees with a hole in it, alpha 255 inside, 0 outside."""
    t = (np.arange(size) + 0.5) / size * 2 - 1
    x, y = np.meshgrid(t, t)
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    a, b = c * x + s * y, -s * x + c * y
    inside = (a / 0.95) ** 2 + (b / 0.5) ** 2 < 1.0
    hole = (a - 0.3) ** 2 + b**2 < 0.15**2
    return np.where(inside & ~hole, 255, 0).astype(np.uint8)


def leaf_mesh(center, half=0.5, tilt=0.0):
    """The leaf's square, facing +z, turned ``tilt`` degrees about x (its top towards -z)."""
    c, s = np.cos(np.radians(tilt)), np.sin(np.radians(tilt))
    corners = np.array([[-half, -half], [half, -half], [half, half], [-half, half]], float)
    v = np.stack([corners[:, 0], corners[:, 1] * c, -corners[:, 1] * s], axis=1) + np.asarray(center, float)
    return svo.Mesh(v, FACES, uvs=np.array([[0, 1], [1, 1], [1, 0], [0, 0]], float))


def leaf_material():
    img = np.zeros((32, 32, 4), np.uint8)
    img[..., :3] = (60, 150, 40)
    img[..., 3] = leaf_alpha()
    return svo.Material((1, 1, 1), roughness=1.0, specular=0.0, base_color_texture=svo.Texture(img), alpha_mode="mask")


def test_masked_leaf_against_mitsuba():
    """A MASKed leaf (an ellipse with a hole, bilinear 32-texel alpha) before a wall, a light from
    the upper left casting its shadow on the wall beside it: the wall shows through the leaf's
    holes and the light through its shadow's. Direct light, measured HDR-FLIP 0.033 (tolerance
    0.05: the renderer tests alpha after its bilinear filter, the reference on 8x upsampled
    texels, and the shadow map's texels blur the shadow's edge); the reference with the mask
    ignored (the leaf's whole square opaque) measures 0.51."""
    wall = svo.Material((0.8, 0.8, 0.8), roughness=1.0, specular=0.0)
    scene = svo.Scene().add_mesh(square(), material=wall)
    scene.add_mesh(leaf_mesh((-0.15, 0.1, 0.45), half=0.55), material=leaf_material())
    scene.add_light(svo.Light("directional", 3.0, direction=(0.5, -0.3, -0.8)))
    scene.camera = CAMERA
    size = 64
    got = svo.Renderer(scene, levels=6).render(size, size, output="direct")
    right = flip(got, scene, size, spp=64, max_depth=2)
    opaque = flip(got, with_material(scene, 1, alpha_mode="opaque"), size, spp=64, max_depth=2)
    print("masked leaf FLIP", right, "mask ignored", opaque)
    assert right < 0.05, right
    assert opaque > 0.05, opaque


def material_room():
    """The textured room (checker floor and back wall) with the left wall normal-mapped, the
    right wall metallic-roughness-mapped and a MASKed leaf hanging in the middle."""
    scene = textured_room()
    out = svo.Scene()
    for part in scene.parts:
        v = part.mesh.vertices
        mesh, mat = part.mesh, part.material
        if np.ptp(v[:, 0]) == 0 and v[0, 0] < 0:  # the left wall: u along z, v down from the top
            uvs = np.stack([(v[:, 2] + 1) * 0.5, (2 - v[:, 1]) * 0.5], axis=1)
            mesh = svo.Mesh(v, mesh.faces, uvs=uvs)
            mat = dataclasses.replace(mat, normal_texture=svo.Texture(bumpy_normal_map()))
        elif np.ptp(v[:, 0]) == 0 and v[0, 0] > 0:  # the right wall
            uvs = np.stack([(1 - v[:, 2]) * 2, (2 - v[:, 1]) * 2], axis=1)
            mesh = svo.Mesh(v, mesh.faces, uvs=uvs)
            mat = dataclasses.replace(
                mat, metallic=1.0, roughness=1.0, metallic_roughness_texture=metallic_roughness_map()
            )
        out.add_mesh(mesh, part.transform, mat)
    out.add_mesh(leaf_mesh((0.0, 1.1, 0.1), half=0.45, tilt=60.0), material=leaf_material())
    for light in scene.lights:
        out.add_light(light)
    out.camera = scene.camera
    return out


def test_material_room_against_mitsuba():
    """The issue's textured room: a 64-check checker floor and back wall, a normal-mapped left
    wall, a metallic-roughness-mapped right wall and a MASKed leaf tilted under the light, 96x96.
    Mitsuba's pixels box-filter 64-128 samples; our direct light is supersampled 3x3, the full
    image 2x2. Measured HDR-FLIP: direct 0.035, the issue's goal 0.05 met (2x2: 0.053, 4x4:
    0.031); the full image 0.151 (goal 0.1, not met; 3x3 or 4x4 change it by 0.002). The direct
    light's rest is the edges of the metal wall's nearest-filtered checks (the renderer filters
    the map, Mitsuba the shading) and of the leaf's shadow map. The full image's is mostly the
    indirect light under the leaf, 1.3x the reference's: the cones see the thin leaf from below
    as the voxels' one-sided lobe has it, transparent, where the path tracer finds it opaque and
    dark (with the reference's pixels there, 0.100). Two 128-sample references differ by 0.082.
    Before the G-buffer mirrored mapped normals turned from the eye and the reference evaluated
    glTF's BRDF, the direct light measured 0.081 at 2x2. The plain checker room meets both goals
    (0.033, 0.094: test_textures.py). With the normal map's green flipped the direct reference
    measures 0.091, with the leaf's mask ignored 0.343: both fail."""
    scene = material_room()
    size = 96
    r = svo.Renderer(scene, levels=7)
    direct_img = r.render(size, size, output="direct", supersample=3)
    direct = flip(direct_img, scene, size, spp=64, max_depth=2)
    full = flip(r.render(size, size, supersample=2), scene, size, spp=128, max_depth=3)
    left = next(i for i, p in enumerate(scene.parts) if p.material.normal_texture is not None)
    green = flip(
        direct_img,
        with_material(scene, left, normal_texture=flipped_green(scene.parts[left].material.normal_texture)),
        size,
        spp=64,
        max_depth=2,
    )
    unmasked = flip(direct_img, with_material(scene, len(scene.parts) - 1, alpha_mode="opaque"), size, 64, 2)
    print("material room FLIP: direct", direct, "full", full, "green flipped", green, "mask ignored", unmasked)
    assert direct < 0.05 and full < 0.19, (direct, full)
    assert green > 0.05 and unmasked > 0.05, (green, unmasked)


def floor(half=2.0):
    v = np.array([[-half, 0, half], [half, 0, half], [half, 0, -half], [-half, 0, -half]], float)
    return svo.Mesh(v, FACES)


def test_gltf_box_under_a_sky_against_mitsuba():
    """The shared glTF Box (red, roughness 1, glTF's default 0.04 specular) standing on a grey
    floor under a uniform white sky, two bounces against Mitsuba's max_depth 3, full image:
    measured HDR-FLIP 0.083 (tolerance 0.1); the same box Lambertian (specular 0) 0.071
    (tolerance 0.09). The specular cone is weighted by the GGX lobe's directional albedo; weighted
    by Schlick's Fresnel at the view angle, as it was, the box measured 0.189 (its top, seen at
    grazing, reflected 0.32 of the sky where Mitsuba's rough lobe reflects about 0.035)."""
    box = svo.load_scene(shared("gltf/Box/Box.glb"))
    scene = svo.Scene(environment=svo.Environment(color=(1, 1, 1), intensity=1.0))
    scene.add_mesh(floor(), material=svo.Material.diffuse((0.5, 0.5, 0.5)))
    for part in box.parts:
        t = np.eye(4)
        t[1, 3] = 0.5
        scene.add_mesh(part.mesh, t @ part.transform, part.material)
    scene.camera = svo.Camera((1.6, 1.5, 2.4), (0.0, 0.4, 0.0), fov=45)
    size = 64
    got = svo.Renderer(scene, levels=6, bounces=2).render(size, size)
    result = flip(got, scene, size, spp=128, max_depth=3)
    lambert = with_material(scene, 1, specular=0.0)
    plain = flip(svo.Renderer(lambert, levels=6, bounces=2).render(size, size), lambert, size, spp=128, max_depth=3)
    print("glTF box under a sky FLIP", result, "specular 0", plain)
    assert result < 0.1 and plain < 0.09, (result, plain)


def test_damaged_helmet_under_a_sky_against_mitsuba():
    """The shared DamagedHelmet (base colour, metallic-roughness, normal, occlusion and emissive
    maps, 2048 texels) under a uniform sky, 96x96, two bounces against Mitsuba's max_depth 3,
    full image: measured HDR-FLIP 0.061 (tolerance 0.075), the helmet 2% darker on average than
    the reference; 0.049 against Mitsuba's principled BSDF, the reference's before its glTF
    plugin, whose diffuse lobe is brighter at grazing angles.
    The reference ignores the occlusion map (a path tracer finds the occlusion itself); the
    renderer's maps are mip-mapped, Mitsuba supersamples the full-resolution texels."""
    scene = svo.load_scene(shared("gltf/DamagedHelmet/DamagedHelmet.glb"))
    scene.environment = svo.Environment(color=(1, 1, 1), intensity=1.0)
    scene.camera = svo.Camera((0.0, 0.0, 3.0), (0.0, 0.0, 0.0), fov=45)
    size = 96
    got = svo.Renderer(scene, levels=7, bounces=2).render(size, size)
    result = flip(got, scene, size, spp=128, max_depth=3)
    print("DamagedHelmet under a sky FLIP", result)
    assert result < 0.075, result


def test_the_reference_models_maps_and_refuses_what_it_cannot():
    """Normal, metallic-roughness, emissive and occlusion maps, MASK and BLEND now map to Mitsuba;
    maps reading different UV sets, emitters with alpha holes and vertex alpha with MASK are
    refused."""
    nm = svo.Texture(bumpy_normal_map(8))
    rgba = svo.Texture(np.full((2, 2, 4), 200, np.uint8))
    for material in (
        svo.Material(normal_texture=nm, occlusion_texture=rgba),
        svo.Material(metallic=1.0, metallic_roughness_texture=rgba, emissive=(1, 1, 1), emissive_texture=rgba),
        svo.Material(base_color_texture=rgba, alpha_mode="mask"),
        svo.Material(alpha=0.5, alpha_mode="blend"),
        svo.Material(base_color_texture=rgba, unlit=True),
    ):
        d = mitsuba_ref.to_mitsuba(wall_scene(material), 8, 8)
        assert "part0" in d
    uv1 = square(uvs1=np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float))
    two_sets = svo.Material(base_color_texture=rgba, normal_texture=dataclasses.replace(nm, uv_set=1))
    with pytest.raises(svo.ArgumentError, match="UV set"):
        mitsuba_ref.to_mitsuba(wall_scene(two_sets, uv1), 8, 8)
    with pytest.raises(svo.ArgumentError, match="emitter"):
        mitsuba_ref.to_mitsuba(wall_scene(svo.Material(emissive=(1, 1, 1), alpha=0.5, alpha_mode="blend")), 8, 8)
    colors = np.tile([[255, 255, 255, 100]], (4, 1)).astype(np.uint8)
    with pytest.raises(svo.ArgumentError, match="alpha"):
        mitsuba_ref.to_mitsuba(wall_scene(svo.Material(alpha_mode="mask"), square(colors=colors)), 8, 8)
