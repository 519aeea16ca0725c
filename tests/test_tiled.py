"""Tiled (out-of-core) octree builds against the in-core build: every node, value and brick texel,
across tile borders; partial loads; damaged files; the memory limit; the CLI."""

import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import svo
from conftest import shared

FLAG = np.uint32(1 << 31)
MASK = np.uint32(0x7FFFFFFF)
OFFSETS = np.array([(x, y, z) for z in range(3) for y in range(3) for x in range(3)])


def canonical(octree):
    """Per level, in breadth-first (Morton) order: node coordinates, and each interior node's 27
    brick texels (27, 4); at the leaves, their node words (normals). Independent of tile order."""
    flat = octree.nodes().reshape(-1)
    bricks = octree.bricks()
    cols, rows = bricks.shape[2] // 3, bricks.shape[1] // 3
    out = []
    if not flat[0] & FLAG:
        return out
    words = np.array([0], np.int64)
    coords = np.zeros((1, 3), np.int64)
    for level in range(octree.levels + 1):
        if level == octree.levels:
            out.append((coords, flat[words]))
            break
        tile = (flat[words] & MASK).astype(np.int64)
        base = 3 * np.stack([tile % cols, (tile // cols) % rows, tile // (cols * rows)], axis=1)
        texel = base[:, None, :] + OFFSETS[None]
        out.append((coords, bricks[texel[..., 2], texel[..., 1], texel[..., 0]]))
        cand = tile[:, None] * 8 + np.arange(8)
        occupied = (flat[cand] & FLAG) != 0
        octant = np.array([(o & 1, (o >> 1) & 1, (o >> 2) & 1) for o in range(8)])
        coords = (2 * coords[:, None, :] + octant[None])[occupied]
        words = cand[occupied]
    return out


def assert_same_tree(a, b, levels=None):
    ca, cb = canonical(a), canonical(b)
    levels = len(ca) if levels is None else levels
    assert len(cb) >= levels and len(ca) >= levels
    for level in range(levels):
        np.testing.assert_array_equal(ca[level][0], cb[level][0], err_msg=f"coordinates of level {level}")
        np.testing.assert_array_equal(ca[level][1], cb[level][1], err_msg=f"bricks / leaves of level {level}")


@pytest.fixture(scope="module")
def bunny8(bunny):
    return svo.build_octree(bunny, 8)


def test_tiled_equals_in_core(bunny, bunny8, tmp_path):
    info = svo.build_octree(bunny, 8, out=tmp_path / "b.svo", tile_levels=5)
    assert isinstance(info, svo.OctreeFile)
    assert info.level_nodes == bunny8.level_nodes and info.fragments == bunny8.fragments
    assert len(info.tiles) == bunny8.level_nodes[3] and info.tile_levels == 5
    loaded = svo.load_octree(info.path)
    assert loaded.level_nodes == bunny8.level_nodes
    np.testing.assert_array_equal(loaded.origin, bunny8.origin)
    assert loaded.size == bunny8.size
    assert_same_tree(loaded, bunny8)
    # Metadata without nodes.
    meta = svo.octree_info(info.path)
    assert (meta.levels, meta.level_nodes, meta.fragments) == (info.levels, info.level_nodes, info.fragments)
    np.testing.assert_array_equal(meta.tiles, info.tiles)
    assert meta.file_bytes == info.path.stat().st_size
    assert meta.memory_per_level[3] == bunny8.level_nodes[3] * 140
    # The tiles' box holds every leaf and is at most a tile wider than the leaves' box.
    lo, hi = meta.bounds
    leaves = bunny8.origin + bunny8.voxel_size * bunny8.leaf_coords().astype(np.float32)
    tile = bunny8.size / 8
    assert (lo <= leaves.min(axis=0)).all() and (hi >= leaves.max(axis=0) + bunny8.voxel_size).all()
    assert (leaves.min(axis=0) - lo < tile).all() and (hi - leaves.max(axis=0) < tile + 1e-6).all()


@pytest.mark.parametrize(
    "name", ["bunny/stanford-bunny.obj", "dragon/dragon-100k-watertight.obj", "sponza-dabrovic/sponza.obj"]
)
def test_1024_with_64_tiles(name, tmp_path):
    # 4^3 = 64 tiles of 256^3 (those the mesh reaches are written).
    mesh = svo.load_mesh(shared(name))
    ref = svo.build_octree(mesh, 10)
    info = svo.build_octree(mesh, 10, out=tmp_path / "m.svo", tile_levels=8)
    assert 1 < len(info.tiles) <= 64 and info.level_nodes == ref.level_nodes
    assert_same_tree(svo.load_octree(info.path), ref)


def test_odd_splits_and_chunked_tiles(dragon, tmp_path):
    ref = svo.build_octree(dragon, 7)
    for k in (3, 7):
        info = svo.build_octree(dragon, 7, out=tmp_path / f"d{k}.svo", tile_levels=k)
        assert_same_tree(svo.load_octree(info.path), ref)
    # A tile whose fragments need several lists.
    with svo.override_settings(fragment_limit=3000):
        info = svo.build_octree(dragon, 7, out=tmp_path / "chunked.svo", tile_levels=6)
    assert_same_tree(svo.load_octree(info.path), ref)
    same_k = svo.build_octree(dragon, 7, out=tmp_path / "again.svo", tile_levels=6)
    assert same_k.path.read_bytes() == info.path.read_bytes(), "chunking changed the file"


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    st.lists(
        st.lists(st.tuples(*[st.floats(-0.25, 1.25, width=32)] * 3), min_size=3, max_size=3), min_size=1, max_size=24
    ),
    st.integers(1, 4),
)
def test_soups_across_tile_borders(tmp_path, soup, k):
    # Triangles anywhere in (and beyond) a 32^3 grid on [0, 1]^3: many cross tile borders, some
    # span every tile, some lie outside; tiles of 2^k voxels.
    v = np.asarray(soup, np.float32).reshape(-1, 3)
    faces = np.arange(len(v), dtype=np.uint32).reshape(-1, 3)
    colors = np.random.default_rng(len(v)).integers(0, 256, (len(v), 4), dtype=np.uint8)
    mesh = svo.Mesh(v, faces, colors)
    grid = dict(origin=(0.0, 0.0, 0.0), size=1.0)
    try:
        ref = svo.build_octree(mesh, 5, **grid)
    except svo.MeshError:
        return
    info = svo.build_octree(mesh, 5, out=tmp_path / "s.svo", tile_levels=k, **grid)
    assert info.level_nodes == ref.level_nodes
    if ref.level_nodes[-1]:
        assert_same_tree(svo.load_octree(info.path), ref)


def test_empty_tiles_are_not_written(tmp_path):
    # A thin diagonal triangle: its bounding box reaches tiles it does not touch.
    mesh = svo.Mesh(np.array([[0, 0, 0], [1, 1, 0.02], [1, 1, 1]], np.float32), np.array([[0, 1, 2]], np.uint32))
    grid = dict(origin=(0.0, 0.0, 0.0), size=1.0)
    _, _, plan = svo._svo.tile_plan(mesh, 6, (0.0, 0.0, 0.0), 1.0, 3)
    info = svo.build_octree(mesh, 6, out=tmp_path / "t.svo", tile_levels=3, **grid)
    assert len(info.tiles) < len(plan)
    assert_same_tree(svo.load_octree(info.path), svo.build_octree(mesh, 6, **grid))


def test_max_levels_equals_the_coarse_levels(bunny, bunny8, tmp_path):
    path = svo.build_octree(bunny, 8, out=tmp_path / "b.svo", tile_levels=5).path
    # Tiles of 2^5 voxels: levels 0..2 lie above the tiles (MIP-mapped from their roots on load).
    for n in (1, 2, 3, 5, 7):
        coarse = svo.load_octree(path, max_levels=n)
        assert coarse.levels == n and coarse.level_nodes == bunny8.level_nodes[: n + 1]
        # Levels 0..n-1 carry the bricks of the full tree's; level n its nodes.
        assert_same_tree(coarse, bunny8, levels=n)
        np.testing.assert_array_equal(coarse.level_coords(n), bunny8.level_coords(n))
    for bad in (0, -1, 2.5, True):
        with pytest.raises(svo.ArgumentError, match="max_levels"):
            svo.load_octree(path, max_levels=bad)


def test_region_equals_the_nodes_inside(bunny, bunny8, tmp_path):
    info = svo.build_octree(bunny, 8, out=tmp_path / "b.svo", tile_levels=5)
    lo = bunny8.origin + 0.3 * bunny8.size
    hi = bunny8.origin + 0.55 * bunny8.size
    part = svo.load_octree(info.path, region=(lo, hi))
    assert part.level_nodes[-1] < bunny8.level_nodes[-1]
    full, mine = canonical(bunny8), canonical(part)
    for level in range(3, 9):
        scale = (1 << level) / bunny8.size
        a, b = np.floor((lo - bunny8.origin) * scale), np.floor((hi - bunny8.origin) * scale)
        fa = ((full[level][0] >= a) & (full[level][0] <= b)).all(axis=1)
        fb = ((mine[level][0] >= a) & (mine[level][0] <= b)).all(axis=1)
        assert fa.sum() > 0
        np.testing.assert_array_equal(full[level][0][fa], mine[level][0][fb])
        np.testing.assert_array_equal(full[level][1][fa], mine[level][1][fb])
    with pytest.raises(svo.ArgumentError, match="region"):
        svo.load_octree(info.path, region=(hi, lo))
    with pytest.raises(svo.ArgumentError, match="max_levels and region"):
        svo.load_octree(bunny8.save(tmp_path / "whole.svo"), region=(lo, hi))


def test_damaged_tiled_files_raise_format_error(bunny, tmp_path):
    path = svo.build_octree(bunny, 6, out=tmp_path / "b.svo", tile_levels=3).path
    data = path.read_bytes()
    rng = np.random.default_rng(1)
    cases = {f"cut {n}": data[:n] for n in (0, 10, 36, 48, len(data) // 2, len(data) - 1)}
    for i, at in enumerate(rng.integers(0, len(data), 24)):
        cases[f"flip {at}"] = data[:at] + bytes([data[at] ^ (1 << (i % 8))]) + data[at + 1 :]
    cases["version"] = data[:8] + (7).to_bytes(4, "little") + data[12:]
    cases["version 2"] = data[:8] + (2).to_bytes(4, "little") + data[12:]
    # A tile whose length overflows, with the checksum made to match: still a FormatError.
    import zlib

    at = int.from_bytes(data[-12:-4], "little")
    trailer = bytearray(data[at:-4])
    trailer[68 + 20 : 68 + 28] = (2**64 - 21).to_bytes(8, "little")
    crc = zlib.crc32(data[:36] + bytes(trailer)).to_bytes(4, "little")
    cases["overflowing tile"] = data[:at] + bytes(trailer) + crc
    for name, bad in cases.items():
        p = tmp_path / "bad.svo"
        p.write_bytes(bad)
        with pytest.raises(svo.FormatError) as e:
            svo.load_octree(p)
        assert str(p) in str(e.value), name
        assert name != "version 2" or "build the file again" in str(e.value)
    assert not list(tmp_path.glob("*.partial"))


def test_bad_tiled_arguments(bunny, tmp_path):
    out = tmp_path / "x.svo"
    for k in (0, 7, -1):
        with pytest.raises(svo.ArgumentError, match="tile_levels"):
            svo.build_octree(bunny, 6, out=out, tile_levels=k)
    with pytest.raises(svo.ArgumentError, match="not both"):
        svo.build_octree(bunny, 6, out=out, tile_levels=3, memory_limit="1GiB")
    with pytest.raises(svo.ArgumentError, match="out="):
        svo.build_octree(bunny, 6, tile_levels=3)
    for bad in ("lots", "-1GB", 0, True):
        with pytest.raises(svo.ArgumentError, match="memory_limit"):
            svo.build_octree(bunny, 6, out=out, memory_limit=bad)
    with pytest.raises(svo.FileError):
        svo.build_octree(bunny, 6, out=tmp_path / "no" / "such" / "dir.svo", tile_levels=3)
    scene = svo.Scene.cornell_box()
    for levels, k in ((-1, 3), (6, -2), (0, 3), (2**40, 3)):
        with pytest.raises(svo.ArgumentError, match="levels"):
            scene.build_octree(levels, out, tile_levels=k)
    svo.build_octree(bunny, 5, out=out, tile_levels=3)
    for bad in (2**32, 2**40):
        with pytest.raises(svo.ArgumentError, match="max_levels"):
            svo.load_octree(out, max_levels=bad)
    out.unlink()
    assert not out.exists() and not list(tmp_path.rglob("*.partial"))


def test_memory_limit_is_respected(tmp_path):
    # On lavapipe GPU memory is host memory: the process's resident memory (sampled every 2 ms,
    # above what it held before the build; the benchmark's own measurement) bounds both.
    from svo.bench.tiled import measure

    mesh = shared("dragon/dragon-100k-watertight.obj")
    whole = measure({"mesh": str(mesh), "levels": 10, "how": "in-core"})
    limit = 160 << 20
    assert "error" not in whole and whole["peak"] > 2 * limit, whole
    tiled = measure({"mesh": str(mesh), "levels": 10, "how": "tiled", "limit": limit, "out": str(tmp_path / "d.svo")})
    assert tiled["leaves"] == whole["leaves"] and tiled["k"] < 10
    assert tiled["peak"] <= limit, tiled
    with pytest.raises(svo.OutOfMemoryError, match="at least"):
        svo.build_octree(svo.load_mesh(mesh), 10, out=tmp_path / "x.svo", memory_limit="1MiB")


def test_cli_build(tmp_path, bunny8):
    env = dict(os.environ)
    out = tmp_path / "b.svo"
    run = subprocess.run(
        [sys.executable, "-m", "svo", "build", str(shared("bunny/stanford-bunny.obj")), "--levels", "8",
         "--tile-levels", "5", "-o", str(out)],
        capture_output=True, text=True, env=env,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "tiles of 2^5" in run.stderr
    assert_same_tree(svo.load_octree(out), bunny8)
    run = subprocess.run([sys.executable, "-m", "svo", "info", str(out)], capture_output=True, text=True, env=env)
    assert run.returncode == 0, run.stderr
    assert "256^3 (8 levels)" in run.stdout and f"level 8: {bunny8.level_nodes[8]} nodes" in run.stdout
    run = subprocess.run(
        [sys.executable, "-m", "svo", "build", str(shared("bunny/stanford-bunny.obj")), "--levels", "6",
         "--memory-limit", "1KiB", "-o", str(tmp_path / "small.svo")],
        capture_output=True, text=True, env=env,
    )  # fmt: skip
    assert run.returncode == 2 and "at least" in run.stderr and "Traceback" not in run.stderr


def test_renderer_over_a_tiled_file(tmp_path):
    # The Cornell box's octree built tile by tile, then rendered without voxelizing again: the
    # same frame as the renderer that builds its own (up to the trilinear filter's fixed-point
    # weights, which see each brick at another place in the pool).
    scene = svo.Scene.cornell_box()
    own = svo.Renderer(scene, levels=6)
    info = scene.build_octree(6, tmp_path / "box.svo", tile_levels=3)
    assert info.level_nodes == own._inner.octree_info["level_nodes"]
    loaded = svo.Renderer(scene, octree=info.path)
    assert loaded.levels == 6 and loaded.size == own._inner.octree_info["size"]
    a, b = own.render(64, 64), loaded.render(64, 64)
    assert np.abs(a - b).max() < 2e-3 and np.abs(a - b).mean() < 1e-4
    # Its grid is the file's: new levels are refused, and the renderer is as it was; the cones
    # may change.
    with pytest.raises(svo.ArgumentError, match="loaded octree keeps its grid"):
        loaded.set_options(levels=5)
    assert loaded.levels == 6
    np.testing.assert_array_equal(loaded.render(64, 64), b)
    loaded.set_options(cones=svo.ConeOptions(diffuse_cones=6))
    assert loaded.octree["levels"] == 6 and np.abs(loaded.render(64, 64) - b).max() > 1e-3
    with pytest.raises(svo.ArgumentError, match="one of them"):
        scene.build_octree(6, tmp_path / "x.svo")
    moving = svo.Scene.cornell_box()
    moving.add_mesh(svo.Mesh(np.eye(3, dtype=np.float32), [[0, 1, 2]]), dynamic=True, name="tri")
    with pytest.raises(svo.ArgumentError, match="dynamic parts"):
        svo.Renderer(moving, octree=info.path)


def decode_normals(words):
    """The unit normals of octahedral node words (common/octree.wgsl's decode; 0: none)."""
    w = np.asarray(words, np.uint32) & MASK
    q = np.stack([w & 0x7FFF, (w >> 15) & 0x7FFF], axis=1).astype(np.float64)
    p = (q - 1.0) / 32766.0 * 2.0 - 1.0
    n = np.column_stack([p, 1.0 - np.abs(p).sum(axis=1)])
    back = n[:, 2] < 0
    n[back, :2] = (1.0 - np.abs(n[back][:, [1, 0]])) * np.where(n[back, :2] >= 0, 1.0, -1.0)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where((w & 0x7FFF)[:, None] == 0, 0.0, n / np.maximum(length, 1e-300))


def test_decode_normals_inverts_the_encoding():
    # Words written by the GPU for known directions: the six axes' octahedral points.
    def word(px, py):
        qx, qy = (round((np.clip(v, -1, 1) * 0.5 + 0.5) * 32766) + 1 for v in (px, py))
        return qx | (qy << 15)

    got = decode_normals([word(1, 0), word(0, 1), word(0, 0), word(-1, 0), 0])
    np.testing.assert_allclose(got, [[1, 0, 0], [0, 1, 0], [0, 0, 1], [-1, 0, 0], [0, 0, 0]], atol=1e-9)
    # The lower hemisphere folds over the diagonals: (0.5, 0.5) there is (0, 0, -1)'s corner.
    np.testing.assert_allclose(decode_normals([word(1, 1)]), [[0, 0, -1]], atol=1e-4)


def test_coarse_loads_carry_the_normalised_sum_of_their_childrens_normals(bunny, tmp_path):
    """A load to fewer levels gives its finest nodes the file's interior normals: the normalised
    sum of their children's unit normals, level by level from the leaves (computed on the GPU
    in each tile's build, and above the tiles at the load), against that sum in double
    precision from the whole load's leaves."""
    path = svo.build_octree(bunny, 7, out=tmp_path / "b.svo", tile_levels=3).path  # tiles from level 4
    coords, words = canonical(svo.load_octree(path))[-1]
    normals = decode_normals(words)
    assert (np.linalg.norm(normals, axis=1) > 0.5).mean() > 0.9
    for depth in range(6, 1, -1):
        parents, inverse = np.unique(coords >> 1, axis=0, return_inverse=True)
        sums = np.zeros((len(parents), 3))
        np.add.at(sums, inverse.reshape(-1), normals)
        length = np.linalg.norm(sums, axis=1, keepdims=True)
        coords, normals = parents, np.where(length > 1e-9, sums / np.maximum(length, 1e-300), 0.0)
        got_coords, got_words = canonical(svo.load_octree(path, max_levels=depth))[-1]
        order = np.lexsort(got_coords.T[::-1])
        np.testing.assert_array_equal(got_coords[order], coords)  # np.unique sorts by x, then y, z
        got = decode_normals(got_words[order])
        clear = length[:, 0] > 1e-2  # not a sum that (nearly) cancels
        cos = (got[clear] * normals[clear]).sum(axis=1)
        assert clear.mean() > 0.9 and cos.min() > np.cos(2e-3), (depth, cos.min())


def box_frames(tmp_path, levels, tile_levels, depths, env=None):
    """Frames of the Cornell box over its tiled file loaded to `depths` levels, rendered in a
    subprocess (where `env` patches the shaders that write the file)."""
    code = (
        "import sys, numpy as np, svo\n"
        "scene = svo.Scene.cornell_box()\n"
        f"f = scene.build_octree({levels}, sys.argv[1] + '/box.svo', tile_levels={tile_levels})\n"
        f"frames = [svo.Renderer(scene, octree=f.path, max_levels=d).render(96, 72) for d in {list(depths)}]\n"
        "np.save(sys.argv[1] + '/frames.npy', np.stack(frames))\n"
    )
    out = tmp_path / f"k{tile_levels}{'-patched' if env else ''}"
    out.mkdir()
    done = subprocess.run(
        [sys.executable, "-c", code, str(out)],
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, **(env or {})},
    )
    assert done.returncode == 0, done.stderr
    return np.load(out / "frames.npy")


def test_a_renderer_at_fewer_levels_of_a_tiled_file(tmp_path):
    """The renderer over a tiled file loaded to 4 or 5 of its 7 levels: near the renderer that
    voxelizes the scene at that depth itself (HDR-FLIP; the coarse nodes are the fine voxels'
    ancestors, a few more than a coarse voxelization marks, and their colours and normals are
    the fine ones' means), the same from either tiling (nodes cut inside the tiles, or MIP-mapped
    above them at the load), and nearer than with the file's interior normals left out."""
    from svo.mitsuba_ref import compare

    scene = svo.Scene.cornell_box()
    own = {d: svo.Renderer(scene, levels=d).render(96, 72) for d in (4, 5)}
    inside = box_frames(tmp_path, 7, 4, (4, 5))  # tiles from level 3
    above = box_frames(tmp_path, 7, 2, (4,))  # tiles from level 5: level 4 is MIP-mapped at the load
    flips = [compare(inside[i], own[d])["flip"] for i, d in enumerate((4, 5))]
    assert flips[0] < 0.12 and flips[1] < 0.06, flips
    assert np.abs(above[0] - inside[0]).max() < 2e-3
    patch = tmp_path / "no-normals.patch"
    patch.write_text("    normal_word[t] = encode_normal(sum);\n----\n    normal_word[t] = 0u;")
    blind = box_frames(tmp_path, 7, 4, (5,), env={"SVO_SHADER_PATCH": str(patch)})
    assert compare(blind[0], own[5])["flip"] > 1.5 * flips[1]
    with pytest.raises(svo.ArgumentError, match="max_levels"):
        svo.Renderer(scene, max_levels=4)
    with pytest.raises(svo.ArgumentError, match="max_levels"):
        svo.Renderer(scene, octree=tmp_path / "k4" / "box.svo", max_levels=0)
