"""Every export read back by a reader that is not svo's: .binvox and .ply by trimesh, .ply also by
a plain parse of its header and records, .npz by numpy and .png by Pillow."""

import numpy as np
import pytest

import svo
from conftest import quad_mesh


@pytest.fixture(scope="module")
def voxels():
    # The demo scene: colours, several normal directions and an origin whose float32 values
    # (numpy scalars) have no short decimal form.
    v = svo.voxelize(svo.demo_scene(), 24)
    assert len(v) > 500 and v.origin.dtype == np.float32
    return v


QUAD = [[0.3, -1.2, 2.0], [1.7, -0.9, 2.4], [1.6, 0.4, 3.1], [0.2, 0.1, 2.7]]  # a parallelogram


@pytest.fixture(scope="module")
def tilted():
    # A single tilted, coloured quad off the origin: one normal, one colour, a thin layer.
    v = svo.voxelize(quad_mesh(QUAD, (200, 40, 90, 255)), 16)
    assert len(v) > 20
    return v


def test_binvox_reads_back_in_trimesh(tmp_path, voxels, tilted):
    import trimesh
    from trimesh.exchange import binvox

    for name, v in (("scene", voxels), ("quad", tilted)):
        path = tmp_path / f"{name}.binvox"
        v.save(path)
        r = v.resolution
        with open(path, "rb") as f:
            parsed = binvox.parse_binvox(f)
        assert tuple(parsed.shape) == (r, r, r)
        # The header's floats are the float32 origin and the grid's edge, exactly.
        assert np.array_equal(np.asarray(parsed.translate, np.float64), v.origin.astype(np.float64))
        assert parsed.scale == v.size
        with open(path, "rb") as f:
            grid = binvox.load_binvox(f)
        loaded = trimesh.load(path)
        for g in (grid, loaded):
            assert isinstance(g, trimesh.voxel.VoxelGrid)
            occupied = np.argwhere(np.asarray(g.matrix))  # binvox's x, z, y order undone: (x, y, z)
            assert g.matrix.shape == (r, r, r)
            np.testing.assert_array_equal(occupied, np.asarray(sorted(v.coords.tolist())))


PLY_HEADER = [
    "ply",
    "format binary_little_endian 1.0",
    None,  # the comment, checked below
    None,  # element vertex K
    "property float x",
    "property float y",
    "property float z",
    "property float nx",
    "property float ny",
    "property float nz",
    "property uchar red",
    "property uchar green",
    "property uchar blue",
    "property uchar alpha",
    "end_header",
]


def parse_ply(path):
    """(header lines, records) of a binary little-endian PLY of one vertex element."""
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    lines = data[:end].decode("ascii").splitlines()
    types = {"float": "<f4", "uchar": "u1"}
    props = [line.split() for line in lines if line.startswith("property")]
    dtype = np.dtype([(name, types[kind]) for _, kind, name in props])
    count = int([line for line in lines if line.startswith("element vertex")][0].split()[2])
    assert len(data) - end == count * dtype.itemsize, "records do not fill the file exactly"
    return lines, np.frombuffer(data[end:], dtype)


def test_ply_reads_back_in_a_plain_parse_and_in_trimesh(tmp_path, voxels, tilted):
    import trimesh

    for name, v in (("scene", voxels), ("quad", tilted)):
        path = tmp_path / f"{name}.ply"
        v.save(path)
        lines, rec = parse_ply(path)
        assert len(lines) == len(PLY_HEADER)
        for line, want in zip(lines, PLY_HEADER):
            if want is not None:
                assert line == want
        comment = lines[2].split()
        assert comment[:5] == ["comment", "svo", "voxels", "resolution", str(v.resolution)]
        assert comment[5] == "voxel_size" and float(comment[6]) == v.voxel_size
        assert lines[3] == f"element vertex {len(v)}"
        centers = v.centers().astype(np.float32)
        np.testing.assert_array_equal(np.stack([rec["x"], rec["y"], rec["z"]], axis=1), centers)
        np.testing.assert_array_equal(np.stack([rec["nx"], rec["ny"], rec["nz"]], axis=1), v.normals)
        np.testing.assert_array_equal(np.stack([rec[c] for c in ("red", "green", "blue", "alpha")], axis=1), v.colors)

        pc = trimesh.load(path)
        assert isinstance(pc, trimesh.PointCloud)
        np.testing.assert_array_equal(np.asarray(pc.vertices, np.float32), centers)
        np.testing.assert_array_equal(np.asarray(pc.colors), v.colors)
    # The quad's voxels all carry its colour and its one face normal.
    assert (tilted.colors == [200, 40, 90, 255]).all()
    a, b, c = np.array(QUAD[:3])
    n = np.cross(b - a, c - a)
    np.testing.assert_allclose(tilted.normals, np.broadcast_to(n / np.linalg.norm(n), tilted.normals.shape), atol=1e-3)


def test_npz_reads_back_in_numpy(tmp_path, voxels):
    voxels.save(tmp_path / "v.npz")
    with np.load(tmp_path / "v.npz", allow_pickle=False) as z:
        arrays = ("coords", "colors", "normals", "coverage", "origin")
        assert sorted(z.files) == sorted([*arrays, "resolution", "voxel_size"])
        for key in arrays:
            want = getattr(voxels, key)
            assert z[key].dtype == want.dtype and z[key].shape == want.shape, key
            np.testing.assert_array_equal(z[key], want, err_msg=key)
        assert z["resolution"].shape == () and int(z["resolution"]) == voxels.resolution
        assert z["voxel_size"].dtype == np.float64 and float(z["voxel_size"]) == voxels.voxel_size


def test_png_reads_back_in_pillow(tmp_path, voxels):
    from PIL import Image

    from svo.preview import render_voxels

    voxels.save(tmp_path / "v.png")
    with Image.open(tmp_path / "v.png") as im:
        assert im.format == "PNG" and im.mode == "RGB" and im.size == (960, 720)
        px = np.asarray(im)
    # The picture is the preview, pixel for pixel, and shows something: the scene's colours
    # over the background gradient.
    np.testing.assert_array_equal(px, render_voxels(voxels))
    flat = px.reshape(-1, 3).astype(int)
    assert len(np.unique(flat, axis=0)) > 100
    assert (flat[:, 0] > flat[:, 2] + 60).sum() > 200 and (flat[:, 2] > flat[:, 0] + 60).sum() > 200
