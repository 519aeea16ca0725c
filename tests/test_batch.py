"""Batches of meshes (svo.voxelize_many, svo.build_octree_many): one result per mesh, in order,
each equal to the single-mesh call on its own grid; a bad mesh named by its index, or its error
returned in its place; progress over the whole list."""

import numpy as np
import pytest
import trimesh.creation as tc

import svo


def meshes():
    rng = np.random.default_rng(5)
    out = []
    for k, make in enumerate([tc.icosphere, tc.box, lambda: tc.torus(1.0, 0.3), tc.capsule]):
        m = make()
        m.apply_transform(trimesh_rotation(rng) @ np.diag([1.0 + k, 1.0, 0.5 + k / 2, 1.0]))
        out.append(svo.Mesh.from_trimesh(m))
    return out


def trimesh_rotation(rng):
    import trimesh.transformations as tt

    return tt.random_rotation_matrix(rng.random(3))


def test_voxelize_many_equals_one_call_per_mesh_in_order():
    batch = meshes()
    stages = []
    got = svo.voxelize_many(batch, 32, progress=lambda s, f: stages.append(f))
    assert len(got) == len(batch)
    for mesh, vox in zip(batch, got):
        one = svo.voxelize(mesh, 32)
        assert_same_voxels(vox, one)
    assert stages == sorted(stages) and stages[-1] == 1.0 and len(stages) > len(batch)


def assert_same_voxels(vox, one):
    np.testing.assert_array_equal(vox.coords, one.coords)
    np.testing.assert_array_equal(vox.colors, one.colors)
    np.testing.assert_array_equal(vox.normals, one.normals)
    np.testing.assert_array_equal(vox.coverage, one.coverage)
    assert vox.fragments == one.fragments and vox.mode == one.mode
    assert vox.origin == pytest.approx(one.origin, abs=0) and vox.size == one.size


@pytest.mark.parametrize("mode", ["conservative", "thin"])
def test_a_batch_of_many_slots_equals_one_call_per_mesh(mode):
    # 70 meshes (slots 4 a side, in one build): spheres, boxes and tori of many sizes, vertex
    # colours on some, a textured glTF and a mesh read from a file among them.
    from conftest import shared

    rng = np.random.default_rng(9)
    batch = []
    for k in range(68):
        m = [tc.icosphere, tc.box, lambda: tc.torus(1.0, 0.25)][k % 3]()
        m.apply_transform(trimesh_rotation(rng) @ np.diag([*(0.2 + 3 * rng.random(3)), 1.0]))
        colors = rng.integers(0, 256, (len(m.vertices), 4), np.uint8) if k % 4 == 0 else None
        batch.append(svo.Mesh(m.vertices, m.faces, colors=colors))
    batch += [shared("gltf/DamagedHelmet/DamagedHelmet.glb"), shared("teapot/teapot.obj")]
    got = svo.voxelize_many(batch, 40, mode)
    for mesh, vox in zip(batch, got):
        assert_same_voxels(vox, svo.voxelize(mesh, 40, mode))
    assert len(np.unique(got[-2].colors.view(np.uint32))) > 100


def test_a_bad_mesh_is_named_or_collected():
    batch = meshes()[:3]
    bad = svo.Mesh(np.zeros((3, 3)), [[0, 1, 2]])
    bad.vertices[1, 0] = np.nan  # broken after its checks: the voxelizer refuses it
    batch.insert(1, bad)
    with pytest.raises(svo.MeshError, match="mesh 1: "):
        svo.voxelize_many(batch, 16)
    got = svo.voxelize_many(batch, 16, errors="collect")
    assert isinstance(got[1], svo.MeshError) and "mesh 1" in str(got[1])
    assert all(isinstance(v, svo.Voxels) for k, v in enumerate(got) if k != 1)
    with pytest.raises(svo.FileError, match="mesh 0: "):
        svo.voxelize_many(["/nonexistent/mesh.obj"], 16)


def test_bad_arguments_raise_at_once():
    with pytest.raises(svo.ArgumentError, match="errors"):
        svo.voxelize_many(meshes(), 16, errors="ignore")
    with pytest.raises(svo.ArgumentError):
        svo.voxelize_many(meshes(), 0, errors="collect")
    with pytest.raises(svo.ArgumentError, match="list"):
        svo.voxelize_many("bunny.obj", 16)
    assert svo.voxelize_many([], 16) == []


def test_build_octree_many_equals_one_build_per_mesh():
    batch = meshes()[:2]
    got = svo.build_octree_many(batch, 5)
    for mesh, octree in zip(batch, got):
        one = svo.build_octree(mesh, 5)
        assert octree.level_nodes == one.level_nodes
        np.testing.assert_array_equal(octree.leaf_coords(), one.leaf_coords())
