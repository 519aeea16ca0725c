"""The hybrid voxelizer: small triangles through the compute pass, the rest through the
rasterizer (the split forced both ways gives the same voxels, and the compute path matches the
exact reference); the unique step before the octree's levels (one fragment per voxel)."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_reference import check, triangle_soup
from test_tiled import assert_same_tree

import svo
from conftest import shared
from svo import reference as ref

ALL_COMPUTE = 2**32 - 1
ALL_RASTER = 0


def both_ways(mesh, resolution, mode="conservative", **kw):
    with svo.override_settings(small_triangle_pixels=ALL_RASTER):
        raster = svo.voxelize(mesh, resolution, mode, **kw)
    with svo.override_settings(small_triangle_pixels=ALL_COMPUTE):
        compute = svo.voxelize(mesh, resolution, mode, **kw)
    return raster, compute


def assert_same_voxels(a, b):
    assert a.fragments == b.fragments
    np.testing.assert_array_equal(a.coords, b.coords)
    np.testing.assert_array_equal(a.colors, b.colors)
    np.testing.assert_array_equal(a.normals, b.normals)
    np.testing.assert_array_equal(a.coverage, b.coverage)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tris=triangle_soup, resolution=st.integers(1, 64), mode=st.sampled_from(["conservative", "thin"]))
def test_random_triangles_give_the_same_voxels_both_ways(tris, resolution, mode):
    v = np.asarray(tris, np.float32).reshape(-1, 3)
    if np.ptp(v, axis=0).max() < 1e-30:
        return  # no float32 grid (tested in test_errors)
    mesh = svo.Mesh(v, np.arange(len(v)).reshape(-1, 3))
    assert_same_voxels(*both_ways(mesh, resolution, mode))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tris=triangle_soup, resolution=st.integers(1, 64))
def test_the_compute_path_matches_the_reference(tris, resolution):
    v = np.asarray(tris, np.float32).reshape(-1, 3)
    if np.ptp(v, axis=0).max() < 1e-30:
        return
    with svo.override_settings(small_triangle_pixels=ALL_COMPUTE):
        check(svo.Mesh(v, np.arange(len(v)).reshape(-1, 3)), resolution)


@pytest.mark.parametrize("mode", ["conservative", "thin"])
def test_shared_meshes_give_the_same_voxels_both_ways(bunny, mode):
    raster, compute = both_ways(bunny, 128, mode)
    assert len(raster) > 20000
    assert_same_voxels(raster, compute)


def test_textured_and_coloured_meshes_give_the_same_voxels_both_ways():
    # The helmet's base-colour map: each fragment's colour sampled in its footprint.
    raster, compute = both_ways(shared("gltf/DamagedHelmet/DamagedHelmet.glb"), 64)
    assert len(np.unique(raster.colors.view(np.uint32))) > 1000
    assert_same_voxels(raster, compute)
    # Vertex colours, interpolated at each pixel.
    rng = np.random.default_rng(3)
    v = rng.random((60, 3)).astype(np.float32)
    mesh = svo.Mesh(v, np.arange(60).reshape(-1, 3), colors=rng.integers(0, 256, (60, 4), np.uint8))
    assert_same_voxels(*both_ways(mesh, 48))


def test_a_split_build_takes_both_paths_and_matches_the_reference():
    # Sponza at 100^3 has triangles of many pixels (floors, walls) and of a few (mouldings,
    # plants): at 16 pixels one build sends them both ways.
    sponza = svo.load_mesh(shared("sponza-dabrovic/sponza.obj"))
    with svo.override_settings(small_triangle_pixels=16):
        cons, _, want = check(sponza, 100, max_extra=0.01)
    box = np.sort(np.ptp(sponza.vertices[sponza.faces], axis=1) / cons.voxel_size, axis=1)
    assert (box[:, 1] < 2).mean() > 0.5 and (box[:, 1] > 8).sum() > 100
    raster, compute = both_ways(sponza, 100)
    assert_same_voxels(raster, cons)
    assert_same_voxels(compute, svo.voxelize(sponza, 100))  # the default


def test_large_triangles_stay_exact_under_any_threshold():
    # One invocation walks a small triangle's pixels; lavapipe cut such loops short past about
    # 9000 fragments, so triangles of larger fragment bounds go to the rasterizer even when the
    # threshold would send them to compute.
    square = svo.Mesh([[0, 0, 0.5], [1, 0, 0.5], [1, 1, 0.5], [0, 1, 0.5]], [[0, 1, 2], [0, 2, 3]])
    for resolution in (48, 96, 112, 160):
        raster, compute = both_ways(square, resolution)
        assert len(raster) >= (resolution - 4) ** 2  # the square's plane of voxels, whole
        assert_same_voxels(raster, compute)


def test_tiled_builds_through_the_compute_path_equal_in_core(bunny, tmp_path):
    # A tile clips the pixels the compute pass walks as the raster pass clips its fragments.
    with svo.override_settings(small_triangle_pixels=ALL_RASTER):
        whole = svo.build_octree(bunny, 7)
    with svo.override_settings(small_triangle_pixels=ALL_COMPUTE):
        info = svo.build_octree(bunny, 7, out=tmp_path / "b.svo", tile_levels=4)
    assert info.level_nodes == whole.level_nodes and info.fragments == whole.fragments
    assert_same_tree(svo.load_octree(info.path), whole)


def test_voxels_met_by_many_fragments_are_built_once(bunny):
    # The unique step: at 32^3 the bunny's fragments are many per voxel, and a fragment list of a
    # few thousand makes chunks whose voxels recur across chunks. The voxels, their colours
    # and normals, and the octree's node count are those of one list.
    whole = svo.voxelize(bunny, 32)
    assert whole.fragments > 8 * len(whole)
    with svo.override_settings(fragment_limit=3000):
        split = svo.voxelize(bunny, 32)
    assert_same_voxels(whole, split)
    want = ref.mesh_reference(bunny, 32, whole.origin, whole.size)
    assert ref.compare(whole.coords, want, 32)[0] == 0
    a = svo.build_octree(bunny, 5)
    with svo.override_settings(fragment_limit=3000):
        b = svo.build_octree(bunny, 5)
    assert a.level_nodes == b.level_nodes and a.node_count == b.node_count


def test_the_split_setting_is_checked():
    with svo.override_settings(small_triangle_pixels=0):
        assert svo._svo.settings()["small_triangle_pixels"] == 0
    for bad in (-1, True, 2**32, 1.5):
        with pytest.raises(svo.ArgumentError, match="small_triangle_pixels"):
            with svo.override_settings(small_triangle_pixels=bad):
                pass
