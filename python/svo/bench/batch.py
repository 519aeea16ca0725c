"""``svo bench batch``: :func:`svo.voxelize_many` of a dataset of meshes (the shared teapot, bunny
and dragon at random rotations and scales, decimated copies included) against a plain loop of
:func:`svo.voxelize`, Open3D's voxelization of each mesh on the same grid, and trimesh's (timed on
a subset: it is slow); meshes per second."""

from __future__ import annotations

import sys
import time

import numpy as np

from .common import find_data, header, md_table

SOURCES = ("teapot/teapot.obj", "bunny/stanford-bunny.obj", "dragon/dragon-100k-watertight.obj")
# Fractions of each source's triangles kept by its decimated copies.
KEEP = (1.0, 0.25, 0.05, 0.01)


def decimated(mesh, keep: float):
    """``mesh`` decimated to about ``keep`` of its triangles (Open3D's quadric decimation where
    it is installed, else every k-th triangle: a soup is as good a voxelization input)."""
    import svo

    if keep >= 1.0:
        return mesh
    target = max(int(len(mesh.faces) * keep), 4)
    try:
        import open3d as o3d

        tm = o3d.geometry.TriangleMesh(
            o3d.utility.Vector3dVector(mesh.vertices.astype(np.float64)),
            o3d.utility.Vector3iVector(mesh.faces.astype(np.int32)),
        ).simplify_quadric_decimation(target)
        return svo.Mesh(np.asarray(tm.vertices), np.asarray(tm.triangles))
    except ImportError:
        return svo.Mesh(mesh.vertices, mesh.faces[:: max(int(1 / keep), 1)])


def dataset(data, count: int, seed: int = 0) -> list:
    """``count`` meshes: a random source and decimation each, randomly turned and scaled."""
    import trimesh.transformations as tt

    import svo

    variants = [decimated(svo.load_mesh(data / s), k) for s in SOURCES for k in KEEP]
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        m = variants[rng.integers(len(variants))]
        turn = tt.random_rotation_matrix(rng.random(3))[:3, :3] * rng.uniform(0.2, 5.0)
        out.append(svo.Mesh((m.vertices.astype(np.float64) @ turn.T).astype(np.float32), m.faces))
    return out


def run(args) -> str:
    import svo

    from .build import open3d_voxelize, trimesh_voxelize

    data = find_data(args.data)
    count, resolution = args.batch_meshes, (args.resolutions or [64])[0]
    meshes = dataset(data, count)
    triangles = sum(len(m.faces) for m in meshes)
    print(f"bench batch: {count} meshes, {triangles:,} triangles, {resolution}^3", file=sys.stderr, flush=True)
    rows = []
    svo.voxelize_many(meshes[:8], resolution)  # warm-up: pipelines
    t = time.perf_counter()
    batched = svo.voxelize_many(meshes, resolution)
    rows.append(("svo.voxelize_many", count, time.perf_counter() - t))
    t = time.perf_counter()
    for m in meshes:
        svo.voxelize(m, resolution)
    rows.append(("svo.voxelize, one call a mesh", count, time.perf_counter() - t))
    if not args.no_peers:
        try:
            calls = [open3d_voxelize(m, resolution, v.origin, v.size) for m, v in zip(meshes, batched)]
            t = time.perf_counter()
            for c in calls:
                c()
            rows.append(("Open3D 0.20, one call a mesh", count, time.perf_counter() - t))
        except ImportError:
            print("bench: open3d is not installed (pip install open3d); skipping it", file=sys.stderr)
        few = min(count, 50)
        calls = [trimesh_voxelize(m, resolution, v.size) for m, v in zip(meshes[:few], batched)]
        t = time.perf_counter()
        for c in calls:
            c()
        rows.append((f"trimesh, one call a mesh (first {few})", few, time.perf_counter() - t))
    base = rows[0][1] / rows[0][2]
    cells = [[name, str(n), f"{s:.2f}", f"{n / s:.1f}", f"{base / (n / s):.2f}"] for name, n, s in rows]
    head = "| what | meshes | seconds | meshes/s | svo.voxelize_many x |"
    print(f"{count} meshes ({triangles:,} triangles) at {resolution}^3, conservative", file=sys.stderr)
    return header(svo.device_info()) + md_table(head, cells)
