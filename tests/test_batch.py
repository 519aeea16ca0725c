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
        np.testing.assert_array_equal(vox.coords, one.coords)
        np.testing.assert_array_equal(vox.colors, one.colors)
        assert vox.origin == pytest.approx(one.origin) and vox.size == pytest.approx(one.size)
    assert stages == sorted(stages) and stages[-1] == 1.0 and len(stages) > len(batch)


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
