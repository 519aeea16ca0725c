"""``svo bench voxelize``: svo against Open3D and trimesh on the shared meshes, in one run.
``svo bench octree``: the seed paper's octree build table (fragment list, flag, create, init,
octree, write, MIP-map, total) with memory against a dense RGBA8 grid and Open3D's voxelization of
the same mesh and grid as the peer.

Reports medians of several runs (after a warm-up run), svo's GPU stage times from timestamp
queries, voxel counts, the ratio of each peer's time to svo's wall time, and svo's missed/extra
voxels against the exact CPU reference (svo.reference)."""

from __future__ import annotations

import statistics
import sys

import numpy as np

from .common import MESHES, find_data, header, md_table, median_ms

# Above this many surface samples (area / pitch^2) trimesh.voxelized runs out of memory here.
TRIMESH_MAX_SAMPLES = 1e6


def open3d_voxelize(mesh, resolution, origin, size):
    import open3d as o3d

    tm = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(mesh.vertices.astype(np.float64)),
        o3d.utility.Vector3iVector(mesh.faces.astype(np.int32)),
    )
    lo = np.asarray(origin, np.float64)
    hi = lo + size
    return lambda: o3d.geometry.VoxelGrid.create_from_triangle_mesh_within_bounds(tm, size / resolution, lo, hi)


def trimesh_voxelize(mesh, resolution, size):
    import trimesh

    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    return lambda: tm.voxelized(pitch=size / resolution)


def run(args) -> list[dict]:
    import svo
    from svo import reference

    data = find_data(args.data)
    names = args.meshes or list(MESHES)
    rows = []
    for name in names:
        mesh = svo.load_mesh(data / MESHES[name])
        for res in args.resolutions or [128, 512, 1024]:
            peers: dict[str, tuple[float, int]] = {}
            for mode in args.modes:
                stage_runs = []

                def ours(mesh=mesh, mode=mode, res=res, stage_runs=stage_runs):
                    v = svo.voxelize(mesh, res, mode)
                    stage_runs.append(v.timings)
                    return v

                wall, vox = median_ms(ours, args.repeats)
                stage_runs = stage_runs[1:]
                stages = {k: statistics.median(t[k] for t in stage_runs) for k in stage_runs[0]}
                row = {
                    "mesh": name,
                    "triangles": len(mesh),
                    "resolution": res,
                    "mode": mode,
                    "voxels": len(vox),
                    "fragments": vox.fragments,
                    "wall_ms": wall,
                    "gpu_ms": stages["total"],
                    "stages": {k: v for k, v in stages.items() if k not in ("total", "wall")},
                }
                if not args.no_peers and not peers:
                    try:
                        ms, grid = median_ms(open3d_voxelize(mesh, res, vox.origin, vox.size), args.repeats)
                        peers["open3d"] = (ms, len(grid.get_voxels()))
                    except ImportError:
                        print("bench: open3d is not installed (pip install open3d); skipping it", file=sys.stderr)
                    # trimesh subdivides triangles to the pitch: skip where that needs tens of GB.
                    tris = mesh.vertices.astype(np.float64)[mesh.faces]
                    area = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)
                    samples = area.sum() / (vox.size / res) ** 2
                    if res <= args.trimesh_max and samples < TRIMESH_MAX_SAMPLES:
                        ms, vg = median_ms(trimesh_voxelize(mesh, res, vox.size), args.repeats, slow_s=5.0)
                        peers["trimesh"] = (ms, int(vg.filled_count))
                row["peers"] = dict(peers)
                if mode == "conservative" and not args.no_reference and res <= args.reference_max:
                    want = reference.mesh_reference(mesh, res, vox.origin, vox.size)
                    row["missed"], row["extra"] = reference.compare(vox.coords, want, res)
                    row["reference"] = len(want)
                rows.append(row)
                print(format_row(row), file=sys.stderr, flush=True)
    return rows


def format_row(r: dict) -> str:
    peers = "  ".join(
        f"{p} {ms:.0f} ms ({n} vox, x{ms / r['wall_ms']:.1f})" for p, (ms, n) in r.get("peers", {}).items()
    )
    ref = f"  missed {r['missed']} extra {r['extra']}" if "missed" in r else ""
    return (
        f"{r['mesh']:>7} {r['resolution']:>5} {r['mode']:>12}: {r['wall_ms']:8.1f} ms wall "
        f"{r['gpu_ms']:8.1f} ms GPU  {r['voxels']} voxels  {peers}{ref}"
    )


def markdown(rows: list[dict], device: dict) -> str:
    order = ["setup", "compute", "raster", "unique", "flag", "create", "init", "resolve", "merge", "compact"]
    stages = sorted({s for r in rows for s in r["stages"]}, key=order.index)
    head = (
        "| mesh | triangles | R | mode | svo wall ms | svo GPU ms | "
        + " | ".join(f"{s} ms" for s in stages)
        + " | voxels | Open3D ms | x Open3D | Open3D voxels | trimesh ms | x trimesh | missed | extra |"
    )
    cells_of_rows = []
    for r in rows:
        o3d = r["peers"].get("open3d")
        tri = r["peers"].get("trimesh")
        cells = [
            r["mesh"],
            f"{r['triangles']:,}",
            str(r["resolution"]),
            r["mode"],
            f"{r['wall_ms']:.1f}",
            f"{r['gpu_ms']:.1f}",
            *[f"{r['stages'].get(s, 0):.1f}" for s in stages],
            f"{r['voxels']:,}",
            f"{o3d[0]:.1f}" if o3d else "-",
            f"{o3d[0] / r['wall_ms']:.2f}" if o3d else "-",
            f"{o3d[1]:,}" if o3d else "-",
            f"{tri[0]:.1f}" if tri else "-",
            f"{tri[0] / r['wall_ms']:.2f}" if tri else "-",
            str(r.get("missed", "-")),
            str(r.get("extra", "-")),
        ]
        cells_of_rows.append(cells)
    return header(device) + md_table(head, cells_of_rows)


OCTREE_STAGES = ("fragment_list", "flag", "create", "init", "octree", "write", "mipmap", "total")


def run_octree(args) -> list[dict]:
    import svo

    data = find_data(args.data)
    rows = []
    for name in args.meshes or list(MESHES):
        mesh = svo.load_mesh(data / MESHES[name])
        for levels in args.levels:
            runs = []

            def ours(mesh=mesh, levels=levels, runs=runs):
                o = svo.build_octree(mesh, levels)
                runs.append(o.timings)
                return o

            wall, octree = median_ms(ours, args.repeats)
            runs = runs[1:]
            stages = {k: statistics.median(t[k] for t in runs) for k in runs[0]}
            dense = 8**levels * 4
            row = {
                "mesh": name,
                "triangles": len(mesh),
                "levels": levels,
                "fragments": octree.fragments,
                "leaves": octree.level_nodes[-1],
                "nodes": octree.node_count,
                "bricks": octree.brick_count,
                "memory": octree.memory_bytes,
                "dense": dense,
                "wall_ms": wall,
                "stages": stages,
            }
            if not args.no_peers:
                try:
                    ms, _ = median_ms(open3d_voxelize(mesh, 1 << levels, octree.origin, octree.size), args.repeats)
                    row["open3d_ms"] = ms
                except ImportError:
                    print("bench: open3d is not installed (pip install open3d); skipping it", file=sys.stderr)
            del octree
            rows.append(row)
            s = row["stages"]
            peer = f"  Open3D {row['open3d_ms']:.0f} ms (x{row['open3d_ms'] / wall:.2f})" if "open3d_ms" in row else ""
            print(
                f"{name:>7} L{levels}: {wall:8.1f} ms wall, GPU {s['total']:.1f} ms, "
                f"{row['memory'] / dense * 100:.2f}% of dense RGBA8{peer}",
                file=sys.stderr,
                flush=True,
            )
    return rows


def octree_markdown(rows: list[dict], device: dict) -> str:
    head = (
        "| mesh | triangles | levels (R) | fragments | "
        + " | ".join(f"{s} ms" for s in OCTREE_STAGES)
        + " | bricks wall ms | wall ms | leaves | nodes | memory MiB | % of dense RGBA8 | Open3D ms | x Open3D |"
    )
    cells_of_rows = []
    for r in rows:
        s = r["stages"]
        o3d = r.get("open3d_ms")
        cells = [
            r["mesh"],
            f"{r['triangles']:,}",
            f"{r['levels']} ({1 << r['levels']})",
            f"{r['fragments']:,}",
            *[f"{s.get(k, 0):.1f}" for k in OCTREE_STAGES],
            f"{s.get('bricks_wall', 0):.1f}",
            f"{r['wall_ms']:.1f}",
            f"{r['leaves']:,}",
            f"{r['nodes']:,}",
            f"{r['memory'] / 2**20:.1f}",
            f"{r['memory'] / r['dense'] * 100:.2f}",
            f"{o3d:.1f}" if o3d else "-",
            f"{o3d / r['wall_ms']:.2f}" if o3d else "-",
        ]
        cells_of_rows.append(cells)
    return header(device) + md_table(head, cells_of_rows)
