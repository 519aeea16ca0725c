"""``svo bench dynamic``: the cost of a frame of a dynamic scene, stage by stage, against a full
rebuild (a new :class:`svo.Renderer` of the same pose) in the same run: the Cornell box with a
small ball moving over the static bunny, the Cornell box with the bunny itself moving, Sponza with
the dragon (decimated to 4000 triangles, a person's height) walking through, and the Cornell box
with only its light moving. Medians over the frames; GPU stage times from the octree's build
breakdown (the dynamic parts' raster, insertion, leaf values and MIP-map) and the light pass."""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..render import _DEFAULTS
from .common import MESHES, find_data, header, md_table
from .render import sponza

FRAME = (512, 512)
FRAMES = 5


def _ball(radius: float):
    import trimesh

    import svo

    s = trimesh.creation.icosphere(subdivisions=3, radius=radius)
    return svo.Mesh(np.asarray(s.vertices, np.float32), np.asarray(s.faces, np.uint32))


def _dragon(data: Path, height: float, faces: int = 4000):
    """The shared dragon decimated to ``faces`` triangles (quadric, fast-simplification through
    trimesh), ``height`` tall with its base at y = 0 around the origin."""
    import trimesh

    import svo

    m = trimesh.load(data / MESHES["dragon"], force="mesh").simplify_quadric_decimation(face_count=faces)
    v = np.asarray(m.vertices, np.float64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    v = (v - [(lo[0] + hi[0]) / 2, lo[1], (lo[2] + hi[2]) / 2]) * (height / (hi[1] - lo[1]))
    return svo.Mesh(v.astype(np.float32), np.asarray(m.faces, np.uint32))


def _at(x: float, y: float, z: float, turn: float = 0.0) -> np.ndarray:
    c, s = math.cos(turn), math.sin(turn)
    return np.array([[c, 0, s, x], [0, 1, 0, y], [-s, 0, c, z], [0, 0, 0, 1]], np.float64)


def _scenes(data: Path):
    """(name, scene, the moving part or None, its pose at frame i) of each benchmark."""
    import svo

    ball = svo.Scene.cornell_box()
    ball.add_mesh(_ball(0.15), _at(-0.5, 0.6, 0.4), svo.Material.diffuse((0.9, 0.2, 0.2)), dynamic=True, name="ball")
    yield "Cornell, ball moving", ball, "ball", lambda i: _at(-0.5 + 0.2 * i, 0.6, 0.4)

    bunny = svo.Scene.cornell_box()
    bunny.parts[-1] = replace(bunny.parts[-1], dynamic=True, name="bunny")
    t0 = bunny.parts[-1].transform
    yield "Cornell, bunny moving", bunny, "bunny", lambda i: _at(0.08 * i - 0.2, 0.0, 0.0, 0.3 * i) @ t0

    hall = sponza(data)
    hall.add_mesh(_dragon(data, 1.8), _at(-8.0, -0.9, 0.0), svo.Material((0.3, 0.6, 0.3)), dynamic=True, name="dragon")
    yield "Sponza, dragon moving", hall, "dragon", lambda i: _at(-8.0 + 1.5 * i, -0.9, 0.0, 0.4 * i)

    yield "Cornell, light moving", svo.Scene.cornell_box(), None, None


def _frame_ms(r) -> float:
    t = time.perf_counter()
    r.render(*FRAME)
    return (time.perf_counter() - t) * 1e3


def bench_scene(name, scene, part, pose) -> list[str]:
    """One row: medians over FRAMES updates, then the full rebuild of the last pose."""
    import svo

    r = svo.Renderer(scene)
    r.render(*FRAME)  # warm-up: targets allocated, pipelines compiled
    rows = []
    for i in range(1, FRAMES + 1):
        if part is None:
            lights = [replace_light(li, i) for li in r.scene.lights]
            t = time.perf_counter()
            r.set_lights(lights)
            update = {"octree": 0.0, "light": (time.perf_counter() - t) * 1e3}
            octree = {}
        else:
            r.set_transform(part, pose(i))
            r.update()
            update = r.update_timings
            octree = r.octree["timings"]
        gpu = r.timings
        rows.append(
            {
                "raster": octree.get("fragment_list", 0.0),
                "insert": octree.get("octree", 0.0),
                "mipmap": octree.get("mipmap", 0.0),
                # An update in place: its one submission of lists, MIP-map, bricks and node
                # words; a rebuild over the static voxelization: its MIP-map and brick passes.
                "values": octree.get("values_wall", octree.get("mipmap_wall", 0.0) + octree.get("bricks_wall", 0.0)),
                "octree": update["octree"],
                "light_gpu": gpu["light_total"],
                "light": update["light"],
                "frame": _frame_ms(r),
                "memory": r.octree["memory_bytes"] / 2**20,
            }
        )
    med = {k: statistics.median(row[k] for row in rows) for k in rows[0]}
    o = r.octree
    rebuilds = []
    for _ in range(3):
        t = time.perf_counter()
        fresh = svo.Renderer(r.scene, origin=o["origin"], size=o["size"])
        rebuilds.append(((time.perf_counter() - t) * 1e3 + _frame_ms(fresh), fresh.octree["timings"]["wall"]))
        del fresh
    rebuild_total = statistics.median(t for t, _ in rebuilds)
    over_static = statistics.median(w for _, w in rebuilds)
    # The octree of the same scene built from scratch: every part static, on the same grid.
    still = replace(r.scene, parts=[replace(p, dynamic=False) for p in r.scene.parts])
    scratch = []
    for _ in range(3):
        fresh = svo.Renderer(still, origin=o["origin"], size=o["size"])
        scratch.append(fresh.octree["timings"]["wall"])
        del fresh
    full_octree = statistics.median(scratch)
    dyn_tris = sum(len(p.mesh) for p in r.scene.parts if p.dynamic)
    total = med["octree"] + med["light"] + med["frame"]
    return [
        name,
        f"{dyn_tris} / {r.scene.triangle_count()}",
        f"{med['raster']:.1f}",
        f"{med['insert']:.1f}",
        f"{med['mipmap']:.1f}",
        f"{med['values']:.0f}",
        f"{med['octree']:.0f}",
        f"{full_octree:.0f}",
        f"{med['octree'] / full_octree:.3f}" if part else "-",
        f"{over_static:.0f}",
        f"{med['light_gpu']:.0f}",
        f"{med['light']:.0f}",
        f"{med['frame']:.0f}",
        f"{total:.0f}",
        f"{rebuild_total:.0f}",
        f"{total / rebuild_total:.2f}",
        f"{med['memory']:.1f}",
    ]


def replace_light(light, i: int):
    """``light`` moved along a circle under the ceiling, a step per frame."""
    p = light.position
    a = 0.6 * i
    return replace(light, position=(0.5 * math.cos(a), p[1], 0.5 * math.sin(a)))


def run(args) -> str:
    import svo

    data = find_data(args.data)
    device = svo.device_info()
    rows = []
    for name, scene, part, pose in _scenes(data):
        rows.append(bench_scene(name, scene, part, pose))
        print(" | ".join(rows[-1]), flush=True)
    head = (
        "| scene | dynamic / all triangles | raster GPU ms | insert GPU ms | MIP-map GPU ms | values wall ms "
        "| octree update ms | octree from scratch ms | update / from scratch | rebuild over static ms "
        "| light GPU ms | light pass ms | 512x512 frame ms | frame total ms | full rebuild + frame ms "
        "| frame / rebuild | octree MiB |"
    )
    return (
        header(device) + f"Default renderer ({_DEFAULTS['levels']} levels); medians of {FRAMES} frames, "
        "wall-clock unless GPU. The octree update is in place (only the tiles around where the part was and is "
        "are redone: values wall is that one submission); from scratch is the octree of the same scene with every "
        "part static, on the same grid (median of 3); the rebuild over static is the octree of a new Renderer, "
        "which voxelizes only the dynamic parts into the kept static voxelization but finishes every tile; the "
        "full rebuild (median of 3) is that new Renderer and its first frame.\n\n" + md_table(head, rows)
    )
