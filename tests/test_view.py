"""The viewer (`svo view`, `svo.view`) in a real window on a virtual X display (Xvfb, started
here): a scripted run's screenshot (read back from the presented surface) equals `svo render` of
the same camera and size, an output switch shows that output, and without a display it says so
and exits 2. Each run is its own process: a process opens one window's event loop."""

import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
from PIL import Image

SIZE = "96x72"


@pytest.fixture(scope="module")
def display():
    """A virtual X display of its own for the module's runs."""
    xvfb = shutil.which("Xvfb")
    assert xvfb, "Xvfb is needed for the viewer's tests: apt-get install xvfb (scripts/setup.sh does)"
    for number in range(91, 120):
        if os.path.exists(f"/tmp/.X11-unix/X{number}") or os.path.exists(f"/tmp/.X{number}-lock"):
            continue
        proc = subprocess.Popen([xvfb, f":{number}", "-screen", "0", "640x480x24", "-nolisten", "tcp"])
        for _ in range(50):
            if os.path.exists(f"/tmp/.X11-unix/X{number}"):
                break
            time.sleep(0.1)
        if proc.poll() is None:
            yield f":{number}"
            proc.terminate()
            proc.wait(10)
            return
    pytest.fail("no free X display number for Xvfb")


def svo(*args, env=None, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "svo", *args], capture_output=True, text=True, env=env, timeout=timeout
    )


def image(path):
    return np.asarray(Image.open(path).convert("RGB"), np.float64)


@pytest.mark.parametrize("output", ["color", "albedo"])
def test_scripted_screenshot_equals_svo_render(display, tmp_path, output):
    """Same renderer, camera and size: the window shows what `svo render` writes, within 1/255
    (the tone map runs on the GPU here, in numpy there)."""
    env = {**os.environ, "DISPLAY": display}
    shot = tmp_path / "shot.png"
    done = svo(
        "view", "--size", SIZE, "--levels", "5", "--output", output, "--frames", "3", "--screenshot", str(shot), env=env
    )
    assert done.returncode == 0, done.stderr
    rendered = tmp_path / "render.png"
    ref = svo("render", "--size", SIZE, "--levels", "5", "--output", output, "-o", str(rendered))
    assert ref.returncode == 0, ref.stderr
    a, b = image(shot), image(rendered)
    assert a.shape == b.shape == (72, 96, 3)
    assert np.abs(a - b).max() <= 1.0 and a.std() > 10, (np.abs(a - b).max(), a.std())


def test_the_first_view_can_be_given(display, tmp_path):
    """--camera EYE:TARGET: another view, another picture."""
    env = {**os.environ, "DISPLAY": display}
    pictures = []
    for camera in ("0,1,3.9:0,1,0", "2.5,1.5,3:0,0.8,0"):
        shot = tmp_path / f"{len(pictures)}.png"
        done = svo(
            "view",
            "--size",
            SIZE,
            "--levels",
            "5",
            "--camera",
            camera,
            "--frames",
            "2",
            "--screenshot",
            str(shot),
            env=env,
        )
        assert done.returncode == 0, done.stderr
        pictures.append(image(shot))
    assert np.abs(pictures[0] - pictures[1]).mean() > 5


def test_no_display_is_a_clear_error():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    done = svo("view", "--frames", "1", env=env, timeout=120)
    assert done.returncode == 2
    assert "no display" in done.stderr and "svo render" in done.stderr
    assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1
    code = "import svo\ntry:\n    svo.view(frames=1)\nexcept svo.DeviceError as e:\n    print('DeviceError', e)\n"
    py = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert py.returncode == 0 and "DeviceError no display" in py.stdout, py.stderr


def test_bad_view_arguments():
    import svo as svo_module

    with pytest.raises(svo_module.ArgumentError, match="output"):
        svo_module.view(output="shadows")
    with pytest.raises(svo_module.ArgumentError, match="frames"):
        svo_module.view(frames=0)
    with pytest.raises(svo_module.ArgumentError, match="screenshot"):
        svo_module.view(screenshot="x.jpg")


def peak_rss_kib(display, frames):
    """The peak resident memory of a process that shows the Cornell box spinning for `frames`
    rendered frames, and its stderr."""
    code = (
        "import resource, svo\n"
        f"svo.view(None, 64, 48, levels=4, frames={frames}, spin=3.0)\n"
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={**os.environ, "DISPLAY": display},
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    return int(done.stdout.strip().splitlines()[-1]), done.stderr


def test_spinning_frames_keep_memory_flat(display):
    """300 frames, each rendered from a new view, peak no higher than 100 do (within 5%; the first
    tens of frames warm the allocators up): the per-frame textures and buffers are released."""
    short, _ = peak_rss_kib(display, 100)
    long, stderr = peak_rss_kib(display, 300)
    assert "300 frames rendered" in stderr, stderr
    assert long < 1.05 * short, (short, long)


class Window:
    """`svo view` running on `display` (its P key writing `shot`), driven by xdotool: the window
    focused, keys and the pointer through XTEST as a person's would be."""

    def __init__(self, display, tmp_path, *args, shot="shot.png", overlay=False, samples=1):
        assert shutil.which("xdotool"), "xdotool drives the viewer's tests: apt-get install xdotool"
        self.env = {**os.environ, "DISPLAY": display}
        self.shot = tmp_path / shot
        cmd = [sys.executable, "-m", "svo", "view", "--size", "160x120", "--levels", "5"]
        cmd.append("--overlay" if overlay else "--no-overlay")
        cmd += ["--samples", str(samples)]
        self.proc = subprocess.Popen(
            [*cmd, "--screenshot", str(self.shot), *args],
            env=self.env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        found = self.xdo("search", "--sync", "--onlyvisible", "--name", "^svo", timeout=300)
        self.window = found.stdout.split()[0]
        self.xdo("windowfocus", "--sync", self.window)

    def xdo(self, *args, timeout=60):
        return subprocess.run(
            ["xdotool", *args], env=self.env, capture_output=True, text=True, check=True, timeout=timeout
        )

    def snap(self):
        """What the window shows, through its screenshot key."""
        if self.shot.exists():
            self.shot.unlink()
        self.xdo("key", "p")
        for _ in range(600):
            if self.shot.exists():
                try:
                    return read(self.shot)
                except (OSError, SyntaxError, RuntimeError):
                    pass  # still being written
            assert self.proc.poll() is None, self.proc.communicate()[1]
            time.sleep(0.1)
        pytest.fail("the viewer wrote no screenshot")

    def drag(self, x0, y0, x1, y1, button="1"):
        self.xdo("mousemove", "--window", self.window, str(x0), str(y0))
        self.xdo("mousedown", button)
        # The first move after the press only marks where the drag starts.
        self.xdo("mousemove", "--window", self.window, str(x0 + 1), str(y0))
        time.sleep(0.3)
        self.xdo("mousemove", "--window", self.window, str(x1 + 1), str(y1))
        time.sleep(0.3)
        self.xdo("mouseup", button)


def read(path):
    """A PNG's grey levels, or an EXR's linear values."""
    if path.suffix == ".exr":
        import mitsuba as mi

        return np.asarray(mi.Bitmap(str(path)), np.float64)
    return image(path)


def turned(eye, target, angle):
    """`eye` turned by `angle` radians about the vertical through `target` (as the viewer's orbit)."""
    v = np.subtract(eye, target)
    c, s = np.cos(angle), np.sin(angle)
    return tuple(np.add(target, (v[0] * c + v[2] * s, v[1], -v[0] * s + v[2] * c)))


def rendered(tmp_path, eye, target, output="color", levels=5):
    out = tmp_path / f"render-{output}.png"
    done = svo(
        "render", "--size", "160x120", "--levels", str(levels), "--output", output, "-o", str(out),
        "--eye", *(repr(float(v)) for v in eye), "--target", *(repr(float(v)) for v in target),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return image(out)


def assert_close(a, b):
    """The same renderer and camera (to float rounding): within a grey level but at a few edges."""
    assert a.shape == b.shape
    off = np.abs(a - b).max(axis=2) > 2.0
    assert off.mean() < 0.01, (off.mean(), np.abs(a - b).max())


def test_the_mouse_and_keys_drive_the_view(display, tmp_path):
    """In a real window: a 40-pixel orbit drag turns the view 0.4 radians about the target (the
    picture is `svo render`'s from there), two wheel clicks bring it closer (0.9 as far a step),
    key 6 shows the albedo, Escape closes with exit code 0."""
    eye, target = (0.0, 1.0, 3.9), (0.0, 1.0, 0.0)  # the Cornell box's camera
    w = Window(display, tmp_path)
    start = w.snap()
    assert_close(start, rendered(tmp_path, eye, target))
    w.drag(80, 60, 120, 60)
    after = w.snap()
    eye = turned(eye, target, -0.4)
    assert np.abs(after - start).mean() > 3
    assert_close(after, rendered(tmp_path, eye, target))
    w.xdo("click", "4")
    w.xdo("click", "4")
    closer = w.snap()
    # Each wheel step brings the eye 0.9 as far; X delivers a click through XTEST as one step or
    # two (a button and a scroll valuator), so the test finds how many.
    views = [tuple(np.add(target, np.subtract(eye, target) * 0.9**n)) for n in (2, 3, 4)]
    offs = [np.mean(np.abs(closer - rendered(tmp_path, e, target)).max(axis=2) > 2.0) for e in views]
    eye = views[int(np.argmin(offs))]
    assert_close(closer, rendered(tmp_path, eye, target))
    w.xdo("key", "6")
    assert_close(w.snap(), rendered(tmp_path, eye, target, "albedo"))
    w.xdo("key", "Escape")
    out, err = w.proc.communicate(timeout=120)
    assert w.proc.returncode == 0, err


def test_flying_and_exr_screenshots(display, tmp_path):
    """W flies forward by a twentieth of the distance to the target (the target with it); an .exr
    screenshot holds the shown output's linear values, the renderer's own."""
    import svo as svo_module

    eye, target = (0.0, 1.0, 3.9), (0.0, 1.0, 0.0)
    w = Window(display, tmp_path, "--output", "albedo", shot="shot.exr")
    w.xdo("key", "w")
    flown = w.snap()
    w.xdo("key", "Escape")
    assert w.proc.wait(120) == 0
    step = 0.05 * 3.9
    camera = svo_module.Camera((eye[0], eye[1], eye[2] - step), (target[0], target[1], target[2] - step), fov=37.0)
    r = svo_module.Renderer(svo_module.Scene.cornell_box(), levels=5)
    want = r.render(160, 120, camera, output="albedo")
    assert flown.shape == want.shape == (120, 160, 3)
    off = np.abs(flown - want).max(axis=2) > 1e-3
    assert off.mean() < 0.01 and want.std() > 0.05, (off.mean(), want.std())


def test_frames_are_rendered_smaller_while_the_view_moves(display, tmp_path):
    """During a drag the frames are rendered at half the window's size, their indirect light at
    twice the indirect step (the title names both: 1 for 80x60 frames, so 2); at rest the full
    frame follows."""
    w = Window(display, tmp_path)
    w.snap()

    def title():
        return w.xdo("getwindowname", w.window).stdout

    w.xdo("mousemove", "--window", w.window, "80", "60")
    w.xdo("mousedown", "1")
    seen = []
    for i in range(20):
        w.xdo("mousemove", "--window", w.window, str(81 + 2 * i), "60")
        time.sleep(0.05)
        seen.append(title())
    w.xdo("mouseup", "1")
    assert any("(80x60, indirect step 2," in t for t in seen), seen
    for _ in range(200):
        if "(160x120," in title():
            break
        time.sleep(0.1)
    assert "(160x120," in title(), title()
    w.xdo("key", "Escape")
    assert w.proc.wait(120) == 0


def test_the_overlay_panel_shows_and_h_hides_it(display, tmp_path):
    """An interactive run shows the overlay panel (egui) over the frame at the start: the window
    differs from `svo render` in the panel's corner and equals it elsewhere; H hides the panel and
    the window is the frame again; a scripted run shows it only when asked (--overlay)."""
    eye, target = (0.0, 1.0, 3.9), (0.0, 1.0, 0.0)
    frame = rendered(tmp_path, eye, target)
    w = Window(display, tmp_path, overlay=True)
    shown = w.snap()
    off = np.abs(shown - frame).max(axis=2) > 2.0
    assert off[:30, :60].mean() > 0.3, off[:30, :60].mean()  # the panel's title bar, top left
    w.xdo("key", "h")
    hidden = w.snap()
    assert_close(hidden, frame)
    w.xdo("key", "h")
    again = np.abs(w.snap() - frame).max(axis=2) > 2.0
    assert again[:30, :60].mean() > 0.3, again[:30, :60].mean()
    w.xdo("key", "Escape")
    assert w.proc.wait(120) == 0
    env = {**os.environ, "DISPLAY": display}
    shots = []
    for flag in ([], ["--overlay"]):
        shot = tmp_path / f"scripted{len(shots)}.png"
        done = svo(
            "view", "--size", "160x120", "--levels", "5", "--frames", "2", "--screenshot", str(shot), *flag, env=env
        )
        assert done.returncode == 0, done.stderr
        shots.append(image(shot))
    assert_close(shots[0], frame)
    assert (np.abs(shots[1] - frame).max(axis=2) > 2.0)[:30, :60].mean() > 0.3


def ldr_flip(a, b):
    """The mean LDR-FLIP error between two 8-bit pictures (`b` the reference)."""
    import flip_evaluator

    return float(flip_evaluator.evaluate(b / 255.0, a / 255.0, "LDR", applyMagma=False)[1])


def supersampled(tmp_path, k, output="color"):
    out = tmp_path / f"ss{k}-{output}.png"
    done = svo(
        "render", "--size", "160x120", "--levels", "5", "--supersample", str(k), "--output", output, "-o", str(out)
    )
    assert done.returncode == 0, done.stderr
    return image(out)


# How far k x k jittered frames at the window's size are from `svo render --supersample k`, which
# renders k x k times the pixels: the same rays, but the indirect light's sparse samples lie on
# the frames' own grids (one pixel in 2 x 2 at 160x120, in 4 x 4 at 320x240), so its
# interpolation differs (measured for the Cornell box: 0.009 for 2 x 2, 0.011 for 4 x 4, against
# 0.025 between a single sample and 2 x 2).
ACCUMULATED_FLIP = 0.016


def test_a_view_at_rest_accumulates_toward_the_supersampled_image(display, tmp_path):
    """Once the view rests, jittered frames add up (the title counts them) to `svo render
    --supersample 2`'s picture, within ACCUMULATED_FLIP, and nearer it than a single frame is; a
    new output starts the sum again and reaches its own supersampled picture."""
    w = Window(display, tmp_path, samples=4)

    def title():
        return w.xdo("getwindowname", w.window).stdout

    def wait_for(*words):
        for _ in range(300):
            if all(word in title() for word in words):
                return
            time.sleep(0.1)
        pytest.fail(f"the title never showed {words}: {title()!r}")

    wait_for("4 of 4 samples")
    accumulated, want = w.snap(), supersampled(tmp_path, 2)
    single = rendered(tmp_path, (0.0, 1.0, 3.9), (0.0, 1.0, 0.0))
    near, far = ldr_flip(accumulated, want), ldr_flip(single, want)
    assert near < ACCUMULATED_FLIP and near < 0.6 * far, (near, far)
    w.xdo("key", "6")
    wait_for("albedo", "4 of 4 samples")
    albedo = w.snap()
    assert ldr_flip(albedo, supersampled(tmp_path, 2, "albedo")) < ACCUMULATED_FLIP
    w.xdo("key", "Escape")
    assert w.proc.wait(120) == 0


def scripted(display, tmp_path, frames, samples, *args, shot="shot.png"):
    path = tmp_path / shot
    env = {**os.environ, "DISPLAY": display}
    done = svo(
        "view", "--size", "160x120", "--levels", "5", "--frames", str(frames), "--samples", str(samples),
        "--screenshot", str(path), *args, env=env,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return read(path)


def test_accumulated_frames_converge_on_the_supersampled_image(display, tmp_path):
    """A scripted run at rest sums a frame a presented frame: 1, then 4 frames of 2 x 2 jitters
    come nearer `--supersample 2`'s picture, and 16 of 4 x 4 to `--supersample 4`'s."""
    want = supersampled(tmp_path, 2)
    one, four = (ldr_flip(scripted(display, tmp_path, n, 4), want) for n in (1, 4))
    assert four < ACCUMULATED_FLIP and four < 0.6 * one, (one, four)
    sixteen = ldr_flip(scripted(display, tmp_path, 16, 16), supersampled(tmp_path, 4))
    assert sixteen < ACCUMULATED_FLIP, sixteen


def test_an_exr_of_accumulated_frames_holds_their_mean(display, tmp_path):
    """The EXR screenshot of accumulated normals is their mean renormalised (unit where a surface
    was seen), near the supersampled render's normals; the color's EXR is its linear mean."""
    import svo as svo_module

    r = svo_module.Renderer(svo_module.Scene.cornell_box(), levels=5)
    for output in ("normal", "color"):
        got = scripted(display, tmp_path, 4, 4, "--output", output, shot=f"{output}.exr")
        want = r.render(160, 120, output=output, supersample=2)
        assert got.shape == want.shape == (120, 160, 3)
        if output == "normal":
            length = np.linalg.norm(got, axis=2)
            seen = np.linalg.norm(want, axis=2) > 0.5
            np.testing.assert_allclose(length[seen], 1.0, atol=1e-4)
        off = np.abs(got - want).max(axis=2) > 0.05 * max(1.0, float(want.max()))
        assert off.mean() < 0.03, off.mean()


def test_samples_must_be_a_square(display):
    env = {**os.environ, "DISPLAY": display}
    done = svo("view", "--frames", "1", "--samples", "3", env=env, timeout=120)
    assert done.returncode == 2 and "square number" in done.stderr, done.stderr
    import svo as svo_module

    with pytest.raises(svo_module.ArgumentError, match="samples"):
        svo_module.view(frames=1, samples=0)


def test_c_steps_through_the_scenes_cameras(display, tmp_path):
    """A glTF with two cameras: the viewer starts at the first, C shows the second (the picture is
    `svo render`'s from its eye, target and field of view), C again the first."""
    from test_scene import write_gltf

    down = [-0.3826834, 0.0, 0.0, 0.9238795]  # -45 degrees about x: looking down and along -z
    nodes = [
        {"camera": 0, "translation": [0.4, 0.4, 3.0]},
        {"camera": 1, "translation": [0.4, 2.0, 2.0], "rotation": down},
    ]
    cameras = [
        {"type": "perspective", "perspective": {"yfov": 0.6, "znear": 0.1}},
        {"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.1}},
    ]
    path = write_gltf(tmp_path / "two.gltf", {"nodes": nodes, "cameras": cameras})

    def render_from(eye, target, fov, name):
        out = tmp_path / name
        view = ["--eye", *map(str, eye), "--target", *map(str, target), "--fov", str(fov)]
        done = svo("render", str(path), "--size", "160x120", "--levels", "5", *view, "-o", str(out))
        assert done.returncode == 0, done.stderr
        return image(out)

    first = render_from((0.4, 0.4, 3.0), (0.4, 0.4, 2.0), np.degrees(0.6), "first.png")
    second = render_from((0.4, 2.0, 2.0), (0.4, 2.0 - 0.5**0.5, 2.0 - 0.5**0.5), np.degrees(0.8), "second.png")
    assert np.abs(first - second).mean() > 3
    w = Window(display, tmp_path, str(path))
    assert_close(w.snap(), first)
    w.xdo("key", "c")
    assert_close(w.snap(), second)
    w.xdo("key", "c")
    assert_close(w.snap(), first)
    w.xdo("key", "Escape")
    assert w.proc.wait(120) == 0


def test_the_voxels_output_shows_the_octrees_levels(display, tmp_path):
    """Output 8 (voxels) ray-casts the renderer's octree: the window shows the leaves as
    Octree.render does for the same octree (Scene.build_octree builds the renderer's), [ a
    coarser level (level 3 after two presses), ] a finer one again."""
    import svo as svo_module

    scene = svo_module.Scene.cornell_box()
    scene.build_octree(5, tmp_path / "box.svo", tile_levels=5)
    octree = svo_module.load_octree(tmp_path / "box.svo")

    def shown(level):
        lin = octree.render(160, 120, scene.camera, level=level).astype(np.float64)
        s = np.where(lin <= 0.0031308, lin * 12.92, 1.055 * np.maximum(lin, 0) ** (1 / 2.4) - 0.055)
        return np.round(np.clip(s, 0, 1) * 255)

    w = Window(display, tmp_path, "--output", "voxels")
    assert_close(w.snap(), shown(5))
    w.xdo("key", "bracketleft")
    w.xdo("key", "bracketleft")
    assert_close(w.snap(), shown(3))
    w.xdo("key", "bracketright")
    assert_close(w.snap(), shown(4))
    w.xdo("key", "Escape")
    assert w.proc.wait(120) == 0


def test_a_drag_with_l_held_moves_the_light(display, tmp_path):
    """With L held, a 30-pixel drag to the right moves the Cornell box's point light along the
    view's right (+x) by 30 pixels' width at its depth, the view staying; the window then shows
    what a renderer with the light there renders, and the viewer says where it put it."""
    import svo as svo_module

    w = Window(display, tmp_path)
    start = w.snap()
    w.xdo("keydown", "l")
    w.drag(80, 60, 110, 60)
    w.xdo("keyup", "l")
    moved = w.snap()
    w.xdo("key", "Escape")
    _, err = w.proc.communicate(timeout=120)
    assert w.proc.returncode == 0, err
    said = [line for line in err.splitlines() if line.startswith("svo view: light 0 (point) at")]
    assert len(said) == 1, err
    x, y, z = map(float, said[0].split(" at ")[1].split())
    scene = svo_module.Scene.cornell_box()
    light, cam = scene.lights[0], scene.camera
    depth = cam.eye[2] - light.position[2]
    want_x = light.position[0] + 30 * 2 * depth * np.tan(np.radians(cam.fov) / 2) / 120
    np.testing.assert_allclose((x, y, z), (want_x, light.position[1], light.position[2]), atol=2e-4)
    lit = svo_module.Renderer(
        scene.with_lights([svo_module.Light("point", light.intensity, position=(x, y, z))]), levels=5
    )
    out = tmp_path / "moved.png"
    svo_module.save_image(lit.render(160, 120, cam), out)
    assert np.abs(moved - start).mean() > 1.0
    assert_close(moved, image(out))


def test_minus_and_equals_rebuild_the_octree(display, tmp_path):
    """- builds the octree one level coarser and = one finer: the window then shows `svo render`
    at that depth; the voxels output follows the new depth too."""
    eye, target = (0.0, 1.0, 3.9), (0.0, 1.0, 0.0)
    w = Window(display, tmp_path)
    w.xdo("key", "minus")
    assert_close(w.snap(), rendered(tmp_path, eye, target, levels=4))
    w.xdo("key", "equal")
    w.xdo("key", "equal")
    assert_close(w.snap(), rendered(tmp_path, eye, target, levels=6))
    w.xdo("key", "Escape")
    _, err = w.proc.communicate(timeout=120)
    assert w.proc.returncode == 0, err
    assert "svo view: 4 levels" in err and "svo view: 6 levels" in err, err
