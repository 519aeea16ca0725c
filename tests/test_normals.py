"""Shading normals: a mesh's per-vertex normals (svo.Mesh(normals=...), glTF's NORMAL) are
interpolated across its triangles in the G-buffer, turned with their part, and a mesh without
them is shaded flat, against the exact normals of a sphere."""

import base64
import json

import numpy as np
import pytest
import trimesh
from test_environment import view_rays

import svo

CAMERA = svo.Camera((0.0, 0.3, 3.0), (0.0, 0.0, 0.0), fov=35)


def sphere(normals: bool, subdivisions=2) -> svo.Mesh:
    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    v = np.asarray(s.vertices, np.float32)
    return svo.Mesh(v, np.asarray(s.faces), normals=v / np.linalg.norm(v, axis=1, keepdims=True) if normals else None)


def normal_error_degrees(mesh: svo.Mesh, transform=None) -> np.ndarray:
    """The angle between each sphere pixel's G-buffer normal and the exact sphere normal where
    the pixel's ray meets the unit sphere (the mesh's inscribed error aside)."""
    scene = svo.Scene().add_mesh(mesh, transform, svo.Material.diffuse((0.7,) * 3))
    scene.add_light(svo.Light("directional", 2.0, direction=(0.0, -1.0, -1.0)))
    scene.camera = CAMERA
    n = svo.Renderer(scene, levels=5).render(64, 64, output="normal")
    d = view_rays(CAMERA, 64, 64)
    eye = np.asarray(CAMERA.eye)
    b = d @ eye
    disc = b**2 - (eye @ eye - 1.0)
    # Pixels well inside the silhouette, where the mesh and the sphere agree on what is hit.
    hit = (disc > 0.15) & (np.linalg.norm(n, axis=-1) > 0.5)
    exact = eye + (-b - np.sqrt(np.maximum(disc, 0.0)))[..., None] * d
    cos = np.clip((n[hit] * exact[hit]).sum(-1), -1.0, 1.0)
    return np.degrees(np.arccos(cos))


def test_normals_are_interpolated():
    flat, smooth = normal_error_degrees(sphere(False)), normal_error_degrees(sphere(True))
    assert len(smooth) > 500
    # Faceted: up to the facets' half-angle (about 10 degrees at 320 faces); smooth: a few.
    assert flat.mean() > 3.0 and smooth.mean() < 0.4 * flat.mean(), (flat.mean(), smooth.mean())
    assert np.percentile(smooth, 95) < 3.0


def test_normals_turn_with_their_part():
    """A part scaled unevenly and rotated: its normals turn by the inverse transpose, as the
    sphere it becomes (an ellipsoid's normals are not the scaled ones)."""
    t = np.diag([1.0, 0.5, 1.0, 1.0])
    mesh = sphere(True, 3)
    scene = svo.Scene().add_mesh(mesh, t, svo.Material.diffuse((0.7,) * 3), dynamic=True, name="s")
    scene.camera = CAMERA
    renderer = svo.Renderer(scene, levels=5, origin=(-1.2, -1.2, -1.2), size=2.4)
    n = renderer.render(48, 48, output="normal")
    # The ellipsoid's exact normal at each vertex is (x, 4y, z) normalised for x^2 + 4y^2 + z^2 = 1.
    placed = np.asarray(renderer.scene.parts[0].world_vertices(), np.float64)
    exact = placed * [1.0, 4.0, 1.0]
    exact /= np.linalg.norm(exact, axis=1, keepdims=True)
    hit = np.linalg.norm(n, axis=-1) > 0.5
    assert hit.mean() > 0.2
    # Each pixel's normal is near the exact normal of some vertex of the ellipsoid.
    best = (n[hit].reshape(-1, 3) @ exact.T).max(axis=1)
    assert np.percentile(best, 5) > np.cos(np.radians(6.0)), np.percentile(best, 5)
    # Moving it: the same frame as a new renderer of the part placed there.
    r = np.eye(4)
    r[:3, :3] = trimesh.transformations.rotation_matrix(0.7, [0, 0, 1])[:3, :3]
    renderer.set_transform("s", r @ t)
    moved = renderer.render(48, 48, output="normal")
    fresh_scene = svo.Scene().add_mesh(mesh, r @ t, svo.Material.diffuse((0.7,) * 3), dynamic=True, name="s")
    fresh_scene.camera = CAMERA
    fresh = svo.Renderer(fresh_scene, levels=5, origin=(-1.2, -1.2, -1.2), size=2.4).render(48, 48, output="normal")
    np.testing.assert_allclose(moved, fresh, atol=1e-5)
    assert np.abs(moved - n).max() > 0.5


def write_gltf_with_normals(path, mesh: svo.Mesh, node: dict):
    v, f, n = mesh.vertices, mesh.faces.astype(np.uint32), mesh.normals.astype(np.float32)
    blob = v.tobytes() + n.tobytes() + f.tobytes()
    doc = {
        "asset": {"version": "2.0"},
        "buffers": [
            {"byteLength": len(blob), "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}
        ],
        "bufferViews": [
            {"buffer": 0, "byteLength": v.nbytes},
            {"buffer": 0, "byteOffset": v.nbytes, "byteLength": n.nbytes},
            {"buffer": 0, "byteOffset": v.nbytes + n.nbytes, "byteLength": f.nbytes},
        ],
        "accessors": [
            {
                "bufferView": 0,
                "componentType": 5126,
                "count": len(v),
                "type": "VEC3",
                "min": v.min(0).tolist(),
                "max": v.max(0).tolist(),
            },
            {"bufferView": 1, "componentType": 5126, "count": len(v), "type": "VEC3"},
            {"bufferView": 2, "componentType": 5125, "count": f.size, "type": "SCALAR"},
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2}]}],
        "nodes": [dict(node, mesh=0)],
        "scenes": [{"nodes": [0]}],
        "scene": 0,
    }
    path.write_text(json.dumps(doc))
    return path


def test_gltf_normals_are_read_and_turned_by_their_node(tmp_path):
    mesh = sphere(True, 1)
    node = {"scale": [2.0, 1.0, 1.0], "rotation": [0.0, 0.0, np.sin(0.3), np.cos(0.3)]}
    scene = svo.load_scene(write_gltf_with_normals(tmp_path / "s.gltf", mesh, node))
    part = scene.parts[0]
    # A static part is placed in the file's world space: the node's matrix is baked in.
    np.testing.assert_array_equal(part.transform, np.eye(4))
    q = trimesh.transformations.quaternion_matrix([np.cos(0.3), 0.0, 0.0, np.sin(0.3)])[:3, :3]
    expected = mesh.normals.astype(np.float64) @ np.linalg.inv(q @ np.diag([2.0, 1.0, 1.0]))
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    np.testing.assert_allclose(part.mesh.normals, expected, atol=1e-5)
    assert (
        normal_error_degrees(
            svo.load_scene(write_gltf_with_normals(tmp_path / "u.gltf", sphere(True), {})).parts[0].mesh
        ).mean()
        < 2.5
    )


@pytest.mark.parametrize(
    ("normals", "message"),
    [
        (np.zeros((5, 3)), "one per vertex"),
        (np.full((12, 3), np.nan), "not finite"),
        (np.zeros((12, 2)), "one per vertex"),
    ],
)
def test_bad_normals(normals, message):
    s = trimesh.creation.icosahedron()
    with pytest.raises(svo.MeshError, match=message):
        svo.Mesh(s.vertices, s.faces, normals=normals)


def test_obj_normals_are_read(tmp_path):
    """OBJ `vn` through load_scene: the sphere shades smooth; without them, flat."""
    mesh = sphere(True)
    lines = [f"v {x} {y} {z}" for x, y, z in mesh.vertices] + [f"vn {x} {y} {z}" for x, y, z in 2.0 * mesh.normals]
    smooth = lines + [f"f {a + 1}//{a + 1} {b + 1}//{b + 1} {c + 1}//{c + 1}" for a, b, c in mesh.faces]
    flat = lines + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces]
    (tmp_path / "smooth.obj").write_text("\n".join(smooth) + "\n")
    (tmp_path / "flat.obj").write_text("\n".join(flat) + "\n")
    loaded = svo.load_scene(tmp_path / "smooth.obj").parts[0].mesh
    order = np.lexsort(loaded.vertices.T)
    expected = mesh.normals[np.lexsort(mesh.vertices.T)]
    np.testing.assert_allclose(loaded.normals[order], expected, atol=1e-5)  # unit length again
    assert svo.load_scene(tmp_path / "flat.obj").parts[0].mesh.normals is None
    assert normal_error_degrees(loaded).mean() < 0.4 * normal_error_degrees(sphere(False)).mean()
