"""The voxel cone tracing renderer: golden images on lavapipe and measured physical properties
(units, linearity, colour bleeding, ambient occlusion, resolution independence)."""

import math
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import svo
from conftest import shared
from imaging import assert_matches_golden
from svo.io import tonemap
from svo.preview import srgb
from svo.render import OUTPUTS

SIZE = 64


@pytest.fixture(scope="module")
def cornell():
    return svo.Renderer(svo.Scene.cornell_box(), levels=6)


@pytest.fixture(scope="module")
def cornell_frame(cornell):
    return cornell.render_all(SIZE, SIZE)


def region(img, y0, y1, x0, x1):
    h, w = img.shape[:2]
    return img[int(y0 * h) : int(y1 * h), int(x0 * w) : int(x1 * w)].reshape(-1, 3).mean(axis=0)


def plane(albedo=0.8, half=2.0):
    """A square Lambertian plane at y = 0."""
    v = np.array([[-half, 0, -half], [half, 0, -half], [half, 0, half], [-half, 0, half]], np.float32)
    return svo.Mesh(v, [[0, 2, 1], [0, 3, 2]]), svo.Material.diffuse((albedo,) * 3)


def golden_image(img, output):
    """An output as a person would look at it: radiance through the ACES curve, AO and albedo
    as they are, normals mapped to [0, 1]."""
    if output == "normal":
        return srgb(np.clip(img * 0.5 + 0.5, 0.0, 1.0))
    return srgb(tonemap(img, "clip" if output in ("ao", "albedo") else "aces"))


@pytest.fixture(scope="module")
def dragon_frame():
    dragon = svo.load_mesh(shared("dragon/dragon-100k-watertight.obj"))
    mesh, mat = plane(0.6)
    scene = svo.Scene().add_mesh(mesh, material=mat)
    lo, hi = dragon.bounds
    s = 1.5 / float(max(hi - lo))
    t = np.eye(4)
    t[:3, :3] *= s
    t[:3, 3] = -np.array([(lo[0] + hi[0]) / 2, lo[1], (lo[2] + hi[2]) / 2]) * s
    scene.add_mesh(dragon, t, svo.Material((0.9, 0.55, 0.2), roughness=0.3, metallic=0.0))
    scene.add_light(svo.Light("directional", intensity=3.0, direction=(-0.4, -1.0, -0.3)))
    scene.add_light(svo.Light("point", intensity=2.0, color=(0.4, 0.6, 1.0), position=(1.2, 1.0, 1.0)))
    scene.camera = svo.Camera((2.2, 1.4, 2.6), (0.0, 0.5, 0.0), fov=40)
    return svo.Renderer(scene, levels=6).render_all(96, 72)


@pytest.mark.parametrize("output", OUTPUTS)
def test_cornell_box_matches_golden(cornell_frame, output):
    img = cornell_frame[output]
    assert img.shape == (SIZE, SIZE, 3) and img.dtype == np.float32 and np.isfinite(img).all()
    # Stated tolerance: mean difference 1.5 levels, 99% of pixels within 10 of 255.
    assert_matches_golden(f"cornell_{output}_l6", golden_image(img, output), mean_tol=1.5, pixel_tol=10, share=0.99)


@pytest.mark.parametrize("output", OUTPUTS)
def test_shared_mesh_scene_matches_golden(dragon_frame, output):
    img = dragon_frame[output]
    assert img.shape == (72, 96, 3) and np.isfinite(img).all()
    assert_matches_golden(f"dragon_{output}_l6", golden_image(img, output), mean_tol=1.5, pixel_tol=10, share=0.99)


def test_outputs_are_consistent(cornell_frame):
    f = cornell_frame
    np.testing.assert_allclose(
        f["color"], f["direct"] + f["indirect_diffuse"] + f["indirect_specular"], rtol=2e-3, atol=2e-3
    )
    hit = f["albedo"].max(axis=2) > 0
    assert hit.mean() > 0.95  # the box fills the view
    n = np.linalg.norm(f["normal"][hit], axis=1)
    np.testing.assert_allclose(n, 1.0, atol=1e-3)
    assert (f["ao"] >= 0).all() and (f["ao"] <= 1).all()
    # The walls are Lambertian (no specular); the bunny is glossy.
    assert f["indirect_specular"][:, :8].max() == 0.0
    assert f["indirect_specular"].max() > 0.0


def test_direct_radiance_of_a_plane_under_a_directional_light():
    """rho * E * cos(theta) / pi, measured in the direct output."""
    rho, e, theta = 0.8, 2.5, math.radians(35.0)
    mesh, mat = plane(rho)
    scene = svo.Scene().add_mesh(mesh, material=mat)
    scene.add_light(svo.Light("directional", intensity=e, direction=(math.sin(theta), -math.cos(theta), 0.0)))
    scene.camera = svo.Camera((0.0, 3.0, 0.01), (0.0, 0.0, 0.0), fov=30)
    img = svo.Renderer(scene, levels=5).render(32, 32, output="direct")
    expected = rho * e * math.cos(theta) / math.pi
    centre = img[8:24, 8:24]
    np.testing.assert_allclose(centre, expected, rtol=2e-3)


def test_point_light_units():
    """A point light of intensity I gives a facing Lambertian surface at distance d the radiance
    rho * I / (pi * d^2)."""
    rho, intensity, d = 0.5, 3.0, 1.5
    mesh, mat = plane(rho, half=4.0)
    scene = svo.Scene().add_mesh(mesh, material=mat)
    scene.add_light(svo.Light("point", intensity=intensity, position=(0.0, d, 0.0)))
    scene.camera = svo.Camera((0.0, 3.0, 0.001), (0.0, 0.0, 0.0), fov=2)
    img = svo.Renderer(scene, levels=5).render(8, 8, output="direct")
    np.testing.assert_allclose(img[3:5, 3:5], rho * intensity / (math.pi * d * d), rtol=3e-3)


def test_radiance_is_linear_in_light_intensity(cornell, cornell_frame):
    scene = cornell.scene
    brighter = [svo.Light(li.kind, li.intensity * 2.5, li.color, li.position) for li in scene.lights]
    cornell.set_lights(brighter)
    try:
        f2 = cornell.render_all(SIZE, SIZE)
    finally:
        cornell.set_lights(scene.lights)
    for output in ("direct", "indirect_diffuse", "color"):
        np.testing.assert_allclose(f2[output], 2.5 * cornell_frame[output], rtol=4e-3, atol=1e-4)
    np.testing.assert_array_equal(f2["ao"], cornell_frame["ao"])


@pytest.mark.parametrize("radiance_filter", ["lobe", "axes"])
def test_radiance_pools_written_in_groups_and_ranges(radiance_filter):
    """A brick pass limited to one slab a range writes the radiance pools one at a time, as for
    an octree whose pools' node values outgrow one binding: the frames must not change. (Two
    builds place their tiles in other orders, the atomic allocator's, so the bricks' texture
    coordinates round differently: a pixel may differ in its last half-float bit.)"""
    scene = svo.Scene.cornell_box()
    whole = svo.Renderer(scene, levels=5, radiance_filter=radiance_filter).render_all(48, 48)
    with svo.override_settings(brick_staging_bytes=1):
        split = svo.Renderer(scene, levels=5, radiance_filter=radiance_filter).render_all(48, 48)
    for output in ("indirect_diffuse", "indirect_specular", "color"):
        np.testing.assert_allclose(split[output], whole[output], rtol=2e-3, atol=1e-4)
        assert np.abs(split[output] - whole[output]).mean() < 1e-5
    assert whole["indirect_diffuse"].mean() > 0.01


def test_colour_bleeding(cornell_frame):
    ind = cornell_frame["indirect_diffuse"]
    near_red = region(ind, 0.85, 0.95, 0.12, 0.22)
    centre = region(ind, 0.85, 0.95, 0.45, 0.55)
    near_green = region(ind, 0.85, 0.95, 0.78, 0.88)
    # Mitsuba's converged floor is only ~3% redder there (R/G 1.11 against 1.08 at the centre).
    assert near_red[0] / near_red[1] > 1.02 * centre[0] / centre[1]
    assert near_green[1] / near_green[0] > 1.02 * centre[1] / centre[0]


def test_ambient_occlusion_is_darker_in_corners(cornell):
    """Seen from under the light, the floor's back corners (floor and two walls within a few
    centimetres) are darker than open floor in front of the bunny."""
    fov, height, size = 80.0, 1.6, 64
    ao = cornell.render(size, size, svo.Camera((0.0, height, 0.0), (0.0, 0.0, 0.0), up=(0, 0, -1), fov=fov), "ao")

    def at(x, z):  # the 3x3 pixels around floor point (x, 0, z); image up is -z
        s = height * math.tan(math.radians(fov / 2))
        r, c = int((z / s * 0.5 + 0.5) * size), int((x / s * 0.5 + 0.5) * size)
        return ao[r - 1 : r + 2, c - 1 : c + 2, 0].mean()

    corners = max(at(-0.93, -0.93), at(0.93, -0.93))
    open_floor = min(at(-0.45, 0.35), at(0.5, 0.4))
    assert corners < open_floor - 0.1, (corners, open_floor)


@pytest.mark.parametrize("radiance_filter", svo.RADIANCE_FILTERS)
def test_indirect_light_hardly_depends_on_levels(radiance_filter):
    """Mean indirect radiance changes by less than 10% from 6 to 8 levels."""
    scene = svo.Scene.cornell_box()
    means = [
        svo.Renderer(scene, levels=lv, radiance_filter=radiance_filter).render(48, 48, output="indirect_diffuse").mean()
        for lv in (6, 8)
    ]
    assert abs(means[1] - means[0]) / means[1] < 0.10, means


def facing_plates(gap=0.4, half=3.0):
    """An emitting plate (radiance 1, facing up) and a white Lambertian one ``gap`` above it,
    facing down, seen from between them."""
    v = np.array([[-half, 0, -half], [half, 0, -half], [half, 0, half], [-half, 0, half]], np.float32)
    scene = svo.Scene()
    glow = svo.Material((0.0, 0.0, 0.0), roughness=1.0, specular=0.0, emissive=(1.0, 1.0, 1.0))
    scene.add_mesh(svo.Mesh(v, [[0, 2, 1], [0, 3, 2]]), material=glow)
    scene.add_mesh(
        svo.Mesh(v + np.float32([0, gap, 0]), [[0, 1, 2], [0, 2, 3]]), material=svo.Material.diffuse((1, 1, 1))
    )
    scene.camera = svo.Camera((0.0, gap / 2, 0.0), (0.0, gap, 1e-4), up=(0, 0, 1), fov=20)
    return scene


@pytest.mark.parametrize("levels", [6, 8])
def test_emission_lights_a_facing_plate(levels):
    """Emission is injected into the voxels: a white plate facing an emitter of radiance 1 that
    fills 97% of its view (the view factor of a 6x6 square at 0.4) reflects about 0.97 (within
    10%)."""
    frame = svo.Renderer(facing_plates(), levels=levels).render_all(8, 8)
    indirect = frame["indirect_diffuse"][2:6, 2:6]
    assert abs(indirect.mean() - 0.97) < 0.097, indirect.mean()
    assert frame["direct"].max() == 0.0  # no light and the receiver does not glow


def test_scene_without_lights_or_camera():
    mesh, mat = plane()
    scene = svo.Scene().add_mesh(mesh, material=svo.Material((0.5, 0.5, 0.5), emissive=(0.2, 0.1, 0.05)))
    r = svo.Renderer(scene, levels=4)
    img = r.render(16, 16, output="direct")  # a default camera; no light: emission only
    assert img.shape == (16, 16, 3)
    lit = img[img.max(axis=2) > 0]
    np.testing.assert_allclose(lit, np.broadcast_to([0.2, 0.1, 0.05], lit.shape), rtol=2e-3)
    assert r.render(16, 16, output="indirect_diffuse").max() == 0.0


LIGHT_PASSES = ("shadow", "inject", "filter", "bounce")
FRAME_PASSES = ("gbuffer", "diffuse", "shade", "edges", "specular")
# Passes whose work depends on the frame (no pixel may need them: an indirect dispatch of no
# groups), so they may time 0; every other pass does work on every light pass or frame.
MAY_BE_EMPTY = ("edges", "specular")


def check_timings(t, light):
    """``t``: a renderer's timings after a frame, whose light pass ran the passes ``light``.
    Structure and sums only: timing comparisons between passes or frames would be flaky."""
    assert all(isinstance(v, float) and math.isfinite(v) and v >= 0.0 for v in t.values()), t
    if svo.device_info()["timestamps"]:
        # Light passes in the order they ran, then the frame's, then the totals.
        assert list(t) == [*light, *FRAME_PASSES, "light_total", "frame_total"], t
        for key in (*light, *FRAME_PASSES):
            assert key in MAY_BE_EMPTY or t[key] > 0.0, (key, t)
    else:
        assert list(t) == ["light_total", "frame_total"], t
    parts = [k for k in t if k not in ("light_total", "frame_total")]
    light_parts = [k for k in parts if k in LIGHT_PASSES]
    frame_parts = [k for k in parts if k in FRAME_PASSES]
    assert t["light_total"] == pytest.approx(sum(t[k] for k in light_parts), rel=1e-12, abs=0.0), t
    assert t["frame_total"] == pytest.approx(sum(t[k] for k in frame_parts), rel=1e-12, abs=0.0), t


def test_timings_by_pass(cornell):
    cornell.render(16, 16)
    check_timings(cornell.timings, ("shadow", "inject", "filter"))  # one bounce: no "bounce" pass
    assert cornell.octree["levels"] == 6 and cornell.octree["level_nodes"][-1] > 1000


def test_timings_with_the_second_bounce():
    r = svo.Renderer(svo.Scene.cornell_box(), levels=5, bounces=2)
    r.render(16, 16)
    check_timings(r.timings, LIGHT_PASSES)


def test_bad_arguments(cornell):
    with pytest.raises(svo.ArgumentError):
        cornell.render(16, 16, output="depth")
    with pytest.raises(svo.ArgumentError):
        cornell.render(0, 16)
    with pytest.raises(svo.ArgumentError):
        svo.Renderer(svo.Scene())
    with pytest.raises(svo.ArgumentError):
        svo.Light("area")
    with pytest.raises(svo.ArgumentError):
        svo.Material(roughness=1.5)
    with pytest.raises(svo.ArgumentError):
        svo.Camera((0, 0, 0), (0, 0, 0))
    with pytest.raises(svo.ArgumentError):
        svo.Renderer(svo.Scene.cornell_box(mesh=None), levels=20)


@pytest.fixture(scope="module")
def mitsuba_cornell():
    """Mitsuba 3's path-traced Cornell box at SIZE: direct light only (max_depth 2) and direct light
    with the one indirect bounce the renderer computes (max_depth 3)."""
    from svo import mitsuba_ref

    scene = svo.Scene.cornell_box()
    direct = mitsuba_ref.render_reference(scene, SIZE, SIZE, spp=128, max_depth=2)
    full = mitsuba_ref.render_reference(scene, SIZE, SIZE, spp=256, max_depth=3)
    return direct, full


def test_against_a_path_traced_reference(cornell_frame, mitsuba_cornell):
    """Regression bounds against Mitsuba, not the issue's goals (which the render benchmark
    reports): direct HDR-FLIP < 0.15 and relative RMSE < 6%, full image HDR-FLIP < 0.3."""
    from svo import mitsuba_ref

    direct, full = mitsuba_cornell
    d = mitsuba_ref.compare(cornell_frame["direct"], direct)
    f = mitsuba_ref.compare(cornell_frame["color"], full)
    assert d["flip"] < 0.15 and d["rel_rmse"] < 0.06, d
    assert f["flip"] < 0.3, f


UPPER_WALLS = {"back": (0.2, 0.35, 0.3, 0.7), "left": (0.2, 0.45, 0.03, 0.15)}


def test_wide_cones_see_surfaces_edge_on(cornell_frame, mitsuba_cornell):
    """The upper walls' indirect light comes mostly from the bright ceiling patch over the point
    light, which their cones meet nearly edge on. The lobe filter sees it there: within 25% of
    Mitsuba's indirect light (measured 1.03 and 0.93 of it), closer than the six axis pools,
    which show a surface not at all edge on (0.38 and 0.49)."""
    direct, full = mitsuba_cornell
    scene = svo.Scene.cornell_box()
    axes = svo.Renderer(scene, levels=6, radiance_filter="axes").render_all(SIZE, SIZE)
    ratios = {}
    for filt, f in (("lobe", cornell_frame), ("axes", axes)):
        ours = f["indirect_diffuse"] + f["indirect_specular"]
        ratios[filt] = {k: region(ours, *r).mean() / region(full - direct, *r).mean() for k, r in UPPER_WALLS.items()}
    for wall in UPPER_WALLS:
        assert 0.75 < ratios["lobe"][wall] < 1.25, ratios
        assert abs(ratios["lobe"][wall] - 1) < abs(ratios["axes"][wall] - 1), ratios
    with pytest.raises(svo.ArgumentError, match="radiance_filter"):
        svo.Renderer(scene, levels=5, radiance_filter="sh")


def test_more_diffuse_cones_come_closer_to_the_path_tracer(mitsuba_cornell):
    """16 diffuse cones (rings of 6 and 9 around the centre, 18 degrees) score a lower HDR-FLIP
    against Mitsuba than the paper's 6 at 7 levels (measured 0.133 against 0.149; at 6 levels,
    whose coarse voxels limit both, 0.136 against 0.142); counts outside 1..32 and apertures
    outside 1..89 degrees are refused."""
    from svo import mitsuba_ref

    _, full = mitsuba_cornell
    scene = svo.Scene.cornell_box()
    six, sixteen = (
        mitsuba_ref.compare(
            svo.Renderer(scene, levels=7, cones=svo.ConeOptions(diffuse_cones=n)).render(SIZE, SIZE), full
        )["flip"]
        for n in (6, 16)
    )
    assert sixteen < six - 0.01, (sixteen, six)
    scene = svo.Scene.cornell_box(mesh=None)
    for bad in (dict(diffuse_cones=0), dict(diffuse_cones=33), dict(diffuse_aperture=90.0)):
        with pytest.raises(svo.ArgumentError):
            svo.Renderer(scene, levels=5, cones=svo.ConeOptions(**bad))


def test_automatic_indirect_step_follows_the_frame_size():
    """indirect_step None spaces the indirect samples about 64 across the frame's shorter side: at
    128x96 two pixels apart (96 / 64 rounds to 2), the image indirect_step=2 gives and not the one 4
    gives; steps outside 1..8 are refused."""
    scene = svo.Scene.cornell_box(mesh=None)

    def indirect(step):
        r = svo.Renderer(scene, levels=5, cones=svo.ConeOptions(indirect_step=step))
        return r.render(128, 96, output="indirect_diffuse")

    auto, two, four = indirect(None), indirect(2), indirect(4)
    np.testing.assert_allclose(auto, two, atol=1e-3)
    assert np.abs(auto - four).max() > 1e-2
    for bad in (0, 9):
        with pytest.raises(svo.ArgumentError):
            svo.Renderer(scene, levels=4, cones=svo.ConeOptions(indirect_step=bad))


def test_pixels_no_sample_agrees_with_trace_their_own_cones():
    """Silhouette and contact pixels, which no upsampled sample agrees with, are listed and traced
    by a pass of their own: with samples 8 pixels apart the bunny's outline has many of them, and
    every pixel that sees the lit box still gets indirect light (an untraced one would get none)."""
    r = svo.Renderer(svo.Scene.cornell_box(), levels=6, cones=svo.ConeOptions(indirect_step=8))
    f = r.render_all(96, 96)
    hit = f["albedo"].max(axis=2) > 0
    ind = f["indirect_diffuse"].max(axis=2)
    assert hit.sum() > 8000 and (ind[hit] > 1e-4).all(), np.argwhere(hit & (ind <= 1e-4))[:10]
    assert r.timings["edges"] > 0.0


def test_smooth_glossy_pixels_trace_their_own_specular_cone():
    """Smooth glossy pixels (roughness < 0.3) are not upsampled: `shade` lists them and a pass of
    their own traces each one's specular cone. A smooth metal floor (F0 0.9) mirrors the lit
    wall behind it in every pixel that sees it (an untraced pixel would reflect nothing), at
    about F0 x the wall's radiance (cone tracing: 0.6 to 1.1 of it)."""
    floor_mesh, _ = plane()
    wall = svo.Mesh(np.array([[-2, 0, -1], [2, 0, -1], [2, 2, -1], [-2, 2, -1]], np.float32), [[0, 1, 2], [0, 2, 3]])
    scene = svo.Scene()
    scene.add_mesh(floor_mesh, material=svo.Material((0.9, 0.9, 0.9), metallic=1.0, roughness=0.1))
    scene.add_mesh(wall, material=svo.Material.diffuse((0.8, 0.8, 0.8)))
    scene.add_light(svo.Light("directional", intensity=3.0, direction=(0.0, -0.6, -0.8)))
    scene.camera = svo.Camera((0.0, 0.6, 2.0), (0.0, 0.3, -1.0), fov=40)
    r = svo.Renderer(scene, levels=6)
    f = r.render_all(48, 32)
    floor = f["normal"][..., 1] > 0.9
    spec = f["indirect_specular"].mean(axis=2)[floor]
    wall_radiance = 0.8 * 3.0 * 0.8 / np.pi
    assert floor.sum() > 400 and spec.min() > 0.25, (floor.sum(), spec.min())
    assert 0.6 < np.median(spec) / (0.9 * wall_radiance) < 1.1, np.median(spec)
    assert r.timings["specular"] > 0.0
    # One output alone, decoded from a frame of its own, is the same (rendering is deterministic).
    np.testing.assert_array_equal(r.render(48, 32, output="indirect_specular"), f["indirect_specular"])


def test_second_bounce_adds_light():
    """With two bounces the light pass also gathers the first bounce into the leaves: more
    indirect light everywhere it arrives, less than the first bounce added (albedos < 1)."""
    scene = svo.Scene.cornell_box(mesh=None)
    one = svo.Renderer(scene, levels=6).render_all(32, 32)
    two_r = svo.Renderer(scene, levels=6, bounces=2)
    two = two_r.render_all(32, 32)
    assert two_r.timings["bounce"] > 0.0
    np.testing.assert_allclose(two["direct"], one["direct"], rtol=1e-3, atol=1e-4)
    gain = two["indirect_diffuse"].mean() - one["indirect_diffuse"].mean()
    assert 0.05 * one["indirect_diffuse"].mean() < gain < one["indirect_diffuse"].mean()
    with pytest.raises(svo.ArgumentError):
        svo.Renderer(scene, levels=5, bounces=3)


def test_cli_renders_the_default_scene(tmp_path):
    """`svo render` with no scene renders the Cornell box with the chosen filter (supersampled)
    and prints each pass's time; an unknown filter is refused by name."""
    out = tmp_path / "box.png"
    cmd = [sys.executable, "-m", "svo", "render", "--levels", "5", "--size", "40x30", "--filter", "axes"]
    cmd += ["--supersample", "2", "-o", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    said = done.stdout + done.stderr
    assert "filter" in said and "frame_total" in said, said
    img = np.asarray(Image.open(out))
    assert img.shape == (30, 40, 3) and img.std() > 10
    bad = subprocess.run([*cmd[:-4], "--filter", "sh"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "lobe" in bad.stderr


def test_metal_voxels_reflect_no_diffuse_light():
    """Voxels keep the diffuse albedo, base colour x (1 - metallic): a wall lit only by the floor's
    bounce (the light grazes it) receives that bounce from a white dielectric floor and none from
    a metal one of the same colour."""
    floor_mesh, _ = plane()
    wall = svo.Mesh(np.array([[-2, 0, -1], [2, 0, -1], [2, 2, -1], [-2, 2, -1]], np.float32), [[0, 1, 2], [0, 2, 3]])
    received = {}
    for metallic in (0.0, 1.0):
        scene = svo.Scene()
        scene.add_mesh(floor_mesh, material=svo.Material((0.8, 0.8, 0.8), metallic=metallic, roughness=0.5))
        scene.add_mesh(wall, material=svo.Material.diffuse((0.8, 0.8, 0.8)))
        scene.add_light(svo.Light("directional", intensity=3.0, direction=(0.0, -1.0, 0.0)))
        scene.camera = svo.Camera((0.0, 1.0, 2.0), (0.0, 1.0, -1.0), fov=30)
        img = svo.Renderer(scene, levels=6).render(32, 32, output="indirect_diffuse")
        received[metallic] = region(img, 0.1, 0.6, 0.3, 0.7).mean()
    assert received[0.0] > 0.05, received
    assert received[1.0] < 0.05 * received[0.0], received


def test_supersampling_averages_the_finer_frame(cornell):
    """supersample=k is the k x k box filter of the frame k times larger (normals renormalized),
    so silhouettes get intermediate values; bad factors are refused."""
    fine = cornell.render_all(2 * 24, 2 * 20)
    frame = cornell.render_all(24, 20, supersample=2)
    for name, img in frame.items():
        assert img.shape == (20, 24, 3) and img.dtype == np.float32
        block = fine[name].reshape(20, 2, 24, 2, 3).mean(axis=(1, 3))
        if name == "normal":
            block /= np.maximum(np.linalg.norm(block, axis=-1, keepdims=True), 1e-6)
        np.testing.assert_allclose(img, block, rtol=1e-5, atol=1e-6, err_msg=name)
    one = cornell.render(24, 20, output="albedo")
    # Edges between materials blend: values neither the single-sample frame nor any material has.
    assert len(np.unique(frame["albedo"].reshape(-1, 3), axis=0)) > len(np.unique(one.reshape(-1, 3), axis=0))
    for bad in (0, 5, 1.5, True):
        with pytest.raises(svo.ArgumentError, match="supersample"):
            cornell.render(8, 8, supersample=bad)


def test_set_options_equals_a_new_renderer():
    """A renderer given new cone, filter and bounce settings renders what a new renderer with them
    renders (the octree kept); new levels build the octree again, as a new renderer of that depth.
    To one f16 step: the second bounce sums with float atomics in whatever order the threads
    run, so two new renderers differ as much (0.00024 at 13.1 in one pixel of 5760)."""
    scene = svo.Scene.cornell_box(mesh=None)
    r = svo.Renderer(scene, levels=5)
    before = r.render_all(48, 40)
    cones = svo.ConeOptions(diffuse_cones=6, specular=False, indirect_step=2)
    r.set_options(cones=cones, radiance_filter="axes", bounces=2)
    assert (r.cones, r.radiance_filter, r.bounces) == (cones, "axes", 2)
    fresh = svo.Renderer(scene, levels=5, cones=cones, radiance_filter="axes", bounces=2).render_all(48, 40)
    got = r.render_all(48, 40)
    for name in OUTPUTS:
        np.testing.assert_allclose(got[name], fresh[name], rtol=2**-10, atol=1e-6, err_msg=name)
    assert np.abs(got["indirect_diffuse"] - before["indirect_diffuse"]).max() > 1e-3
    assert not got["indirect_specular"].any()  # the specular cone is off
    r.set_options(levels=4)
    assert r.levels == 4 and r.octree["levels"] == 4
    fresh4 = svo.Renderer(scene, levels=4, cones=cones, radiance_filter="axes", bounces=2).render_all(48, 40)
    got = r.render_all(48, 40)
    for name in OUTPUTS:
        np.testing.assert_allclose(got[name], fresh4[name], rtol=2**-10, atol=1e-6, err_msg=name)


def test_a_refused_set_options_changes_nothing():
    scene = svo.Scene.cornell_box(mesh=None)
    r = svo.Renderer(scene, levels=4)
    before = r.render(32, 32)
    for bad in [{"levels": 30}, {"bounces": 3}, {"radiance_filter": "median"}, {"shadow_size": 7}]:
        with pytest.raises(svo.ArgumentError):
            r.set_options(**bad)
    with pytest.raises(svo.ArgumentError, match="set_options takes"):
        r.set_options(level=5)
    with pytest.raises(svo.ArgumentError, match="ConeOptions"):
        r.set_options(cones={"diffuse_cones": 3})
    assert (r.levels, r.bounces, r.radiance_filter, r.shadow_size) == (4, 1, "lobe", 1024)
    np.testing.assert_array_equal(r.render(32, 32), before)
