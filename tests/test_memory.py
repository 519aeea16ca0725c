"""Long runs keep their memory flat: 300 calls of each per-call API grow resident memory by less
than a few MiB in all. (Before, each call left 0.2-0.5 MiB behind: lavapipe's uniform inlining
cloned every dispatched shader that read a uniform buffer into its control flow and never freed
the clone; the shaders now read their parameters from storage buffers.)"""

from __future__ import annotations

import gc

import numpy as np
import pytest

import svo

CALLS = 300
WARMUP = 20
LIMIT_MIB = 4.0


def resident_mib() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 2**20


def growth(call) -> float:
    """Resident MiB added by CALLS calls, after WARMUP calls have filled the caches."""
    for _ in range(WARMUP):
        call()
    gc.collect()
    before = resident_mib()
    for _ in range(CALLS):
        call()
    gc.collect()
    return resident_mib() - before


@pytest.fixture(scope="module")
def renderer():
    return svo.Renderer(svo.Scene.cornell_box(), levels=5, shadow_size=256)


@pytest.fixture(scope="module")
def triangle():
    return svo.Mesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.5]], np.float32), np.array([[0, 1, 2]]))


def test_frames_keep_memory_flat(renderer):
    assert growth(lambda: renderer.render(64, 64)) < LIMIT_MIB


def test_light_changes_keep_memory_flat(renderer):
    lights = renderer.scene.lights
    assert growth(lambda: renderer.set_lights(lights)) < LIMIT_MIB


def test_octree_samples_keep_memory_flat(triangle):
    octree = svo.build_octree(triangle, levels=5)
    points = np.random.default_rng(1).random((100, 3), dtype=np.float32)
    assert growth(lambda: octree.sample(points)) < LIMIT_MIB


def test_voxelizations_keep_memory_flat(triangle):
    assert growth(lambda: svo.voxelize(triangle, 32)) < LIMIT_MIB


def test_gpu_objects_are_released(renderer, triangle):
    """No call leaves a wgpu object alive: the live buffers, textures, bind groups, ... are the
    same after a frame, a light change, a sample and a voxelization as before them."""
    octree = svo.build_octree(triangle, levels=5)
    points = np.zeros((4, 3), np.float32)

    def calls():
        renderer.render(32, 32)
        renderer.set_lights(renderer.scene.lights)
        octree.sample(points)
        svo.voxelize(triangle, 16)

    calls()
    before = svo.gpu_objects()
    for _ in range(3):
        calls()
    after = svo.gpu_objects()
    assert before["buffers"] > 0 and before["textures"] > 0, before
    assert after == before
