"""The GPU context's development settings: read once from the environment, overridden by tests
through svo.override_settings, restored after the block; bad values refused, nothing changed."""

import os
import subprocess
import sys

import numpy as np
import pytest

import svo
from svo import _svo


def test_overrides_apply_inside_the_block_and_are_restored():
    before = dict(_svo.settings())
    with svo.override_settings(fragment_limit=4096, brick_staging_bytes=1, trace=False):
        inside = dict(_svo.settings())
        assert inside["fragment_limit"] == 4096 and inside["brick_staging_bytes"] == 1
    assert dict(_svo.settings()) == before


def test_restored_after_an_error_in_the_block():
    before = dict(_svo.settings())
    with pytest.raises(RuntimeError, match="inside"):
        with svo.override_settings(fragment_limit=64):
            raise RuntimeError("inside")
    assert dict(_svo.settings()) == before


def test_unknown_settings_and_a_new_page_size_are_refused_and_change_nothing():
    before = dict(_svo.settings())
    with pytest.raises(svo.ArgumentError, match="fragment_limt"):
        with svo.override_settings(fragment_limt=64):
            pass
    with pytest.raises(svo.ArgumentError, match="SVO_NODE_PAGE_TILES"):
        with svo.override_settings(node_page_tiles=64):
            pass
    assert dict(_svo.settings()) == before


def test_a_shader_patch_changes_the_pipelines_made_inside_the_block():
    # Direct light written doubled by a patched shade pass: the patched renderer's direct output
    # is twice the plain one's; a renderer made after the block is plain again.
    scene = svo.Scene.cornell_box()
    plain = svo.Renderer(scene, levels=4, shadow_size=128).render(24, 24, output="direct")
    patch = (
        "    frame[2u * i] = vec4<u32>(pack3(direct, ao)\n----\n    frame[2u * i] = vec4<u32>(pack3(2.0 * direct, ao)"
    )
    with svo.override_settings(shader_patch=patch):
        doubled = svo.Renderer(scene, levels=4, shadow_size=128).render(24, 24, output="direct")
    after = svo.Renderer(scene, levels=4, shadow_size=128).render(24, 24, output="direct")
    assert plain.max() > 0.05
    np.testing.assert_allclose(doubled, 2 * plain, rtol=2e-3, atol=1e-4)
    np.testing.assert_array_equal(after, plain)


def test_a_shader_patch_that_breaks_a_shader_is_a_gpu_error():
    """Invalid WGSL from a patch is wgpu's error, raised as GpuError (no panic), and the device
    serves the next renderer."""
    scene = svo.Scene.cornell_box(mesh=None)
    with svo.override_settings(shader_patch="fn shade(\n----\nfn shade( }"):
        with pytest.raises(svo.GpuError):
            svo.Renderer(scene, levels=4, shadow_size=64).render(8, 8)
    assert svo.Renderer(scene, levels=4, shadow_size=64).render(8, 8).max() > 0


def test_a_bad_environment_value_names_the_variable():
    code = "import svo\ntry:\n    svo.device_info()\nexcept svo.SvoError as e:\n    print('refused:', e)\n"
    env = dict(os.environ, SVO_FRAGMENT_LIMIT="lots")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "refused:" in out.stdout and "SVO_FRAGMENT_LIMIT" in out.stdout
