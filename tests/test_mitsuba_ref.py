"""The Mitsuba path-traced reference: svo's units and camera conventions against closed-form
radiance, HDR-FLIP comparison, and the Cornell box. Small images: a few seconds on 2 cores."""

import math

# Test dependencies (pyproject's `test` extra): a missing one fails this module, never skips it.
import flip_evaluator  # noqa: F401
import mitsuba  # noqa: F401
import numpy as np
import pytest

from conftest import quad_mesh
from svo.errors import ArgumentError
from svo.mesh import Mesh
from svo.mitsuba_ref import compare, mitsuba_variant, render_reference, to_mitsuba
from svo.scene import Camera, Light, Material, Scene

WHITE = Material.diffuse((0.5, 0.5, 0.5))


def plane(half=20.0, normal_up=True):
    """The square |x|, |z| <= half at y = 0, its winding facing up (+y) or down."""
    corners = [(-half, 0, -half), (-half, 0, half), (half, 0, half), (half, 0, -half)]
    return quad_mesh(corners if normal_up else corners[::-1])


def xy_quad(x0, x1, y0, y1, z=0.0, color=None):
    """The rectangle [x0, x1] x [y0, y1] at height z, facing +z."""
    return quad_mesh([(x0, y0, z), (x1, y0, z), (x1, y1, z), (x0, y1, z)], color)


def test_variant_is_a_cpu_rgb_variant():
    assert mitsuba_variant() in ("llvm_ad_rgb", "scalar_rgb")


@pytest.mark.parametrize("normal_up", [True, False], ids=["facing-light", "facing-away"])
def test_point_light_radiance_is_rho_i_over_pi_d2(normal_up):
    # Both windings: surfaces are two-sided.
    rho, intensity, d = 0.5, 2.0, 1.0
    scene = Scene().add_mesh(plane(normal_up=normal_up), material=WHITE)
    scene.add_light(Light("point", intensity=intensity, position=(0.0, d, 0.0)))
    fov, height, n = 30.0, 2.0, 33
    camera = Camera((0.0, height, 0.0), (0.0, 0.0, 0.0), up=(0.0, 0.0, -1.0), fov=fov)
    img = render_reference(scene, n, n, camera, spp=64, max_depth=2)
    assert img.shape == (n, n, 3) and img.dtype == np.float32
    centre = img[n // 2, n // 2]
    np.testing.assert_allclose(centre, rho * intensity / (math.pi * d**2), rtol=0.01)
    # Off the axis, the floor point at horizontal distance r gets I cos(theta) / (d^2 + r^2); each
    # pixel averages its footprint.
    s = 8
    t = ((np.arange(n * s) + 0.5) / (n * s) * 2.0 - 1.0) * height * math.tan(math.radians(fov / 2))
    d2 = d**2 + t[:, None] ** 2 + t[None, :] ** 2
    expected = (rho / math.pi * intensity * (d / np.sqrt(d2)) / d2).reshape(n, s, n, s).mean(axis=(1, 3))
    np.testing.assert_allclose(img[..., 1], expected, rtol=0.01)


def test_directional_light_radiance_is_rho_e_cos_over_pi():
    rho, irradiance, theta = (0.2, 0.5, 0.8), 3.0, math.radians(60.0)
    c, s = math.cos(theta), math.sin(theta)
    tilt = np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]], float)  # about x
    scene = Scene().add_mesh(plane(), tilt, Material.diffuse(rho))
    scene.add_light(Light("directional", intensity=irradiance, direction=(0.0, -1.0, 0.0)))
    normal = tilt[:3, :3] @ np.array([0.0, 1.0, 0.0])
    camera = Camera(tuple(3.0 * normal), (0.0, 0.0, 0.0), up=(1.0, 0.0, 0.0), fov=30.0)
    img = render_reference(scene, 16, 16, camera, spp=4, max_depth=3)
    expected = np.array(rho) * irradiance * c / math.pi
    np.testing.assert_allclose(img.reshape(-1, 3), np.broadcast_to(expected, (256, 3)), rtol=0.005)


def test_spot_light_has_gltf_falloff():
    rho, intensity, inner, outer = 0.5, 2.0, 0.3, 0.7
    scene = Scene().add_mesh(plane(), material=WHITE)
    scene.add_light(
        Light("spot", intensity, position=(0, 1, 0), direction=(0, -1, 0), inner_cone=inner, outer_cone=outer)
    )
    n, half = 33, 1.5  # the camera sees |x|, |z| <= half of the floor
    camera = Camera((0.0, half, 0.0), (0.0, 0.0, 0.0), up=(0.0, 0.0, -1.0), fov=90.0)
    img = render_reference(scene, n, n, camera, spp=64, max_depth=2)
    # KHR_lights_punctual: ((cos - cos_outer) / (cos_inner - cos_outer))^2, clamped, averaged over each pixel.
    s = 8
    t = ((np.arange(n * s) + 0.5) / (n * s) * 2.0 - 1.0) * half
    d2 = 1.0 + t[:, None] ** 2 + t[None, :] ** 2
    cos = 1.0 / np.sqrt(d2)
    falloff = np.clip((cos - math.cos(outer)) / (math.cos(inner) - math.cos(outer)), 0.0, 1.0) ** 2
    expected = (rho / math.pi * intensity * falloff * cos / d2).reshape(n, s, n, s).mean(axis=(1, 3))
    err = np.abs(img[..., 0] - expected).max() / expected.max()
    assert err < 0.03, f"spot falloff off by {err:.1%} of the peak"
    assert img[0, 0].max() == 0.0  # beyond the outer cone


def test_camera_left_is_image_left_and_row_0_is_the_top():
    # Camera on +z looking at the origin: its left is -x. Red on the left, green on the right, both
    # only above the horizon (y > 0).
    scene = Scene()
    scene.add_mesh(xy_quad(-2.0, -0.1, 0.1, 2.0), material=Material.diffuse((1.0, 0.0, 0.0)))
    scene.add_mesh(xy_quad(0.1, 2.0, 0.1, 2.0), material=Material.diffuse((0.0, 1.0, 0.0)))
    scene.add_light(Light("directional", intensity=math.pi, direction=(0.0, 0.0, -1.0)))
    img = render_reference(scene, 32, 32, Camera((0.0, 0.0, 3.0), (0.0, 0.0, 0.0), fov=60.0), spp=4)
    top_left, top_right = img[:14, :14], img[:14, 18:]
    assert top_left[..., 0].min() > 0.99 and top_left[..., 1].max() == 0.0
    assert top_right[..., 1].min() > 0.99 and top_right[..., 0].max() == 0.0
    assert img[17:].max() == 0.0


def test_vertical_fov_and_aspect():
    # fov 90 at distance 1 spans y in [-1, 1]; a 64 x 32 film then spans x in [-2, 2]. The quad
    # [-1, 1] x [0, 1] fills exactly the middle half of the columns of the upper half of the rows.
    scene = Scene().add_mesh(xy_quad(-1.0, 1.0, 0.0, 1.0), material=WHITE)
    scene.add_light(Light("directional", intensity=1.0, direction=(0.0, 0.0, -1.0)))
    img = render_reference(scene, 64, 32, Camera((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), fov=90.0), spp=4)
    assert img.shape == (32, 64, 3)
    lit = 0.5 / math.pi
    np.testing.assert_allclose(img[:16, 16:48], lit, rtol=0.01)
    assert img[16:].max() < 0.01 * lit and img[:, :16].max() < 0.01 * lit and img[:, 48:].max() < 0.01 * lit


def test_vertex_colours_multiply_base_colour():
    colours = (255, 128, 0, 255)  # linear uint8
    scene = Scene().add_mesh(xy_quad(-5, 5, -5, 5, color=colours), material=Material.diffuse((0.5, 0.8, 1.0)))
    scene.add_light(Light("directional", intensity=math.pi, direction=(0.0, 0.0, -1.0)))
    img = render_reference(scene, 8, 8, Camera((0.0, 0.0, 2.0), (0.0, 0.0, 0.0)), spp=1)
    expected = np.array(colours[:3]) / 255.0 * (0.5, 0.8, 1.0)
    np.testing.assert_allclose(img.reshape(-1, 3), np.broadcast_to(expected, (64, 3)), rtol=1e-3, atol=1e-6)


@pytest.mark.parametrize("side", [1.0, -1.0], ids=["front", "back"])
def test_emissive_parts_shine_from_both_sides(side):
    emissive = (1.0, 0.5, 0.25)
    scene = Scene().add_mesh(xy_quad(-5, 5, -5, 5), material=Material((0, 0, 0), specular=0.0, emissive=emissive))
    img = render_reference(scene, 8, 8, Camera((0.0, 0.0, 2.0 * side), (0.0, 0.0, 0.0)), spp=4, max_depth=1)
    np.testing.assert_allclose(img.reshape(-1, 3), np.broadcast_to(emissive, (64, 3)), rtol=1e-4)


def test_material_picks_diffuse_or_gltf():
    scene = Scene()
    scene.add_mesh(xy_quad(0, 1, 0, 1), material=Material.diffuse((0.5, 0.5, 0.5)))
    scene.add_mesh(xy_quad(0, 1, 0, 1), material=Material((0.5, 0.5, 0.5), roughness=0.3))  # specular 0.5
    scene.add_mesh(xy_quad(0, 1, 0, 1), material=Material((0.5, 0.5, 0.5), metallic=1.0, specular=0.0))
    scene.add_light(Light("point"))
    d = to_mitsuba(scene, 4, 4, Camera((0.0, 0.0, 3.0), (0.0, 0.0, 0.0)))
    kinds = [str(d[f"part{i}"].bsdf()) for i in range(3)]
    assert all(k.startswith("TwoSided") for k in kinds)
    assert "SmoothDiffuse" in kinds[0] and "SvoGltfBSDF" not in kinds[0]
    assert "SvoGltfBSDF" in kinds[1] and "SvoGltfBSDF" in kinds[2]
    assert d["integrator"] == {"type": "path", "max_depth": 2}
    assert d["light0"]["type"] == "point"


def gltf_brdf(base, metallic, roughness, f0, wi, wo):
    """glTF's metallic-roughness BRDF in double precision, in the shading frame (z up), as the
    renderer evaluates it: Lambert x (1 - metallic) plus GGX, height-correlated Smith, Schlick;
    no lobe where metallic and the dielectric f0 are both 0."""
    h = (wi + wo) / np.linalg.norm(wi + wo)
    a2 = (roughness * roughness) ** 2
    d = a2 / (math.pi * (h[2] ** 2 * (a2 - 1.0) + 1.0) ** 2)
    ci, co = wi[2], wo[2]
    vis = 0.5 / (co * math.sqrt(ci * ci * (1.0 - a2) + a2) + ci * math.sqrt(co * co * (1.0 - a2) + a2))
    f0 = (1.0 - metallic) * f0 + metallic * base
    fresnel = f0 + (1.0 - f0) * (1.0 - float(wi @ h)) ** 5
    lobe = d * vis * fresnel if metallic > 0.0 or f0 > 0.0 else 0.0
    return base * (1.0 - metallic) / math.pi + lobe


def hemisphere(rng, n):
    z = rng.random(n)
    phi = 2.0 * math.pi * rng.random(n)
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


@pytest.mark.parametrize(
    "metallic, roughness, base, f0",
    [(0.0, 0.5, 0.8, 0.04), (1.0, 0.3, 0.9, 0.04), (0.5, 0.9, 0.6, 0.04), (0.0, 0.3, 0.7, 0.0)],
)
def test_gltf_bsdf_is_the_renderers_brdf_and_samples_it(metallic, roughness, base, f0):
    """The reference's glTF plugin (scalar variant: one direction a call) against the BRDF in
    double precision at random directions (eval, times the cosine), and its sampling against its
    evaluation: the mean sample weight is the directional albedo that cosine-weighted directions
    estimate from eval (4000 each, 4 standard errors), and pdf() gives each sample's own pdf."""
    from svo import mitsuba_ref

    mi = mitsuba_ref._import_mitsuba()
    mi.set_variant("scalar_rgb")
    mitsuba_ref._register_gltf_bsdf("scalar_rgb")
    bsdf = mi.load_dict(
        {
            "type": mitsuba_ref.GLTF_BSDF,
            "base_color": {"type": "rgb", "value": [base] * 3},
            "metallic": metallic,
            "roughness": roughness,
            "dielectric_f0": f0,
        }
    )
    ctx = mi.BSDFContext()
    rng = np.random.default_rng(7)
    for cos_i in (0.9, 0.3):
        wi = np.array([math.sqrt(1.0 - cos_i * cos_i), 0.0, cos_i])
        si = mi.SurfaceInteraction3f()
        si.wi = mi.Vector3f(*wi)
        si.sh_frame = mi.Frame3f(mi.Vector3f(0.0, 0.0, 1.0))
        for wo in hemisphere(rng, 40):
            got = bsdf.eval(ctx, si, mi.Vector3f(*wo))[0]
            assert got == pytest.approx(gltf_brdf(base, metallic, roughness, f0, wi, wo) * wo[2], rel=1e-4, abs=1e-7)
        n = 4000
        estimate, weights = np.zeros(n), np.zeros(n)
        for k, u in enumerate(rng.random((n, 3)).tolist()):
            wo = mi.warp.square_to_cosine_hemisphere(mi.Point2f(u[0], u[1]))
            estimate[k] = bsdf.eval(ctx, si, wo)[0] / mi.warp.square_to_cosine_hemisphere_pdf(wo)
            bs, w = bsdf.sample(ctx, si, u[2], mi.Point2f(u[1], u[0]))
            weights[k] = w[0]
            if w[0] > 0.0:
                assert bsdf.pdf(ctx, si, bs.wo) == pytest.approx(bs.pdf, rel=1e-4)
        err = 4.0 * math.hypot(estimate.std(), weights.std()) / math.sqrt(n)
        assert abs(weights.mean() - estimate.mean()) < err, (cos_i, weights.mean(), estimate.mean(), err)


def test_same_seed_same_image():
    scene = Scene.cornell_box(mesh=None)
    a = render_reference(scene, 16, 16, spp=4, max_depth=3, seed=3)
    b = render_reference(scene, 16, 16, spp=4, max_depth=3, seed=3)
    c = render_reference(scene, 16, 16, spp=4, max_depth=3, seed=4)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


@pytest.fixture(scope="module")
def cornell():
    return Scene.cornell_box()


def test_cornell_box_bleeds_colour(cornell):
    img = render_reference(cornell, 32, 32, spp=16, max_depth=3)
    assert img.shape == (32, 32, 3) and np.all(np.isfinite(img)) and img.min() >= 0.0 and img.mean() > 0.0
    # Direct light only: the lit white floor has exactly the floor's albedo ratio R/G = 0.725 / 0.71.
    direct = render_reference(cornell, 32, 32, spp=16, max_depth=2)
    with np.errstate(invalid="ignore", divide="ignore"):
        floor = (np.abs(direct[..., 0] / direct[..., 1] - 0.725 / 0.71) < 1e-3) & (direct[..., 1] > 0.05)
    floor[:24] = False  # the floor is the bottom of the image (the back wall is white too)
    cols = np.arange(32)[None, :]
    near_red, centre, near_green = floor & (cols < 9), floor & (cols >= 12) & (cols < 20), floor & (cols >= 23)
    assert near_red.sum() > 20 and centre.sum() > 20 and near_green.sum() > 10

    def redness(image, mask):
        return float(np.median(image[..., 0][mask] / image[..., 1][mask]))

    # One bounce: the floor beside the red wall turns red, beside the green wall green (robust at 16 spp).
    assert redness(img, near_red) > redness(img, near_green) + 0.05
    # Beside the red wall against the centre: converged 1.11 against 1.08, so more samples.
    img = render_reference(cornell, 32, 32, spp=256, max_depth=3)
    assert redness(img, near_red) > redness(img, centre) + 0.01 > 0.725 / 0.71 + 0.03


@pytest.fixture(scope="module")
def cornell_image(cornell):
    return render_reference(cornell, 32, 32, spp=16, max_depth=2)


def test_compare_identical_and_scaled(cornell_image):
    same = compare(cornell_image, cornell_image.copy())
    assert same["flip"] < 1e-6 and same["rel_rmse"] == 0.0
    assert same["flip_map"].shape == (32, 32)
    scaled = compare(1.1 * cornell_image, cornell_image)
    assert scaled["rel_rmse"] == pytest.approx(0.1, rel=1e-5)
    assert scaled["flip"] > 0.02
    assert compare(1.5 * cornell_image, cornell_image)["flip"] > scaled["flip"]


def test_compare_rejects_bad_images(cornell_image):
    with pytest.raises(ArgumentError, match="shape"):
        compare(cornell_image[:16], cornell_image)
    with pytest.raises(ArgumentError, match="shape"):
        compare(cornell_image[..., 0], cornell_image[..., 0])
    with pytest.raises(ArgumentError, match="negative"):
        compare(cornell_image - 1.0, cornell_image)
    bad = cornell_image.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ArgumentError, match="finite"):
        compare(bad, cornell_image)
    with pytest.raises(ArgumentError, match="black"):  # FLIP itself would abort the process
        compare(cornell_image, np.zeros_like(cornell_image))


def test_render_rejects_bad_arguments(cornell):
    with pytest.raises(ArgumentError, match="Scene"):
        render_reference(Mesh(np.eye(3), [[0, 1, 2]]), 8, 8)
    with pytest.raises(ArgumentError, match="no meshes"):
        render_reference(Scene(), 8, 8)
    for kwargs, what in [
        ({"width": 0}, "width"),
        ({"width": 8.5}, "width"),
        ({"height": True}, "height"),
        ({"spp": 0}, "spp"),
        ({"max_depth": 0}, "max_depth"),
        ({"seed": -1}, "seed"),
        ({"camera": "front"}, "camera"),
    ]:
        args = {"width": 8, "height": 8, **kwargs}
        with pytest.raises(ArgumentError, match=what):
            render_reference(cornell, **args)
    ranged = cornell.with_lights([Light("point", 1.0, position=(0, 1, 0), range=3.0)])
    with pytest.raises(ArgumentError, match="range"):
        to_mitsuba(ranged, 8, 8)
