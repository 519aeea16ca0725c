"""A/B shader variants in one process: one Renderer per patch file (`svo.override_settings`'s
`shader_patch`; an empty file is the baseline), their frames rendered in turn, and
per variant the median wall time and GPU ms by pass, and HDR-FLIP against a reference image.

lavapipe's timings drift between processes (and with the shared host's load) by more than most
shader changes move them; alternating renderers in one process is how the renderer's branch
costs in BENCHMARKS.md were measured.

    python scripts/shader_ab.py base.patch variant.patch --reference ref512.npy
    python scripts/shader_ab.py base.patch base.patch@step=1.0     # ConeOptions after @

A reference is any (H, W, 3) linear image of the same scene, e.g. from
`svo.mitsuba_ref.render_reference(svo.Scene.cornell_box(), 512, 512, spp=1024, max_depth=3)`.
"""

import argparse
import statistics
import time

import numpy as np

import svo

PASSES = ("gbuffer", "diffuse", "shade", "edges", "specular")


def variant(arg: str, scene: svo.Scene, levels: int) -> svo.Renderer:
    """The Renderer of `PATCH[@ConeOptions keywords]`, its pipelines made with that patch."""
    patch, _, kw = arg.partition("@")
    with open(patch) as f, svo.override_settings(shader_patch=f.read() or None):
        cones = svo.ConeOptions(**eval(f"dict({kw})", {}))  # noqa: S307 (a developer's own arguments)
        return svo.Renderer(scene, levels=levels, cones=cones)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("variants", nargs="+", help="patch files, each optionally followed by @ConeOptions keywords")
    ap.add_argument("--size", type=int, default=512, help="square frame size (default 512)")
    ap.add_argument("--levels", type=int, default=8)
    ap.add_argument("--rounds", type=int, default=3, help="rounds of 2 frames per variant (default 3)")
    ap.add_argument("--reference", help=".npy image to score each variant's first frame against")
    args = ap.parse_args()
    scene = svo.Scene.cornell_box()
    # Keyed by position: the same patch twice (an A/A run) is two renderers.
    renderers = [variant(v, scene, args.levels) for v in args.variants]
    first = [r.render(args.size, args.size) for r in renderers]
    walls = [[] for _ in renderers]
    gpu = [[] for _ in renderers]
    for _ in range(args.rounds):
        for i, r in enumerate(renderers):
            for _ in range(2):
                t = time.perf_counter()
                r.render(args.size, args.size)
                walls[i].append(time.perf_counter() - t)
                gpu[i].append(r.timings)
    ref = np.load(args.reference) if args.reference else None
    for i, v in enumerate(args.variants):
        flip = ""
        if ref is not None:
            from svo.mitsuba_ref import compare

            flip = f"FLIP {compare(first[i], ref)['flip']:.4f}  "
        ms = "  ".join(f"{k} {statistics.median(t[k] for t in gpu[i]):.0f}" for k in PASSES)
        print(f"{v:40s} {flip}wall {statistics.median(walls[i]) * 1e3:.0f} ms  {ms}", flush=True)


if __name__ == "__main__":
    main()
