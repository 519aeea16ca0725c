"""GPU voxelization against the exact double-precision reference (svo.reference)."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import svo
from conftest import shared
from svo import reference as ref


def check(mesh, resolution, origin=None, size=None, max_extra=None):
    """Conservative output holds every reference voxel, and only voxels within the tolerance;
    on real meshes (``max_extra`` given) the extras are also few. Thin is a subset."""
    cons = svo.voxelize(mesh, resolution, "conservative", origin=origin, size=size)
    want = ref.mesh_reference(mesh, resolution, cons.origin, cons.size)
    missed, extra = ref.compare(cons.coords, want, resolution)
    assert missed == 0, f"{missed} reference voxels missing of {len(want)}"
    if max_extra is not None:
        assert extra <= 2 + max_extra * len(want), f"{extra} extra voxels of {len(want)}"
    # Every extra voxel comes within the stated tolerance of a triangle.
    near = ref.mesh_reference(mesh, resolution, cons.origin, cons.size, grow=2.01 * ref.eps(resolution))
    assert ref.compare(near, cons.coords, resolution)[0] == 0, "a voxel beyond the tolerance"
    thin = svo.voxelize(mesh, resolution, "thin", origin=origin, size=size)
    assert np.isin(ref.keys(thin.coords, resolution), ref.keys(cons.coords, resolution)).all()
    return cons, thin, want


coord = st.floats(-1.0, 1.0, allow_nan=False, width=32)
triangle_soup = st.lists(st.tuples(*[st.tuples(coord, coord, coord)] * 3), min_size=1, max_size=30)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tris=triangle_soup, resolution=st.integers(1, 64))
def test_random_triangles_match_the_reference(tris, resolution):
    v = np.asarray(tris, np.float32).reshape(-1, 3)
    if np.ptp(v, axis=0).max() < 1e-30:
        return  # zero or denormal extent: no float32 grid (tested in test_errors)
    mesh = svo.Mesh(v, np.arange(len(v)).reshape(-1, 3))
    check(mesh, resolution)


@settings(max_examples=25, deadline=None)
@given(
    grid=st.lists(st.integers(0, 16), min_size=9, max_size=9),
    resolution=st.integers(4, 33),
)
def test_vertices_on_voxel_corners_match_the_reference(grid, resolution):
    # Vertices exactly on voxel planes, edges and corners: the ties a float voxelizer gets wrong.
    v = (np.asarray(grid, np.float32).reshape(3, 3) / 16.0) * resolution
    mesh = svo.Mesh(v, [[0, 1, 2]])
    check(mesh, resolution, origin=(0, 0, 0), size=float(resolution))


@pytest.mark.parametrize("name,resolution", [("bunny/stanford-bunny.obj", 96), ("teapot/teapot.obj", 77)])
def test_shared_meshes_match_the_reference(name, resolution):
    cons, thin, want = check(svo.load_mesh(shared(name)), resolution, max_extra=0.01)
    assert len(cons) > 1000


def test_dragon_matches_the_reference(dragon):
    check(dragon, 128, max_extra=0.01)


def test_sponza_matches_the_reference():
    check(svo.load_mesh(shared("sponza-dabrovic/sponza.obj")), 100, max_extra=0.01)


def test_faces_lying_on_voxel_planes_reach_both_sides():
    # A cube whose faces lie exactly on voxel planes x, y, z = 2 and 6.
    import trimesh

    box = trimesh.creation.box(extents=(4, 4, 4))
    box.apply_translation((4, 4, 4))
    cons, thin, want = check(svo.Mesh(box.vertices, box.faces), 8, origin=(0, 0, 0), size=8.0)
    xs = set(cons.coords[:, 0].tolist())
    assert {1, 2, 5, 6} <= xs  # closed boxes on both sides of each face plane
    assert len(thin) > 0


@pytest.mark.parametrize("resolution", [3, 37, 100, 129])
def test_non_power_of_two_resolutions(bunny, resolution):
    cons, _, _ = check(bunny, resolution, max_extra=0.02)
    assert cons.coords.max() < resolution
    if resolution > 8:  # the default grid keeps about a voxel of margin
        assert cons.coords.min() == 1 and cons.coords.max() == resolution - 2


def test_geometry_touching_the_grid_border():
    # Triangles on the faces of the grid cube and past it: clipped, nothing outside, no misses.
    mesh = svo.Mesh(
        [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 1], [1, 0, 1], [-0.5, 0.5, 1.5]],
        [[0, 1, 2], [3, 4, 5]],
    )
    cons, _, want = check(mesh, 16, origin=(0, 0, 0), size=1.0)
    assert cons.coords.max() == 15 and cons.coords.min() == 0


def test_slivers_and_zero_area_triangles():
    v = np.array(
        [
            [0.1, 0.1, 0.1], [0.9, 0.8, 0.7], [0.5, 0.45, 0.4],  # collinear: a segment
            [0.3, 0.6, 0.2], [0.3, 0.6, 0.2], [0.3, 0.6, 0.2],  # a point
            [0.0, 0.0, 0.9], [1.0, 1.0, 0.9], [1.0, 1.0 + 1e-6, 0.9],  # a needle
            [0.2, 0.9, 0.1], [0.8, 0.9, 0.1], [0.2, 0.9, 0.1],  # two equal corners
        ],
        np.float32,
    )  # fmt: skip
    mesh = svo.Mesh(v, np.arange(12).reshape(-1, 3))
    cons, _, want = check(mesh, 32, origin=(0, 0, 0), size=1.0)
    assert len(want) > 60
    key = ref.keys(cons.coords, 32)
    assert (int(0.3 * 32) * 32 + int(0.6 * 32)) * 32 + int(0.2 * 32) in set(key.tolist())  # the point


def test_small_mesh_at_2048():
    import trimesh

    tet = trimesh.creation.icosphere(subdivisions=1, radius=0.012)
    tet.apply_translation((0.31, 0.47, 0.52))
    cons, thin, want = check(svo.Mesh(tet.vertices, tet.faces), 2048, origin=(0, 0, 0), size=1.0)
    assert len(want) > 3000


def test_chunked_fragment_lists_give_the_same_voxels(bunny):
    # A fragment list far smaller than the bunny's fragments: many chunks, same result.
    whole = svo.voxelize(bunny, 128)
    with svo.override_settings(fragment_limit=20000):
        split = svo.voxelize(bunny, 128)
    assert whole.fragments > 10 * 20000
    np.testing.assert_array_equal(whole.coords, split.coords)
    np.testing.assert_array_equal(whole.colors, split.colors)
    np.testing.assert_allclose(whole.normals, split.normals, atol=1e-6)
    np.testing.assert_array_equal(whole.coverage, split.coverage)


def test_triangles_too_large_for_one_list_are_split():
    mesh = svo.Mesh([[0.02, 0.03, 0.1], [0.97, 0.1, 0.5], [0.3, 0.95, 0.9]], [[0, 1, 2]])
    with svo.override_settings(fragment_limit=4096):
        cons, _, want = check(mesh, 200, origin=(0, 0, 0), size=1.0)
    assert len(want) > 4096


def test_small_mesh_at_4096():
    import trimesh

    ico = trimesh.creation.icosphere(subdivisions=2, radius=0.004)
    ico.apply_translation((0.61, 0.27, 0.83))
    cons, _, want = check(svo.Mesh(ico.vertices, ico.faces), 4096, origin=(0, 0, 0), size=1.0)
    assert len(want) > 3000 and cons.coords.max() > 3000


def test_fragments_beyond_one_binding_are_all_kept():
    # Sponza at 1100^3 emits more fragments than one 128 MiB storage binding holds (8.4 M): the
    # work is split into chunks. A different split must give exactly the same voxels.
    sponza = svo.load_mesh(shared("sponza-dabrovic/sponza.obj"))
    whole = svo.voxelize(sponza, 1100)
    assert whole.fragments > (128 << 20) // 16
    with svo.override_settings(fragment_limit=3000000):
        split = svo.voxelize(sponza, 1100)
    assert split.fragments == whole.fragments
    np.testing.assert_array_equal(whole.coords, split.coords)
    np.testing.assert_array_equal(whole.colors, split.colors)
    np.testing.assert_array_equal(whole.coverage, split.coverage)
