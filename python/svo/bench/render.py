"""``svo bench render``: per-pass GPU milliseconds of the renderer (light pass and frames) at
512x512 and 1920x1080 for the Cornell box, Sponza and the textured DamagedHelmet (under a sky, with
its texture memory), with each radiance filter (lobe, axes, isotropic) and the default 12 diffuse
cones, and the lobe with 6 and 16; in the same run, the error of
Cornell box frames (128x128 and 512x512 by default; Sponza at the first size) against a
path-traced Mitsuba 3 reference (HDR-FLIP, relative RMSE) for each of those, with Mitsuba's
time to reach the same FLIP (its samples per pixel doubled until it does, then bisected)."""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np

from ..render import RADIANCE_FILTERS, ConeOptions
from .common import find_data, header, md_table, render_levels

SIZES = ((512, 512), (1920, 1080))


def sponza(data: Path):
    import svo

    scene = svo.load_scene(data / "sponza-dabrovic" / "sponza.obj")
    lo, hi = scene.bounds()
    c = (lo + hi) / 2
    scene.add_light(svo.Light("directional", intensity=4.0, direction=(0.25, -1.0, 0.15)))
    scene.add_light(svo.Light("point", intensity=float(np.ptp(hi - lo)) ** 2 * 0.05, position=tuple(c)))
    span = hi - lo
    eye = (lo[0] + 0.1 * span[0], lo[1] + 0.25 * span[1], c[2])
    scene.camera = svo.Camera(eye, (hi[0], lo[1] + 0.35 * span[1], c[2]), fov=60)
    return scene


def helmet(data: Path):
    """The DamagedHelmet glTF (five 2048^2 maps) under a uniform sky and a sun from the upper left."""
    import svo

    scene = svo.load_scene(data / "gltf" / "DamagedHelmet" / "DamagedHelmet.glb")
    scene.environment = svo.Environment(color=(0.6, 0.7, 0.9), intensity=1.0)
    scene.add_light(svo.Light("directional", intensity=3.0, direction=(0.4, -0.6, -0.7)))
    return scene


PASSES = ("gbuffer", "diffuse", "shade", "edges", "specular", "frame_total")


def frame_stats(renderer, size, repeats):
    """The frames' wall-clock ms (each of ``repeats``: the colour image, as Mitsuba renders) and
    the median GPU ms of the main passes."""
    walls, gpu = [], []
    renderer.render(*size)  # warm-up: targets allocated
    for _ in range(repeats):
        t = time.perf_counter()
        renderer.render(*size)
        walls.append((time.perf_counter() - t) * 1e3)
        gpu.append(dict(renderer.timings))
    med = {k: statistics.median(g[k] for g in gpu) for k in PASSES}
    return walls, med


def _mitsuba_render(scene, size, spp, max_depth, seed):
    """In the worker: one Mitsuba render and its seconds."""
    from ..mitsuba_ref import render_reference

    t = time.perf_counter()
    img = render_reference(scene, *size, spp=spp, max_depth=max_depth, seed=seed)
    return time.perf_counter() - t, img


class MitsubaWorker:
    """Mitsuba in a process of its own: after it renders in ours, our frames run 40-60% slower for
    seconds (0.65 s -> 0.9-1.6 s at 512x512; 0.62-0.88 s after the same render in a worker)."""

    def __init__(self):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self.pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"))

    def render(self, scene, size, spp, max_depth=3, seed=7):
        """(seconds, image) of one render in the worker."""
        return self.pool.submit(_mitsuba_render, scene, size, spp, max_depth, seed).result()

    def close(self):
        self.pool.shutdown()


def mitsuba_to_match(mitsuba, scene, size, flip_target, reference, max_spp=1024):
    """Mitsuba's seconds, spp and FLIP at the fewest samples per pixel that reach ``flip_target``
    against ``reference``: spp doubled from 1 until it does, then bisected between the last two."""
    from ..mitsuba_ref import compare

    def attempt(spp):
        secs, img = mitsuba.render(scene, size, spp)
        return secs, spp, compare(img, reference)["flip"]

    below, best = 0, attempt(1)
    while best[2] > flip_target and best[1] < max_spp:
        below, best = best[1], attempt(best[1] * 2)
    lo, hi = below, best[1]
    while hi - lo > max(1, hi // 8):  # down to 1/8 of the count
        mid = (lo + hi) // 2
        trial = attempt(mid)
        if trial[2] <= flip_target:
            hi, best = mid, trial
        else:
            lo = mid
    return best


# (radiance filter, diffuse cones): every filter with the default cones, and the default filter with
# the paper's 6 and with 16.
CONFIGS = [(f, ConeOptions.diffuse_cones) for f in RADIANCE_FILTERS] + [(RADIANCE_FILTERS[0], n) for n in (6, 16)]


def quality_row(mitsuba, renderer, scene, size, reference, repeats):
    """Our frame's error against Mitsuba's (direct, indirect, full) and Mitsuba's time at equal FLIP."""
    from ..mitsuba_ref import compare

    ref_direct, ref_full = reference
    frame = renderer.render_all(*size)
    indirect = frame["indirect_diffuse"] + frame["indirect_specular"]
    ours = {
        "direct": compare(frame["direct"], ref_direct),
        "indirect": compare(indirect, np.maximum(ref_full - ref_direct, 0)),
        "full": compare(frame["color"], ref_full),
    }
    # The host is shared: our frames are timed before and after Mitsuba's, and Mitsuba's matching
    # sample count again, so that a burst of load on either side moves the ratio less.
    before, _ = frame_stats(renderer, size, repeats)
    secs, spp, flip = mitsuba_to_match(mitsuba, scene, size, ours["full"]["flip"], ref_full)
    secs = statistics.median([secs] + [mitsuba.render(scene, size, spp)[0] for _ in range(repeats - 1)])
    after, _ = frame_stats(renderer, size, repeats)
    return ours, statistics.median(before + after), secs, spp, flip


def run(args) -> str:
    import svo

    data = find_data(args.data)
    scenes = {"cornell": svo.Scene.cornell_box}
    wanted = args.meshes or ["cornell", "sponza", "helmet"]
    if "sponza" in wanted:
        scenes["sponza"] = lambda: sponza(data)
    if "helmet" in wanted:
        scenes["helmet"] = lambda: helmet(data)
    levels = render_levels(args)
    quality_sizes = [] if args.no_peers else [(q, q) for q in args.quality_size]
    rows, quality = [], []
    mitsuba = MitsubaWorker() if quality_sizes else None
    try:
        for name, make in scenes.items():
            scene_rows, scene_quality = scene_tables(args, name, make(), levels, quality_sizes, mitsuba)
            rows += scene_rows
            quality += scene_quality
    finally:
        if mitsuba is not None:
            mitsuba.close()
    return tables(args, svo.device_info(), rows, quality)


def scene_tables(args, name, scene, levels, quality_sizes, mitsuba):
    """One scene's timing rows and, at ``quality_sizes``, its rows against Mitsuba."""
    import svo

    rows, quality, references = [], [], {}
    for filt, cones in CONFIGS:
        if cones != ConeOptions.diffuse_cones and name != "cornell":
            continue
        t = time.perf_counter()
        opts = svo.ConeOptions(diffuse_cones=cones)
        renderer = svo.Renderer(scene, levels=levels, radiance_filter=filt, cones=opts)
        build_s = time.perf_counter() - t
        light = dict(renderer.timings)
        for size in SIZES:
            walls, gpu = frame_stats(renderer, size, args.repeats)
            wall = statistics.median(walls)
            rows.append(
                [name, filt, str(cones), f"{size[0]}x{size[1]}", str(levels), f"{build_s:.2f}"]
                + [f"{light[k]:.1f}" for k in ("shadow", "inject", "filter")]
                + [f"{gpu[k]:.1f}" for k in PASSES]
                + [f"{wall:.0f}", f"{renderer.texture_memory_bytes / 2**20:.1f}"]
            )
            print(" | ".join(rows[-1]), flush=True)
        # Sponza's and the helmet's comparisons at the first size only: a reference costs as much
        # as Cornell's.
        for size in quality_sizes if name == "cornell" else quality_sizes[:1]:
            if size not in references:
                t = time.perf_counter()
                references[size] = (
                    mitsuba.render(scene, size, args.reference_spp // 4, max_depth=2, seed=0)[1],
                    mitsuba.render(scene, size, args.reference_spp, max_depth=3, seed=0)[1],
                )
                print(f"Mitsuba reference {name} {size[0]}x{size[1]}: {time.perf_counter() - t:.0f} s", flush=True)
            ours, wall, secs, spp, flip = quality_row(mitsuba, renderer, scene, size, references[size], args.repeats)
            quality.append((name, filt, cones, size, ours, wall, secs, spp, flip))
            flips = {k: round(v["flip"], 3) for k, v in ours.items()}
            print(name, filt, cones, size, flips, f"{secs / wall * 1e3:.2f}x", flush=True)
    return rows, quality


def tables(args, device, rows, quality) -> str:
    """The timing table and, where measured, the table against Mitsuba, as Markdown."""

    head = (
        "| scene | filter | cones | size | levels | build s | shadow ms | inject ms | filter ms | gbuffer ms "
        "| diffuse ms | shade ms | edges ms | specular ms | frame GPU ms | frame wall ms | texture MiB |"
    )
    out = header(device) + md_table(head, rows)
    if quality:
        out += (
            f"\nAgainst Mitsuba 3 (reference {args.reference_spp} spp, max_depth 3; direct: "
            f"{args.reference_spp // 4} spp, max_depth 2). Mitsuba's time: at the fewest spp (doubled from 1, "
            f"then bisected to 1/8) that reach our full-image FLIP, the median of {args.repeats} renders; our "
            f"frame: the median of {2 * args.repeats}, half timed before Mitsuba's and half after.\n\n"
        )
        head = (
            "| scene | filter | cones | size | direct FLIP / RMSE | indirect FLIP / RMSE | full FLIP / RMSE "
            "| our frame ms | Mitsuba spp, FLIP, ms | Mitsuba / ours |"
        )
        cells = []
        for name, filt, cones, size, ours, wall, secs, spp, flip in quality:
            errs = [f"{ours[k]['flip']:.3f} / {ours[k]['rel_rmse']:.3f}" for k in ("direct", "indirect", "full")]
            cells.append(
                [name, filt, str(cones), f"{size[0]}x{size[1]}", *errs, f"{wall:.0f}"]
                + [f"{spp}, {flip:.3f}, {secs * 1e3:.0f}", f"{secs * 1e3 / wall:.2f}x"]
            )
        out += md_table(head, cells)
    return out
