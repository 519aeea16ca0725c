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
        svo_module.view(screenshot="x.png")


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
