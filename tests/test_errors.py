"""Bad input raises a specific svo error with a message that says what to change."""

import numpy as np
import pytest

import svo

TRI = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)


@pytest.mark.parametrize(
    "vertices,faces,cls,words",
    [
        ([[0, 0, np.nan], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], svo.MeshError, "not finite"),
        ([[0, 0, np.inf], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], svo.MeshError, "not finite"),
        (TRI, [[0, 1, 3]], svo.MeshError, "indices"),
        (TRI, [[0, -1, 2]], svo.MeshError, "indices"),
        (TRI, np.zeros((0, 3), int), svo.MeshError, "no triangles"),
        (TRI, [[0, 1]], svo.MeshError, "shape"),
        (TRI[:, :2], [[0, 1, 2]], svo.MeshError, "shape"),
        (TRI, [[0.0, 1.0, 2.0]], svo.MeshError, "integer"),
    ],
)
def test_bad_meshes(vertices, faces, cls, words):
    with pytest.raises(cls, match=words) as e:
        svo.voxelize(svo.Mesh(vertices, faces), 8)
    assert isinstance(e.value, ValueError) and isinstance(e.value, svo.SvoError)


def test_zero_extent_mesh_needs_a_grid():
    mesh = svo.Mesh([[1, 1, 1]] * 3, [[0, 1, 2]])
    with pytest.raises(svo.MeshError, match="origin and size"):
        svo.voxelize(mesh, 8)
    v = svo.voxelize(mesh, 8, origin=(0, 0, 0), size=2.0)  # a point: one voxel, and its neighbours it touches
    assert len(v) == 8 and v.coords.min() == 3 and v.coords.max() == 4


def test_denormal_extent_is_refused_with_a_reason():
    # Hypothesis found it: a triangle 3e-45 across has a default grid no float32 can index.
    mesh = svo.Mesh([[0, 0, 0], [3e-45, 0, 0], [0, 3e-45, 0]], [[0, 1, 2]])
    for build in (lambda: svo.voxelize(mesh, 1), lambda: svo.build_octree(mesh, 1)):
        with pytest.raises(svo.ArgumentError, match="scale the mesh up"):
            build()


@pytest.mark.parametrize("resolution", [0, -1, 10**6, 2**40])
def test_resolution_out_of_range(resolution):
    with pytest.raises(svo.ArgumentError, match="resolution"):
        svo.voxelize(svo.Mesh(TRI, [[0, 1, 2]]), resolution)


@pytest.mark.parametrize("kwargs", [{"mode": "solid"}, {"size": -1.0}, {"size": float("nan")}, {"origin": (0, 0)}])
def test_bad_arguments(kwargs):
    with pytest.raises(svo.ArgumentError):
        svo.voxelize(svo.Mesh(TRI, [[0, 1, 2]]), 8, **kwargs)


def test_non_integer_resolution():
    with pytest.raises(svo.ArgumentError, match="integer"):
        svo.voxelize(svo.Mesh(TRI, [[0, 1, 2]]), 8.5)


def test_unreadable_files(tmp_path):
    with pytest.raises(svo.FileError) as e:
        svo.load_mesh(tmp_path / "missing.obj")
    assert isinstance(e.value, OSError)
    with pytest.raises(svo.FileError):
        svo.load_mesh(tmp_path)  # a directory
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"glTF\x02\x00\x00\x00garbage")
    with pytest.raises(svo.FormatError):
        svo.load_mesh(bad)
    junk = tmp_path / "junk.stl"
    junk.write_bytes(b"\x00\x01 not a mesh at all")
    with pytest.raises(svo.FormatError):
        svo.load_mesh(junk)


def test_unknown_output_type(tmp_path):
    v = svo.voxelize(svo.Mesh(TRI, [[0, 1, 2]]), 8)
    with pytest.raises(svo.ArgumentError, match="npz"):
        v.save(tmp_path / "out.xyz")


def test_colour_shape_is_checked():
    with pytest.raises(svo.MeshError, match="colors"):
        svo.Mesh(TRI, [[0, 1, 2]], np.zeros((2, 3), np.uint8))
