"""The octree ray caster (svo render --mode voxels): a golden image, and hits against a CPU ray
walk through the same voxels."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

import svo
from imaging import assert_matches_golden, read_png
from svo.preview import srgb


def cpu_hits(occupied, eye, forward, right, up, tan_half, width, height):
    """Which pixels' primary rays meet an occupied voxel (a 3-D DDA per ray, in voxel units)."""
    r = occupied.shape[0]
    ys, xs = np.mgrid[0:height, 0:width]
    ndc_x = (xs.ravel() + 0.5) / width * 2 - 1
    ndc_y = 1 - (ys.ravel() + 0.5) / height * 2
    d = forward + np.outer(ndc_x * tan_half * width / height, right) + np.outer(ndc_y * tan_half, up)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    with np.errstate(divide="ignore"):
        inv = 1.0 / d
    ta, tb = (0 - eye) * inv, (r - eye) * inv
    t0 = np.maximum(np.minimum(ta, tb).max(axis=1), 0)
    t1 = np.maximum(ta, tb).min(axis=1)
    live = t0 < t1
    p = eye + d * (t0[:, None] + 1e-6)
    c = np.clip(np.floor(p).astype(np.int64), 0, r - 1)
    step = np.where(d > 0, 1, -1)
    nxt = np.where(d > 0, c + 1, c)
    t_max = np.where(np.isfinite(inv), (nxt - eye) * inv, np.inf)
    t_delta = np.where(np.isfinite(inv), np.abs(inv), np.inf)
    hit = np.zeros(len(d), bool)
    for _ in range(3 * r + 3):
        inside = live & np.all((c >= 0) & (c < r), axis=1)
        cc = np.clip(c, 0, r - 1)
        now = inside & occupied[cc[:, 0], cc[:, 1], cc[:, 2]]
        hit |= now
        live &= inside & ~now
        if not live.any():
            break
        axis = np.argmin(t_max, axis=1)
        rows = np.arange(len(d))
        c[rows, axis] += np.where(live, step[rows, axis], 0)
        t_max[rows, axis] += t_delta[rows, axis]
    return hit.reshape(height, width)


def background(height, width):
    """The ray caster's background: a vertical grey ramp (shaders/octree_raycast.wgsl)."""
    ys = (np.arange(height) + 0.5) / height
    ramp = np.array([0.08, 0.085, 0.1]) + np.outer(1 - ys, np.array([0.24, 0.275, 0.32]))
    return np.broadcast_to(ramp[:, None, :], (height, width, 3))


def test_demo_scene_matches_golden():
    octree = svo.build_octree(svo.demo_scene(), 7)
    image = octree.render(160, 120)
    assert image.shape == (120, 160, 3) and image.dtype == np.float32
    assert_matches_golden("demo_voxels_l7", srgb(image))


@pytest.mark.parametrize("levels", [4, 6])
def test_hits_match_a_cpu_ray_walk(bunny, levels):
    octree = svo.build_octree(bunny, levels)
    r = octree.resolution
    occupied = np.zeros((r, r, r), bool)
    c = octree.leaf_coords()
    occupied[c[:, 0], c[:, 1], c[:, 2]] = True
    cam = octree.default_camera()
    width, height = 96, 80
    image = octree.render(width, height, cam)
    to_voxels = r / octree.size
    assert isinstance(cam, svo.Camera)
    eye = (np.asarray(cam.eye) - octree.origin) * to_voxels
    forward = np.asarray(cam.target) - np.asarray(cam.eye)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, cam.up)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    want = cpu_hits(occupied, eye, forward, right, up, np.tan(np.radians(cam.fov) / 2), width, height)
    got = np.abs(image - background(height, width)).max(axis=2) > 1e-4
    assert want.sum() > 0.1 * want.size
    mismatch = (got != want).mean()
    assert mismatch <= 0.005, f"{mismatch:.4f} of pixels disagree with the CPU ray walk"


def test_empty_octree_renders_background():
    mesh = svo.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    octree = svo.build_octree(mesh, 3, origin=(5, 5, 5), size=1.0)
    assert octree.level_nodes[-1] == 0
    image = octree.render(8, 6)
    np.testing.assert_allclose(image, background(6, 8), atol=1e-5)


def test_bad_render_arguments(bunny):
    octree = svo.build_octree(bunny, 4)
    for w, h in ((0, 10), (10, -1), (2.5, 10), (100000, 10)):
        with pytest.raises(svo.ArgumentError):
            octree.render(w, h)
    cam = octree.default_camera()
    bad = [{"eye": (0, 0, 0), "target": (0, 0, 0)}, {"fov": 0.0}, {"fov": np.nan}, {"up": (0, 0)}]
    bad.append({"up": tuple(np.asarray(cam.target) - cam.eye)})
    for change in bad:
        with pytest.raises(svo.ArgumentError):
            octree.render(16, 16, dataclasses.replace(cam, **change))
    for not_a_camera in ({"eye": (0, 0, 5)}, (cam.eye, cam.target, cam.up, cam.fov)):
        with pytest.raises(svo.ArgumentError, match="svo.Camera"):
            octree.render(16, 16, not_a_camera)


def test_cli_render_writes_png(tmp_path):
    out = tmp_path / "demo.png"
    run = subprocess.run(
        [sys.executable, "-m", "svo", "render", "--mode", "voxels", "--levels", "6", "--size", "64x48", "-o", str(out)],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    assert read_png(out).shape == (48, 64, 3)
    assert "build ms:" in run.stderr
    bad = subprocess.run([sys.executable, "-m", "svo", "render", "--size", "64by48"], capture_output=True, text=True)
    assert bad.returncode == 2 and "size" in bad.stderr
