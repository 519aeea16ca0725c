"""Animation output: frame times, the orbit camera, and videos, GIFs and PNG sequences read back
by independent readers (Pillow, imageio's ffmpeg) frame by frame against the renderer's own
frames; the CLI's --orbit --frames; bad requests refused."""

from __future__ import annotations

import math
import subprocess
import sys

import imageio.v2 as imageio
import numpy as np
import pytest
from PIL import Image

import svo
from svo.animation import orbit
from svo.io import tonemap
from svo.preview import srgb

SIZE = 32


@pytest.fixture(scope="module")
def renderer():
    scene = svo.Scene.cornell_box(mesh=None)
    scene.add_mesh(_ball(), np.eye(4), svo.Material.diffuse((0.9, 0.1, 0.1)), dynamic=True, name="ball")
    return svo.Renderer(scene, levels=4, shadow_size=64, origin=(-1.1, -0.1, -1.1), size=2.2)


def _ball() -> svo.Mesh:
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=1, radius=0.2)
    return svo.Mesh(np.asarray(s.vertices, np.float32), np.asarray(s.faces, np.uint32))


def expected(renderer, camera) -> np.ndarray:
    return srgb(tonemap(renderer.render(SIZE, SIZE, camera)))


def test_frame_times_are_evenly_spaced_up_to_the_end():
    assert np.allclose(svo.frame_times(0, 1, 4), [0, 0.25, 0.5, 0.75])
    assert np.allclose(svo.frame_times(1, 2.5, 2), [1, 1.5, 2])
    for bad in [(1, 1, 24), (2, 1, 24), (0, 1, 0), (0, 1, -3), (0, float("nan"), 24)]:
        with pytest.raises(svo.ArgumentError):
            svo.frame_times(*bad)


def test_the_orbit_turns_the_eye_around_the_target():
    cam = svo.Camera((0.0, 1.0, 3.0), (0.0, 1.0, 0.0), fov=40)
    quarter = orbit(cam, 1.0, 4.0)
    assert np.allclose(quarter.eye, (3.0, 1.0, 0.0), atol=1e-12)
    assert quarter.target == cam.target and quarter.fov == cam.fov
    assert np.allclose(orbit(cam, 4.0, 4.0).eye, cam.eye, atol=1e-12)
    d = np.subtract(orbit(cam, 0.7, 4.0).eye, cam.target)
    assert math.isclose(float(np.linalg.norm(d)), 3.0) and d[1] == 0.0


def moving_ball(renderer, t):
    m = np.eye(4)
    m[:3, 3] = (-0.5 + t, 0.5, 0.2)
    renderer.set_transform("ball", m)


def test_a_gif_holds_every_frame_as_rendered(renderer, tmp_path):
    times = svo.frame_times(0, 1, 3)
    cam = renderer.scene.default_camera()
    out = svo.render_animation(
        renderer, tmp_path / "a.gif", times, width=SIZE, height=SIZE, pose=moving_ball, camera=cam, orbit_period=4.0
    )
    gif = Image.open(out)
    assert gif.n_frames == 3 and gif.size == (SIZE, SIZE)
    assert abs(gif.info["duration"] - 1000 / 3) < 10 and gif.info["loop"] == 0  # GIF keeps centiseconds
    for i, t in enumerate(times):
        moving_ball(renderer, t)
        want = expected(renderer, orbit(cam, t, 4.0))
        gif.seek(i)
        got = np.asarray(gif.convert("RGB"))
        # GIF palettes quantize to 256 colours: close, not equal.
        assert np.abs(got.astype(int) - want).mean() < 6, i
    gif.seek(0)
    first = np.asarray(gif.convert("RGB")).astype(int)
    gif.seek(2)
    assert np.abs(np.asarray(gif.convert("RGB")).astype(int) - first).mean() > 1  # the ball moved


def test_a_png_sequence_holds_every_frame_exactly(renderer, tmp_path):
    times = svo.frame_times(0, 0.5, 4)
    svo.render_animation(renderer, tmp_path / "f" / "%03d.png", times, width=SIZE, height=SIZE, pose=moving_ball)
    files = sorted((tmp_path / "f").iterdir())
    assert [f.name for f in files] == ["000.png", "001.png"]
    for f, t in zip(files, times, strict=True):
        moving_ball(renderer, t)
        want = expected(renderer, renderer.scene.default_camera())
        assert np.array_equal(np.asarray(Image.open(f).convert("RGB")), want)


def test_an_mp4_reads_back_with_ffmpeg(renderer, tmp_path):
    times = svo.frame_times(0, 1, 5)
    out = svo.render_animation(renderer, tmp_path / "a.mp4", times, width=SIZE, height=SIZE, pose=moving_ball)
    reader = imageio.get_reader(out)
    assert reader.get_meta_data()["fps"] == 5
    frames = [np.asarray(f) for f in reader]
    assert len(frames) == 5 and frames[0].shape == (SIZE, SIZE, 3)
    moving_ball(renderer, times[-1])
    want = expected(renderer, renderer.scene.default_camera())
    assert np.abs(frames[-1].astype(int) - want).mean() < 8  # lossy H.264 of a tiny frame


@pytest.mark.parametrize("name", ["a.avi", "a.png", "f/%d.jpg", "f/%d%d.png"])
def test_unknown_animation_files_are_refused(renderer, tmp_path, name):
    with pytest.raises(svo.ArgumentError):
        svo.render_animation(renderer, tmp_path / name, [0.0, 0.1], width=SIZE, height=SIZE)


def test_the_cli_writes_an_orbit(tmp_path):
    out = tmp_path / "turn.gif"
    cmd = [sys.executable, "-m", "svo", "render", "--frames", "0:1:2", "--size", "24x24", "--levels", "4"]
    done = subprocess.run(cmd + ["--orbit", "-o", str(out)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    gif = Image.open(out)
    assert gif.n_frames == 2 and gif.size == (24, 24)
    refused = subprocess.run(cmd + ["-o", str(out)], capture_output=True, text=True)
    assert refused.returncode == 2 and "--orbit" in refused.stderr
