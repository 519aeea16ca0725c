"""The sky (svo.Environment): the background, and the light cones gather where they leave the
scene, against known answers (an open plane sees the whole sky) and Mitsuba 3's path tracer."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
import trimesh

import svo
from imaging import OUTPUT
from svo.io import save_image

SKY = svo.Environment((0.5, 0.7, 1.0), intensity=1.5)


def mesh(t: trimesh.Trimesh) -> svo.Mesh:
    return svo.Mesh(np.asarray(t.vertices, np.float32), np.asarray(t.faces, np.uint32))


def plane(half=2.0) -> svo.Mesh:
    v = np.array([[-half, 0, -half], [half, 0, -half], [half, 0, half], [-half, 0, half]], np.float32)
    return svo.Mesh(v, [[0, 2, 1], [0, 3, 2]])


def open_plane(material, environment=SKY) -> svo.Scene:
    scene = svo.Scene(environment=environment).add_mesh(plane(), material=material)
    scene.camera = svo.Camera((0.0, 1.5, 2.5), (0.0, 0.0, 0.0), fov=50)
    return scene


def test_background_is_the_sky():
    frame = svo.Renderer(open_plane(svo.Material.diffuse((0.6,) * 3)), levels=5).render_all(48, 48)
    sky = frame["albedo"].sum(-1) == 0
    assert 0.1 < sky.mean() < 0.9
    np.testing.assert_allclose(frame["direct"][sky], np.broadcast_to(SKY.radiance, (sky.sum(), 3)), rtol=1e-3)
    np.testing.assert_array_equal(frame["color"][sky], frame["direct"][sky])
    for output in ("indirect_diffuse", "indirect_specular"):
        assert (frame[output][sky] == 0).all()
    black = svo.Renderer(open_plane(svo.Material.diffuse((0.6,) * 3), None), levels=5).render_all(48, 48)
    assert (black["color"][sky] == 0).all()


def test_an_open_plane_sees_the_whole_sky():
    """Every cone from an open plane leaves the scene unoccluded: its diffuse light is its albedo
    times the sky (the furnace test), and a mirror's specular light is its reflectance times it."""
    radiance = np.array(SKY.radiance)
    frame = svo.Renderer(open_plane(svo.Material.diffuse((0.6,) * 3)), levels=6).render_all(64, 64)
    hit = frame["albedo"].sum(-1) > 0
    np.testing.assert_allclose(frame["indirect_diffuse"][hit] / radiance, 0.6, rtol=2e-3)
    mirror = svo.Material((0.9, 0.9, 0.9), metallic=1.0, roughness=0.1)
    frame = svo.Renderer(open_plane(mirror), levels=6).render_all(64, 64)
    # Schlick's Fresnel from F0 = 0.9 at the camera's angles: 0.9 to 0.92.
    specular = frame["indirect_specular"][hit] / radiance
    assert (specular > 0.895).all() and (specular < 0.925).all(), (specular.min(), specular.max())


def box_on_plane() -> svo.Scene:
    box = trimesh.creation.box((0.8, 0.8, 0.8))
    box.apply_translation((0, 0.4, 0))
    scene = svo.Scene(environment=svo.Environment((0.4, 0.6, 1.0), 2.0))
    scene.add_mesh(plane(), material=svo.Material.diffuse((0.5,) * 3))
    scene.add_mesh(mesh(box), material=svo.Material.diffuse((0.7,) * 3))
    scene.camera = svo.Camera((0.0, 2.5, 4.0), (0.0, 0.0, 0.0), fov=50)
    return scene


def test_sky_light_against_a_path_tracer():
    """A box on a plane under a uniform sky, lit by it alone: Mitsuba's path tracer with the
    sky as a constant emitter, direct light only (max_depth 2: the sky's light on each surface,
    which the renderer gathers with its cones). Measured: HDR-FLIP 0.012, relative RMSE 2%."""
    from svo import mitsuba_ref

    scene = box_on_plane()
    frame = svo.Renderer(scene, levels=6).render_all(96, 96)
    reference = mitsuba_ref.render_reference(scene, 96, 96, spp=256, max_depth=2)
    c = mitsuba_ref.compare(frame["color"], reference)
    if not (c["flip"] < 0.03 and c["rel_rmse"] < 0.04):
        OUTPUT.mkdir(parents=True, exist_ok=True)
        save_image(frame["color"], OUTPUT / "sky_actual.png")
        save_image(reference, OUTPUT / "sky_reference.png")
        save_image(np.abs(frame["color"] - reference), OUTPUT / "sky_difference.png")
    assert c["flip"] < 0.03 and c["rel_rmse"] < 0.04, {k: v for k, v in c.items() if k != "flip_map"}
    # The box shades the plane beside it: less sky there than far from it.
    near, far = frame["color"][60, 48], frame["color"][80, 5]
    assert (near < 0.95 * far).all(), (near, far)


def test_the_second_bounce_carries_sky_light():
    """With two bounces the voxels' light includes the sky's (the bounce pass traces cones too):
    no pixel darker, the box's sides brighter from the lit plane."""
    scene = box_on_plane()
    one = svo.Renderer(scene, levels=6).render(64, 64)
    two = svo.Renderer(scene, levels=6, bounces=2).render(64, 64)
    assert (two >= one - 1e-3).all()
    assert two.mean() > 1.005 * one.mean()


def sky_seen(radiance_filter, scene, lit_scene, albedo=0.7, radiance=10.0):
    """The mean share of the sky's light a scene's pixels get (lit against unlit)."""
    frames = [svo.Renderer(s, levels=6, radiance_filter=radiance_filter).render_all(48, 48) for s in (scene, lit_scene)]
    hit = frames[0]["albedo"].sum(-1) > 0
    return float((frames[1]["color"] - frames[0]["color"])[hit].mean()) / (albedo * radiance)


@pytest.mark.parametrize(
    ("radiance_filter", "room", "open_"), [("lobe", 0.08, 0.99), ("axes", 0.45, 0.99), ("isotropic", 0.02, 0.5)]
)
def test_a_closed_room_sees_little_of_the_sky(radiance_filter, room, open_):
    """Inside a closed room (walls facing in), a bright sky adds only what the cones' occlusion
    lets through, against all of it on an open plane. Measured at 6 levels: the lobe filter (the
    default) 5% in the room and 100% on the plane; the axes 35% (a wall seen from inside at a
    slant is thin along each axis) and 100%; the isotropic 0.2% and 57% (the plane's own voxels
    occlude its cones). Regression bounds: an exact renderer gives 0 and 100%."""
    box = trimesh.creation.box((2, 2, 2))
    box.faces = box.faces[:, ::-1]
    inside = svo.Scene().add_mesh(mesh(box), material=svo.Material.diffuse((0.7,) * 3))
    inside.add_light(svo.Light("point", intensity=2.0, position=(0.3, 0.5, 0.2)))
    inside.camera = svo.Camera((0.0, 0.0, 0.8), (0.0, 0.0, -1.0), fov=70)
    bright = svo.Environment((1.0, 1.0, 1.0), 10.0)
    leak = sky_seen(radiance_filter, inside, dataclasses.replace(inside, environment=bright))
    assert 0.0 <= leak < room, leak
    floor = open_plane(svo.Material.diffuse((0.7,) * 3), None)
    seen = sky_seen(radiance_filter, floor, dataclasses.replace(floor, environment=bright))
    assert open_ < seen < 1.001, seen


def test_a_scene_lit_by_its_sky_alone(tmp_path):
    """No lights and a sky: the CLI adds no default light, and the image shows the sky's light."""
    path = tmp_path / "plane.obj"
    trimesh.Trimesh(plane().vertices, plane().faces).export(path)
    out = tmp_path / "sky.png"
    args = [sys.executable, "-m", "svo", "render", str(path), "-o", str(out), "--size", "48x48"]
    done = subprocess.run(args + ["--levels", "5", "--sky", "0.5,0.6,0.8"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "adding a directional light" not in done.stderr
    assert _png(out).mean() > 0.1
    bad = subprocess.run(args + ["--sky", "0.5,0.6"], capture_output=True, text=True)
    assert bad.returncode == 2 and "R,G,B" in bad.stderr
    bad = subprocess.run(args + ["--sky", "0.5,-1,0"], capture_output=True, text=True)
    assert bad.returncode == 2 and "not negative" in bad.stderr


def _png(path):
    from PIL import Image

    return np.asarray(Image.open(path), np.float32) / 255.0


@pytest.mark.parametrize(
    "kwargs",
    [
        {"color": (-1.0, 0.0, 0.0)},
        {"color": (1.0, float("nan"), 0.0)},
        {"intensity": float("inf")},
        {"intensity": -2.0},
        {"color": (1.0, 1.0)},
    ],
)
def test_bad_environments(kwargs):
    with pytest.raises(svo.ArgumentError):
        svo.Environment(**kwargs)


def test_an_environment_of_another_type():
    scene = open_plane(svo.Material.diffuse((0.6,) * 3))
    scene.environment = (1.0, 1.0, 1.0)
    with pytest.raises(svo.ArgumentError, match="svo.Environment"):
        svo.Renderer(scene, levels=4)


# Equirectangular maps, made here with the documented convention: texel (u, v) looks along
# phi = 2 pi u from -z through +x, theta = pi v from +y.
def directions(width, height):
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    phi, theta = np.meshgrid(2 * np.pi * u, np.pi * v)
    return np.stack([np.sin(theta) * np.sin(phi), np.cos(theta), -np.sin(theta) * np.cos(phi)], -1)


def linear_sky(d):
    """A sky linear in the direction, so that bilinear lookups of it are nearly exact."""
    return np.stack([1.0 + 0.5 * d[..., 0], 1.0 + 0.5 * d[..., 1], 1.0 + 0.5 * d[..., 2]], -1).astype(np.float32)


def sun_sky(d):
    """A blue sky, a dim ground and a warm sun 30 degrees up towards +x, -z (15 degrees wide)."""
    sun = np.array([np.cos(np.pi / 6) * np.sin(np.pi / 4), np.sin(np.pi / 6), -np.cos(np.pi / 6) * np.cos(np.pi / 4)])
    glow = np.exp((d @ sun - 1.0) / (1.0 - np.cos(np.radians(15.0))))[..., None]
    up = np.clip(d[..., 1:2], 0.0, 1.0)
    sky = np.where(d[..., 1:2] > 0, np.array([0.3, 0.5, 1.0]) * (0.4 + 0.6 * up), np.array([0.12, 0.1, 0.08]))
    return (sky + 20.0 * glow * np.array([1.0, 0.8, 0.5])).astype(np.float32)


def write_hdr(path, img):
    """A Radiance .hdr file of flat (not run-length encoded) RGBE scanlines."""
    m = img.max(-1)
    mant, exp = np.frexp(m)
    scale = np.where(m > 1e-30, mant * 256.0 / np.maximum(m, 1e-30), 0.0)
    rgbe = np.concatenate([(img * scale[..., None]).astype(np.uint8), np.where(m > 1e-30, exp + 128, 0)[..., None]], -1)
    header = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y %d +X %d\n" % img.shape[:2]
    path.write_bytes(header + rgbe.astype(np.uint8).tobytes())


def view_rays(camera, width, height):
    eye, target = np.asarray(camera.eye, np.float64), np.asarray(camera.target, np.float64)
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    t = np.tan(np.radians(camera.fov) / 2)
    x = (2 * (np.arange(width) + 0.5) / width - 1) * t * width / height
    y = (1 - 2 * (np.arange(height) + 0.5) / height) * t
    d = forward + x[None, :, None] * right + y[:, None, None] * up
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def rotated(d, degrees):
    """Directions turned by -degrees about +y: where a sky turned by degrees shows them."""
    a = np.radians(-degrees)
    x, z = d[..., 0] * np.cos(a) + d[..., 2] * np.sin(a), -d[..., 0] * np.sin(a) + d[..., 2] * np.cos(a)
    return np.stack([x, d[..., 1], z], -1)


@pytest.mark.parametrize("rotation", [0.0, 90.0, -30.0])
def test_the_background_shows_the_map(tmp_path, rotation):
    """Background pixels read the map along their view ray, at its full resolution, turned as
    documented (a mirrored or unturned lookup is off by up to a third)."""
    path = tmp_path / "linear.exr"
    save_image(linear_sky(directions(256, 128)), path)
    scene = open_plane(svo.Material.diffuse((0.5,) * 3), svo.Environment.load(path, rotation=rotation))
    scene.camera = svo.Camera((0.0, 0.6, 2.5), (0.3, 1.2, 0.0), fov=60)
    frame = svo.Renderer(scene, levels=4).render_all(64, 48)
    sky = frame["albedo"].sum(-1) == 0
    assert sky.mean() > 0.5
    expected = linear_sky(rotated(view_rays(scene.camera, 64, 48), rotation))
    np.testing.assert_allclose(frame["direct"][sky], expected[sky], rtol=4e-3, atol=2e-3)


def test_hdr_and_exr_maps_agree(tmp_path):
    sky = sun_sky(directions(128, 64))
    write_hdr(tmp_path / "sun.hdr", sky)
    save_image(sky, tmp_path / "sun.exr")
    frames = []
    for name in ("sun.hdr", "sun.exr"):
        scene = box_on_plane()
        scene.environment = svo.Environment.load(tmp_path / name, intensity=0.5)
        frames.append(svo.Renderer(scene, levels=5).render(48, 48))
    # RGBE keeps 8 bits of mantissa: about 0.4% a texel.
    np.testing.assert_allclose(frames[0], frames[1], rtol=0.01, atol=1e-3)
    assert frames[1].max() > 0.2


def test_a_map_lights_the_scene_as_a_path_tracer_does():
    """The sun-and-sky map, turned 40 degrees, on the box on a plane against Mitsuba's envmap of
    the same file (direct light only): the cones read the map box-filtered to their aperture.
    Measured: HDR-FLIP 0.089, relative RMSE 15% (12 diffuse cones under-resolve a sun 20 times
    the sky and 15 degrees wide: with 32, 0.069 and 9%; the mirrored turn gives 0.157)."""
    from svo import mitsuba_ref

    path = OUTPUT / "sun_sky.exr"
    OUTPUT.mkdir(parents=True, exist_ok=True)
    save_image(sun_sky(directions(256, 128)), path)
    scene = box_on_plane()
    scene.environment = svo.Environment.load(path, intensity=0.5, rotation=40.0)
    frame = svo.Renderer(scene, levels=6).render_all(96, 96)
    reference = mitsuba_ref.render_reference(scene, 96, 96, spp=512, max_depth=2)
    c = mitsuba_ref.compare(frame["color"], reference)
    ok = c["flip"] < 0.11 and c["rel_rmse"] < 0.19
    if not ok:
        save_image(frame["color"], OUTPUT / "sun_sky_actual.png")
        save_image(reference, OUTPUT / "sun_sky_reference.png")
        save_image(np.abs(frame["color"] - reference), OUTPUT / "sun_sky_difference.png")
    assert ok, {k: v for k, v in c.items() if k != "flip_map"}


def test_bad_environment_maps(tmp_path):
    with pytest.raises(svo.FileError):
        svo.Environment.load(tmp_path / "missing.hdr")
    (tmp_path / "sky.png").write_bytes(b"not an image")
    with pytest.raises(svo.ArgumentError, match=r"\.hdr or \.exr"):
        svo.Environment.load(tmp_path / "sky.png")
    (tmp_path / "broken.hdr").write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 4 +X 4\nshort")
    with pytest.raises(svo.FormatError):
        svo.Environment.load(tmp_path / "broken.hdr")
    with pytest.raises(svo.ArgumentError):
        svo.Environment.load(tmp_path / "missing.hdr", rotation=float("nan"))


def test_the_cli_takes_an_environment_map(tmp_path):
    path = tmp_path / "plane.obj"
    trimesh.Trimesh(plane().vertices, plane().faces).export(path)
    save_image(sun_sky(directions(64, 32)), tmp_path / "sky.exr")
    out = tmp_path / "env.png"
    args = [sys.executable, "-m", "svo", "render", str(path), "-o", str(out), "--size", "48x48", "--levels", "5"]
    done = subprocess.run(
        args + ["--environment", str(tmp_path / "sky.exr"), "--environment-rotation", "90"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert "adding a directional light" not in done.stderr and _png(out).mean() > 0.05
    bad = subprocess.run(args + ["--environment", str(tmp_path / "none.hdr")], capture_output=True, text=True)
    assert bad.returncode != 0 and "none.hdr" in bad.stderr and "Traceback" not in bad.stderr
    # --sun: the map's sun as a light, which the direct light shows (without, only the sky is direct).
    save_image(small_sun_sky(directions(128, 64))[0] * 0.05, tmp_path / "small_sun.exr")
    env = ["--environment", str(tmp_path / "small_sun.exr"), "--output", "direct"]
    for sun, name in (([], "gathered.png"), (["--sun"], "sun.png")):
        args[6] = str(tmp_path / name)
        done = subprocess.run(args + env + sun, capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
    gathered, sun = _png(tmp_path / "gathered.png"), _png(tmp_path / "sun.png")
    assert sun.mean() > gathered.mean() + 0.1, (sun.mean(), gathered.mean())
    no_sun = subprocess.run(args + ["--sun"], capture_output=True, text=True)
    assert no_sun.returncode == 2 and "--environment" in no_sun.stderr and "Traceback" not in no_sun.stderr


def test_a_white_sphere_under_a_uniform_sky():
    """A white Lambertian sphere (albedo rho) on a grey floor under a uniform sky of radiance L:
    the top of the sphere sees the whole upper hemisphere of sky, so its radiance is rho L (an exact
    answer; measured 0.7993-0.7998 for rho = 0.8), and where it meets the floor both darken (ambient
    occlusion; measured: the floor beside the contact 0.42 of the floor far off, itself 0.47 for an
    albedo of 0.5 as it sees a little of the ball; the underside 0.38 of the top)."""
    rho, floor_rho = 0.8, 0.5
    sky = svo.Environment((1.0, 1.0, 1.0), intensity=2.0)
    ball = trimesh.creation.icosphere(subdivisions=4, radius=0.5)
    ball.apply_translation((0, 0.5, 0))
    scene = svo.Scene(environment=sky)
    scene.add_mesh(plane(), material=svo.Material.diffuse((floor_rho,) * 3))
    sphere = svo.Mesh(ball.vertices, ball.faces, normals=ball.vertex_normals)
    scene.add_mesh(sphere, material=svo.Material.diffuse((rho,) * 3))
    scene.camera = svo.Camera((0.0, 1.6, 2.4), (0.0, 0.35, 0.0), fov=45)
    frame = svo.Renderer(scene, levels=7).render_all(96, 96)
    albedo, normal, light = frame["albedo"][..., 0], frame["normal"], frame["indirect_diffuse"].mean(-1) / 2.0
    on_ball = np.abs(albedo - rho) < 0.05
    on_floor = np.abs(albedo - floor_rho) < 0.05
    top = on_ball & (normal[..., 1] > 0.97)
    assert top.sum() >= 4
    np.testing.assert_allclose(light[top], rho, rtol=0.03)
    # The floor just below the ball's silhouette against the floor at the image's lower corners.
    rows, cols = np.nonzero(on_ball)
    mid = slice(cols.min() + (cols.max() - cols.min()) // 3, cols.max() - (cols.max() - cols.min()) // 3)
    contact = np.zeros_like(on_floor)
    contact[rows.max() + 1 : rows.max() + 8, mid] = True
    far = np.zeros_like(on_floor)
    far[-8:, :10] = far[-8:, -10:] = True
    contact &= on_floor
    far &= on_floor
    assert contact.sum() > 10 and far.sum() > 10
    np.testing.assert_allclose(light[far], floor_rho, rtol=0.15)
    assert light[contact].mean() < 0.5 * light[far].mean(), (light[contact].mean(), light[far].mean())
    under = on_ball & (normal[..., 1] < -0.2)
    assert under.sum() > 0 and light[under].mean() < 0.6 * light[top].mean()


def small_sun_sky(d):
    """A blue sky over a dim ground, and a sun 3 degrees in radius, 30 degrees up towards +x, -z,
    some 5000 times the sky: the light the cones under-sample."""
    sun = np.array([np.cos(np.pi / 6) * np.sin(np.pi / 4), np.sin(np.pi / 6), -np.cos(np.pi / 6) * np.cos(np.pi / 4)])
    disc = (d @ sun > np.cos(np.radians(3.0)))[..., None]
    sky = np.where(d[..., 1:2] > 0, np.array([0.3, 0.5, 1.0]), np.array([0.12, 0.1, 0.08]))
    return (sky + disc * np.array([3000.0, 2600.0, 2000.0])).astype(np.float32), sun


def test_the_sun_taken_out_of_a_map_lights_as_a_path_tracer_does(tmp_path):
    """A map with a small, bright sun, taken out as a directional light (sun=True): the plane's
    direct light is its albedo / pi times the sun's irradiance (the disc's radiance over its
    solid angle, from the map's texels) times the sine of its elevation, within 3%; the box's
    shadow falls away from the sun; and the image is nearer Mitsuba's path tracing of the
    untouched map than the cones gathering the sun themselves. Measured HDR-FLIP: 0.066 taken
    out, 0.167 not. A uniform sky, or a map without a sun, refuses sun=True."""
    from svo import mitsuba_ref

    w, h = 512, 256
    d = directions(w, h)
    sky, towards = small_sun_sky(d)
    path = tmp_path / "small_sun.exr"
    save_image(sky, path)
    intensity = 0.02
    frames, flips = {}, {}
    scene = box_on_plane()
    for sun in (False, True):
        scene.environment = svo.Environment.load(path, intensity=intensity, sun=sun)
        frames[sun] = svo.Renderer(scene, levels=6).render_all(96, 96)
    reference = mitsuba_ref.render_reference(scene, 96, 96, spp=256, max_depth=3)
    for sun in (False, True):
        flips[sun] = mitsuba_ref.compare(frames[sun]["color"], reference)["flip"]
    print("sun taken out FLIP", flips[True], "gathered by the cones", flips[False])
    assert flips[True] < 0.09 and flips[True] < 0.6 * flips[False], flips
    # The sun's irradiance from the map: its disc's texels over their solid angles.
    theta = np.pi * (np.arange(h) + 0.5) / h
    solid = np.broadcast_to((2 * np.pi / w) * (np.pi / h) * np.sin(theta)[:, None], (h, w))
    disc = (d @ towards) > np.cos(np.radians(3.0))
    e_sun = (sky[disc] - np.where(d[disc][:, 1:2] > 0, [0.3, 0.5, 1.0], 0)).T @ solid[disc] * intensity
    direct = frames[True]["direct"]
    on_plane = np.abs(frames[True]["albedo"][..., 0] - 0.5) < 0.01
    lit = on_plane & (direct.sum(-1) > 0)
    want = 0.5 / np.pi * e_sun * np.sin(np.pi / 6)
    np.testing.assert_allclose(np.median(direct[lit], axis=0), want, rtol=0.03)
    assert (frames[False]["direct"][on_plane] == 0).all()
    # The shadow: plane pixels in the dark lie on the far side of the box from the sun (left, in front).
    dark = on_plane & (direct.sum(-1) == 0)
    assert dark.sum() > 20
    cols = np.nonzero(on_plane)[1]
    assert np.nonzero(dark)[1].mean() < cols.mean()
    with pytest.raises(svo.ArgumentError, match="uniform sky"):
        svo.Renderer(dataclasses.replace(scene, environment=svo.Environment(sun=True)), levels=4)
    save_image(linear_sky(d), tmp_path / "overcast.exr")
    with pytest.raises(svo.ArgumentError, match="no sun"):
        svo.Environment.load(tmp_path / "overcast.exr", sun=True)
