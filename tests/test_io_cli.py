"""Mesh loading, output files and the command line."""

import subprocess
import sys

import numpy as np
import pytest

import svo
from conftest import shared
from svo import io


def test_load_formats(tmp_path, bunny):
    assert len(bunny) == 69451 and bunny.colors is None
    box = svo.load_mesh(shared("gltf/Box/Box.glb"))
    assert len(box) == 12 and box.colors is not None
    helmet = svo.load_mesh(shared("gltf/DamagedHelmet/DamagedHelmet.glb"))
    assert len(helmet) == 15452
    # The base-colour texture is the mesh's, read per voxel fragment at its UVs.
    assert len(helmet.textures) == 1 and helmet.textures[0].image.shape == (2048, 2048, 4)
    assert helmet.uvs is not None and (helmet.texture_index == 0).all()
    import trimesh

    tm = trimesh.Trimesh(bunny.vertices, bunny.faces, process=False)
    for suffix in (".ply", ".stl", ".off"):
        tm.export(tmp_path / f"b{suffix}")
        m = svo.load_mesh(tmp_path / f"b{suffix}")
        assert len(m) == len(bunny)
        np.testing.assert_allclose(m.bounds, bunny.bounds, atol=1e-6)


def test_obj_with_negative_indices_and_materials():
    # McGuire's Cornell box: relative (negative) face indices, quads, 8 objects, an MTL file
    # (trimesh 5.2 misreads both boxes; see ../shared/data/SOURCES.md).
    box = svo.load_mesh(shared("cornell-box/CornellBox-Original.obj"))
    assert len(box) == 36 and len(box.vertices) == 72
    np.testing.assert_allclose(box.bounds, [[-1.02, 0.0, -1.04], [1.0, 1.99, 0.99]])
    # Kd of the walls, linear: red 0.63 0.065 0.05 on the left (x = -1), green 0.14 0.45 0.091.
    left = box.colors[box.vertices[:, 0] < -0.98]
    right = box.colors[box.vertices[:, 0] > 0.98]
    assert (np.abs(left[:, :3].astype(int) - np.round(np.array([0.63, 0.065, 0.05]) * 255)).max(axis=1) <= 1).any()
    assert (np.abs(right[:, :3].astype(int) - np.round(np.array([0.14, 0.45, 0.091]) * 255)).max(axis=1) <= 1).any()
    original = svo.load_mesh(shared("cornell-box/cornell_box.obj"))
    np.testing.assert_allclose(original.bounds, [[0, 0, 0], [556, 548.8, 559.2]], atol=1e-4)


def test_obj_texture_and_missing_mtl(tmp_path):
    from PIL import Image

    # A 2x1 texture: left texel sRGB 255 (linear 1.0), right texel sRGB 188 (linear ~0.5).
    Image.fromarray(np.array([[[255, 255, 255], [188, 188, 188]]], np.uint8)).save(tmp_path / "t.png")
    (tmp_path / "m.mtl").write_text("newmtl half\nKd 0.5 1.0 1.0\nmap_Kd t.png\n")
    obj = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0.25 0.5\nvt 0.75 0.5\nvt 0.25 0.5\nusemtl half\nf 1/1 2/2 3/3\n"
    (tmp_path / "tri.obj").write_text(obj)
    m = svo.load_mesh(tmp_path / "tri.obj")
    # Kd is the vertex colour; map_Kd the mesh's texture, at the UVs with OBJ's v flipped.
    assert (m.colors[:, :3] == (128, 255, 255)).all()
    np.testing.assert_array_equal(m.textures[0].image[0, :, 0], [255, 188])
    np.testing.assert_allclose(m.uvs, [[0.25, 0.5], [0.75, 0.5], [0.25, 0.5]])
    # Voxelized, the texture colours each voxel where it lies: near (0, 0) texel 1.0, near
    # (1, 0) texel ~0.5 (nearest here: the UVs sit on the texels' centres).
    vox = svo.voxelize(m, 8)
    xy = vox.coords[:, :2].astype(int)
    near = vox.colors[np.argmin(xy[:, 0] + xy[:, 1])][:3]
    far = vox.colors[np.argmax(xy[:, 0] - xy[:, 1])][:3]
    assert tuple(near) == (128, 255, 255) and np.abs(far.astype(int) - (64, 128, 128)).max() <= 2
    (tmp_path / "bare.obj").write_text("mtllib missing.mtl\nusemtl x\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    assert len(svo.load_mesh(tmp_path / "bare.obj")) == 1
    for name, text in (("index.obj", "v 0 0 0\nf 1 2 7\n"), ("garbage.obj", "v 0 0 0\nf a b c\n")):
        (tmp_path / name).write_text(text)
        with pytest.raises(svo.FormatError, match=name):
            svo.load_mesh(tmp_path / name)


def test_trimesh_and_paths_are_accepted(tmp_path):
    import trimesh

    box = trimesh.creation.box()
    a = svo.voxelize(box, 16)
    box.export(tmp_path / "box.obj")
    b = svo.voxelize(str(tmp_path / "box.obj"), 16)
    np.testing.assert_array_equal(a.coords, b.coords)


@pytest.fixture(scope="module")
def voxels():
    return svo.voxelize(svo.demo_scene(), 48)


def test_npz_round_trip(tmp_path, voxels):
    voxels.save(tmp_path / "v.npz")
    z = np.load(tmp_path / "v.npz")
    np.testing.assert_array_equal(z["coords"], voxels.coords)
    np.testing.assert_array_equal(z["colors"], voxels.colors)
    assert int(z["resolution"]) == 48 and np.isclose(float(z["voxel_size"]), voxels.voxel_size)


def test_ply_has_a_point_per_voxel(tmp_path, voxels):
    import trimesh

    voxels.save(tmp_path / "v.ply")
    pc = trimesh.load(tmp_path / "v.ply")
    assert len(pc.vertices) == len(voxels)
    np.testing.assert_allclose(pc.vertices, voxels.centers(), atol=1e-5)


def test_binvox_round_trip(tmp_path, voxels):
    voxels.save(tmp_path / "v.binvox")
    r, coords = io.read_binvox_indices(tmp_path / "v.binvox")
    assert r == 48
    got = set(map(tuple, coords.tolist()))
    assert got == set(map(tuple, voxels.coords.tolist()))


def test_png_picture(tmp_path, voxels):
    voxels.save(tmp_path / "v.png")
    data = (tmp_path / "v.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    from svo.preview import render_voxels

    img = render_voxels(voxels, 320, 240)
    assert img.shape == (240, 320, 3)
    # The picture shows the scene's colours: red sphere, gold torus, blue box.
    px = img.reshape(-1, 3).astype(int)
    assert (px[:, 0] > px[:, 2] + 60).sum() > 200 and (px[:, 2] > px[:, 0] + 60).sum() > 200


def run(*args):
    return subprocess.run([sys.executable, "-m", "svo", *args], capture_output=True, text=True, timeout=600)


def test_cli_info_and_help():
    out = run("info")
    assert out.returncode == 0 and "backend" in out.stdout
    out = run("voxelize", "--help")
    assert out.returncode == 0 and "--resolution" in out.stdout and "conservative" in out.stdout


def test_cli_voxelize(tmp_path):
    out = run("voxelize", str(shared("teapot/teapot.obj")), "-r", "64", "-m", "thin", "-o", str(tmp_path / "t.npz"))
    assert out.returncode == 0, out.stderr
    z = np.load(tmp_path / "t.npz")
    assert len(z["coords"]) > 1000 and "done" in out.stderr
    out = run("voxelize", "-r", "32", "-o", str(tmp_path / "demo.png"))
    assert out.returncode == 0 and (tmp_path / "demo.png").stat().st_size > 1000


def test_cli_reports_errors_without_a_traceback(tmp_path):
    out = run("voxelize", str(tmp_path / "none.obj"), "-o", str(tmp_path / "x.npz"))
    assert out.returncode == 2 and "svo: error:" in out.stderr and "Traceback" not in out.stderr
    out = run("voxelize", "-r", "0", "-o", str(tmp_path / "x.npz"))
    assert out.returncode == 2 and "resolution" in out.stderr


@pytest.mark.parametrize(
    "what,extra,columns",
    [
        ("voxelize", ["--resolutions", "32", "--modes", "conservative"], ["svo wall ms", "flag ms", "missed"]),
        ("octree", ["--levels", "5"], ["fragment_list ms", "mipmap ms", "% of dense RGBA8"]),
    ],
)
def test_bench_runs_and_prints_its_table(what, extra, columns, tmp_path):
    from conftest import DATA

    md = tmp_path / "table.md"
    cmd = [sys.executable, "-m", "svo", "bench", what, "--data", str(DATA), "--meshes", "bunny", "--repeats", "1"]
    run = subprocess.run([*cmd, *extra, "--no-peers", "--markdown", str(md)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    table = md.read_text()
    for column in columns:
        assert column in table
    assert table.startswith("Adapter:") and "| bunny |" in table
