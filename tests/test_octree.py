"""The GPU octree against CPU constructions: structure, brick values, MIP-map, sampling, files."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import svo
from conftest import shared
from svo import reference as ref

FLAG = np.uint32(1 << 31)
# Brick texels are 8-bit: the reference rounds them the same way, and ties may round either way
# (half a unit, 0.5/255). sample() adds the hardware filter's fixed-point weights (at least 8
# fractional bits: 1/256 of the largest step between texels): 0.01 covers both with a margin.
TEXEL_TOL = 0.5 / 255 + 1e-6
SAMPLE_TOL = 0.01


def walk(words: np.ndarray, levels: int):
    """Per level l < L of a node pool: (coords, child tile) of each occupied node."""
    flat = words.reshape(-1)
    idx = np.array([0])
    coords = np.zeros((1, 3), np.int64)
    out = []
    for _ in range(levels):
        child = (flat[idx] & ~FLAG).astype(np.int64)
        out.append((coords, child))
        nidx, ncoords = [], []
        for o in range(8):
            m = child * 8 + o
            occ = (flat[m] & FLAG) != 0
            nidx.append(m[occ])
            ncoords.append(2 * coords[occ] + np.array([o & 1, (o >> 1) & 1, (o >> 2) & 1]))
        idx, coords = np.concatenate(nidx), np.concatenate(ncoords)
    return out


def world(octree, u):
    """World points (float32) of finest-voxel coordinates u, and u as the GPU computes it back
    (float32, the same operations), so that points on node faces fall on the same side."""
    pts = (octree.origin.astype(np.float64) + np.asarray(u, np.float64) * octree.voxel_size).astype(np.float32)
    inv_h = np.float32(octree.resolution) / np.float32(octree.size)
    return pts, ((pts - octree.origin) * inv_h).astype(np.float64)


def reference_sample(values, u, lod):
    levels = len(values) - 1
    d = levels - int(np.floor(lod))
    f = lod - np.floor(lod)
    r = ref.octree_sample(values, u, d)
    if f > 0:
        r = (1 - f) * r + f * ref.octree_sample(values, u, d - 1)
    return r


@pytest.fixture(scope="module")
def bunny6(bunny):
    octree = svo.build_octree(bunny, 6)
    voxels = svo.voxelize(bunny, 64)
    return octree, voxels, ref.octree_values(voxels.coords, voxels.colors, 6)


def test_leaves_equal_voxelize(bunny):
    for mode in ("conservative", "thin"):
        octree = svo.build_octree(bunny, 7, mode)
        voxels = svo.voxelize(bunny, 128, mode)
        np.testing.assert_array_equal(octree.leaf_coords(), voxels.coords)
        np.testing.assert_allclose(octree.origin, voxels.origin)
        assert octree.size == pytest.approx(voxels.size)


def test_levels_match_a_cpu_tree(bunny6):
    octree, voxels, _ = bunny6
    c = voxels.coords.astype(np.int64)
    for level in range(octree.levels + 1):
        want = np.unique(c >> (octree.levels - level), axis=0)
        np.testing.assert_array_equal(octree.level_coords(level), want)
        assert octree.level_nodes[level] == len(want)
    # Every interior node is occupied iff one of its children is (its children's parents).
    for level in range(octree.levels):
        parents = np.unique(octree.level_coords(level + 1).astype(np.int64) >> 1, axis=0)
        np.testing.assert_array_equal(octree.level_coords(level), parents)
    assert octree.brick_count == sum(octree.level_nodes[:-1])
    assert octree.node_count == sum(octree.level_nodes)
    bricks = octree.bricks()
    nodes = octree.nodes()
    assert len(nodes) == octree.brick_count + 1
    assert octree.memory_bytes == nodes.nbytes + bricks.nbytes
    assert np.prod(np.array(bricks.shape[:3]) // 3) >= len(nodes)


def brick_texels(bricks, t):
    rows, cols = bricks.shape[1] // 3, bricks.shape[2] // 3
    x, y, z = 3 * (t % cols), 3 * ((t // cols) % rows), 3 * (t // (cols * rows))
    # [z, y, x] -> [x, y, z]
    return bricks[z : z + 3, y : y + 3, x : x + 3].transpose(2, 1, 0, 3).astype(np.float64) / 255.0


def test_bricks_match_the_reference(bunny6):
    octree, _, values = bunny6
    bricks = octree.bricks()
    levels = octree.levels
    checked = 0
    for level, (coords, child) in enumerate(walk(octree.nodes(), levels)):
        lattice = ref.brick_lattice(values[level + 1])
        for c, t in zip(coords, child, strict=True):
            got = brick_texels(bricks, t)
            want = lattice[2 * c[0] : 2 * c[0] + 3, 2 * c[1] : 2 * c[1] + 3, 2 * c[2] : 2 * c[2] + 3]
            assert np.abs(got - want).max() <= TEXEL_TOL, f"brick of node {c} at level {level}"
            # The centre texel is the node's own MIP-mapped value (box filter of its children).
            assert np.abs(got[1, 1, 1] - values[level][tuple(c)]).max() <= TEXEL_TOL
            checked += 1
    assert checked == octree.brick_count


def test_sample_matches_trilinear_reference(bunny6):
    octree, voxels, values = bunny6
    rng = np.random.default_rng(7)
    near = voxels.coords[rng.integers(0, len(voxels), 3000)]
    u = np.concatenate(
        [
            near + rng.random((3000, 3)) * 3 - 1,  # around the surface
            near + rng.integers(0, 3, (3000, 3)) * 0.5,  # texel centres, node faces, edges, corners
            rng.random((500, 3)) * 70 - 3,  # anywhere, outside the grid included
        ]
    )
    pts, u = world(octree, u)
    for lod in (0.0, 1.0, 2.0, 0.5, 3.25, 5.0):
        got = octree.sample(pts, lod)
        want = reference_sample(values, u, lod)
        err = np.abs(got - want).max()
        assert err <= SAMPLE_TOL, f"lod {lod}: error {err}"
    assert (octree.sample(pts, 0.0)[:, 3] > 0).mean() > 0.5


def test_sampling_is_continuous_across_bricks(bunny6):
    octree, voxels, _ = bunny6
    # Points on faces of finest-level parent nodes (even coordinates), approached from both sides.
    rng = np.random.default_rng(3)
    c = voxels.coords[rng.integers(0, len(voxels), 2000)].astype(np.float64)
    axis = rng.integers(0, 3, 2000)
    face = c.copy()
    face[np.arange(2000), axis] = 2 * np.round(c[np.arange(2000), axis] / 2)
    face += (np.arange(3) != axis[:, None]) * rng.random((2000, 3))
    step = np.zeros((2000, 3))
    step[np.arange(2000), axis] = 1e-3
    below, _ = world(octree, face - step)
    above, _ = world(octree, face + step)
    a, b = octree.sample(below), octree.sample(above)
    both = (a[:, 3] > 0) & (b[:, 3] > 0)
    assert both.mean() > 0.5
    assert np.abs(a[both] - b[both]).max() <= SAMPLE_TOL


def test_sparse_growth(dragon):
    # A closed surface: each further level multiplies occupied nodes by about 4 (not 8).
    octree = svo.build_octree(dragon, 8)
    n = np.array(octree.level_nodes, np.float64)
    ratios = n[5:] / n[4:-1]
    assert ((ratios > 3.0) & (ratios < 5.0)).all(), ratios
    dense = 8**octree.levels * 4
    assert octree.memory_bytes < 0.25 * dense


coord = st.floats(-1.0, 1.0, allow_nan=False, width=32)
soup = st.lists(st.tuples(*[st.tuples(coord, coord, coord)] * 3), min_size=1, max_size=20)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tris=soup, levels=st.integers(1, 5), seed=st.integers(0, 2**16))
def test_random_soups_match_the_reference(tris, levels, seed):
    v = np.asarray(tris, np.float32).reshape(-1, 3)
    if np.ptp(v, axis=0).max() < 1e-30:
        return
    rng = np.random.default_rng(seed)
    colors = rng.integers(0, 256, (len(v), 4), dtype=np.uint8)
    mesh = svo.Mesh(v, np.arange(len(v)).reshape(-1, 3), colors)
    octree = svo.build_octree(mesh, levels)
    voxels = svo.voxelize(mesh, 1 << levels)
    np.testing.assert_array_equal(octree.leaf_coords(), voxels.coords)
    values = ref.octree_values(voxels.coords, voxels.colors, levels)
    u = voxels.coords[rng.integers(0, len(voxels), 200)] + rng.random((200, 3)) * 2 - 0.5
    pts, u = world(octree, u)
    for lod in (0.0, levels - 1.0, rng.random() * (levels - 1)):
        assert np.abs(octree.sample(pts, lod) - reference_sample(values, u, lod)).max() <= SAMPLE_TOL


def test_chunked_build_gives_the_same_octree(bunny, bunny6):
    octree, voxels, values = bunny6
    with svo.override_settings(fragment_limit=3000):
        split = svo.build_octree(bunny, 6)
    assert split.fragments > 10 * 3000
    assert split.level_nodes == octree.level_nodes
    for level in range(7):
        np.testing.assert_array_equal(split.level_coords(level), octree.level_coords(level))
    pts, _ = world(octree, voxels.coords + 0.37)
    np.testing.assert_allclose(split.sample(pts, 0.0), octree.sample(pts, 0.0), atol=1.5 / 255)


def test_rebuild_is_identical(bunny6, bunny, dragon):
    # Builds reuse the last build's pools (cleared): a larger build in between must not leak into
    # the next one, and releasing the pools changes nothing either.
    octree, voxels, _ = bunny6
    svo.build_octree(dragon, 7)
    again = svo.build_octree(bunny, 6)
    np.testing.assert_array_equal(svo.voxelize(bunny, 64).coords, voxels.coords)
    for level in range(7):
        np.testing.assert_array_equal(again.level_coords(level), octree.level_coords(level))
    svo.release_scratch()
    pts, _ = world(octree, voxels.coords + 0.5)
    np.testing.assert_array_equal(again.sample(pts, 0.0), octree.sample(pts, 0.0))
    assert again.memory_bytes == octree.memory_bytes


def test_save_and_load_round_trip(bunny6, tmp_path):
    octree, voxels, _ = bunny6
    path = octree.save(tmp_path / "bunny.svo")
    loaded = svo.load_octree(path)
    assert (loaded.levels, loaded.level_nodes, loaded.size) == (octree.levels, octree.level_nodes, octree.size)
    np.testing.assert_array_equal(loaded.origin, octree.origin)
    np.testing.assert_array_equal(loaded.nodes(), octree.nodes())
    np.testing.assert_array_equal(loaded.bricks(), octree.bricks())
    pts, _ = world(octree, voxels.coords + 0.25)
    np.testing.assert_array_equal(loaded.sample(pts, 1.5), octree.sample(pts, 1.5))


def test_damaged_files_raise_format_error(bunny6, tmp_path):
    octree, _, _ = bunny6
    data = octree.save(tmp_path / "good.svo").read_bytes()
    cases = {
        "truncated": data[: len(data) // 2],
        "header only": data[:20],
        "flipped": data[:100] + bytes([data[100] ^ 1]) + data[101:],
        "magic": b"NOTANSVO" + data[8:],
        "version": data[:8] + (99).to_bytes(4, "little") + data[12:],
        "empty": b"",
    }
    for name, bad in cases.items():
        p = tmp_path / f"{name}.svo"
        p.write_bytes(bad)
        with pytest.raises(svo.FormatError) as e:
            svo.load_octree(p)
        assert str(p) in str(e.value), name
    with pytest.raises(svo.FileError):
        svo.load_octree(tmp_path / "missing.svo")


def test_bad_arguments(bunny, bunny6):
    octree, _, _ = bunny6
    for levels in (0, -1, 16, 40):
        with pytest.raises(svo.ArgumentError, match="levels"):
            svo.build_octree(bunny, levels)
    for levels in (2.5, True, "8"):
        with pytest.raises(svo.ArgumentError, match="levels"):
            svo.build_octree(bunny, levels)
    with pytest.raises(svo.ArgumentError, match="mode"):
        svo.build_octree(bunny, 4, mode="dense")
    with pytest.raises(svo.ArgumentError, match="points"):
        octree.sample([[np.nan, 0, 0]])
    for lod in (-1.0, np.inf, np.nan):
        with pytest.raises(svo.ArgumentError, match="lod"):
            octree.sample([[0, 0, 0]], lod)
    for level in (-1, 7, 1.0):
        with pytest.raises(svo.ArgumentError, match="level"):
            octree.level_coords(level)
    assert octree.sample(np.zeros((0, 3))).shape == (0, 4)


def test_sponza_sparse_memory():
    # Memory grows with surface area: far under a dense RGBA8 grid, the ratio halving per level.
    sponza = svo.load_mesh(shared("sponza-dabrovic/sponza.obj"))
    ratios = []
    for levels in (7, 8):
        octree = svo.build_octree(sponza, levels)
        ratios.append(octree.memory_bytes / (8**levels * 4))
        np.testing.assert_array_equal(octree.leaf_coords(), svo.voxelize(sponza, 1 << levels).coords)
    assert ratios[1] < 0.65 * ratios[0], ratios


def test_node_pool_across_several_bindings(bunny6, tmp_path):
    # Pages of 2048 tiles: the bunny's 4236 tiles span three bindings; the tree, the bricks and the
    # voxels must not change (the pages let Sponza at 2048^3 exceed lavapipe's 128 MiB binding).
    import os
    import subprocess
    import sys

    octree, voxels, _ = bunny6
    path = tmp_path / "paged.svo"
    script = (
        "import sys, numpy as np, svo\n"
        "m = svo.load_mesh(sys.argv[1])\n"
        "o = svo.build_octree(m, 6)\n"
        "o.save(sys.argv[2])\n"
        "np.save(sys.argv[2] + '.npy', svo.voxelize(m, 64).coords)\n"
    )
    env = dict(os.environ, SVO_NODE_PAGE_TILES="2048")
    run = subprocess.run(
        [sys.executable, "-c", script, str(shared("bunny/stanford-bunny.obj")), str(path)],
        env=env,
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    assert octree.brick_count + 1 > 2 * 2048
    np.testing.assert_array_equal(np.load(str(path) + ".npy"), voxels.coords)
    paged = svo.load_octree(path)
    # Tile order follows the GPU's atomic allocation order, so compare the trees, not the pools.
    for level in range(7):
        np.testing.assert_array_equal(paged.level_coords(level), octree.level_coords(level))
    pts, _ = world(octree, np.concatenate([voxels.coords + 0.5, voxels.coords + 0.1]))
    for lod in (0.0, 1.5, 4.0):
        np.testing.assert_array_equal(paged.sample(pts, lod), octree.sample(pts, lod))


def test_octree_of_voxels_equals_octree_of_mesh(bunny6):
    octree, voxels, _ = bunny6
    from_voxels = svo.build_octree(voxels, 6)
    assert from_voxels.level_nodes == octree.level_nodes
    np.testing.assert_array_equal(from_voxels.leaf_coords(), voxels.coords)
    pts, _ = world(octree, np.concatenate([voxels.coords + 0.5, voxels.coords + 0.9]))
    for lod in (0.0, 2.5):
        np.testing.assert_array_equal(from_voxels.sample(pts, lod), octree.sample(pts, lod))


def test_octree_of_hand_made_voxels():
    coords = np.array([[0, 0, 0], [3, 1, 2], [3, 2, 2]], np.uint32)
    colors = np.array([[255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 255]], np.uint8)
    voxels = svo.Voxels(coords, colors, np.zeros((3, 3)), np.ones(3), 4, (0, 0, 0), 4.0, "conservative")
    octree = svo.build_octree(voxels, 2)
    assert octree.level_nodes == [1, 3, 3]
    values = ref.octree_values(coords, colors, 2)
    u = np.array([[0.5, 0.5, 0.5], [3.5, 1.5, 2.5], [3.5, 2.0, 2.5], [2.0, 2.0, 2.0]])
    np.testing.assert_allclose(octree.sample(u.astype(np.float32)), ref.octree_sample(values, u, 2), atol=SAMPLE_TOL)
    with pytest.raises(svo.ArgumentError, match="4\\^3"):
        svo.build_octree(voxels, 3)
    bad = svo.Voxels(coords + 4, colors, np.zeros((3, 3)), np.ones(3), 4, (0, 0, 0), 4.0, "conservative")
    with pytest.raises(svo.ArgumentError, match="outside"):
        svo.build_octree(bad, 2)
    with pytest.raises(svo.ArgumentError, match="origin"):
        svo.build_octree(voxels, 2, origin=(0, 0, 0))
    for size in (0.0, np.nan):
        flat = svo.Voxels(coords, colors, np.zeros((3, 3)), np.ones(3), 4, (0, 0, 0), size, "conservative")
        with pytest.raises(svo.ArgumentError, match="positive finite size"):
            svo.build_octree(flat, 2)


def test_a_pool_too_small_raises_out_of_memory():
    # Four pages of 64 tiles hold 256 tiles; the bunny at 6 levels needs 4236.
    import os
    import subprocess
    import sys

    script = (
        "import sys, svo\n"
        "try:\n"
        "    svo.build_octree(svo.load_mesh(sys.argv[1]), 6)\n"
        "except svo.OutOfMemoryError as e:\n"
        "    print(e); sys.exit(3)\n"
    )
    env = dict(os.environ, SVO_NODE_PAGE_TILES="64")
    run = subprocess.run(
        [sys.executable, "-c", script, str(shared("bunny/stanford-bunny.obj"))], env=env, capture_output=True, text=True
    )
    assert run.returncode == 3, run.stderr
    assert "node pool needs" in run.stdout and "lower the levels" in run.stdout


def test_sponza_at_2048_fits():
    # 11 levels: about 9.3 M tiles, more than one 128 MiB binding of lavapipe holds (4.19 M), so the
    # node pool spans several pages; memory stays a few percent of a dense RGBA8 grid.
    sponza = svo.load_mesh(shared("sponza-dabrovic/sponza.obj"))
    octree = svo.build_octree(sponza, 11)
    n = np.array(octree.level_nodes, np.float64)
    assert octree.resolution == 2048 and n[-1] > 2.5e7
    assert octree.brick_count + 1 > (128 << 20) // 32
    assert ((n[7:] / n[6:-1] > 3.0) & (n[7:] / n[6:-1] < 5.0)).all(), n
    assert octree.memory_bytes < 0.05 * 8**11 * 4
    # The finest level is occupied where the mesh is: every vertex lies in an occupied leaf.
    vertices = sponza.vertices[:: len(sponza.vertices) // 500]
    assert (octree.sample(vertices, 0.0)[:, 3] > 0).all()
    svo.release_scratch()


def test_bricks_in_several_ranges_and_progress(bunny6, bunny):
    # A staging buffer of one slab: the brick pass runs a range of slabs per submission (as for
    # Sponza at 2048^3), reporting progress after each; the texture must not change.
    octree, voxels, _ = bunny6
    seen = []
    with svo.override_settings(brick_staging_bytes=1):
        split = svo.build_octree(bunny, 6, progress=lambda stage, f: seen.append((stage, f)))
    bricks = [f for stage, f in seen if stage == "bricks"]
    slabs = octree.bricks().shape[0] // 3
    assert len(bricks) == slabs and bricks == sorted(bricks) and bricks[-1] == 1.0
    assert any(stage == "voxelize" for stage, _ in seen)
    pts, _ = world(octree, np.concatenate([voxels.coords + 0.5, voxels.coords + 0.05]))
    for lod in (0.0, 3.0):
        np.testing.assert_array_equal(split.sample(pts, lod), octree.sample(pts, lod))


def test_a_level_is_drawn_as_its_nodes_cubes(bunny):
    """Octree.render(level=k) ray-casts the occupied nodes of level k as cubes: every pixel that
    meets a voxel of level k + 1 meets a node of level k (its cube holds the finer voxels; measured:
    no pixel misses, 1 in 500 allowed for rays grazing a cube's edge), the
    coarse levels cover more, the leaves' level is the default render, and a level outside
    1..levels is refused."""
    octree = svo.build_octree(bunny, 6)
    cam = octree.default_camera()
    masks = [octree._h.render_voxels(64, 64, cam, k)[..., 3] > 0 for k in range(1, 7)]
    for coarse, fine in zip(masks, masks[1:]):
        assert (fine & ~coarse).mean() <= 0.002, (fine & ~coarse).sum()
    assert masks[2].sum() > 1.1 * masks[5].sum() > 0
    np.testing.assert_array_equal(octree.render(64, 64, cam, level=6), octree.render(64, 64, cam))
    assert np.abs(octree.render(64, 64, cam, level=4) - octree.render(64, 64, cam)).mean() > 0.01
    for bad in (0, 7, 2.5):
        with pytest.raises(svo.ArgumentError, match="level"):
            octree.render(8, 8, cam, level=bad)
