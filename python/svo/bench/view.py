"""``svo bench view``: the viewer's frames per second (`svo view` in a real window, on ``DISPLAY``
or on an Xvfb display started here) for the Cornell box and Sponza, still (every frame at the
window's size: a scripted spin), while moving (the spin's turns counted as a drag's: half-size
frames at twice the indirect step) and accumulating (the still spin's frames jittered and passed
through the sum a view at rest accumulates, `--samples 4`: each frame restarts it, so this is
the still frame's cost with the accumulating pass). Each case runs twice, for 10 and for 40 frames; the time per
frame is the difference over the 30 frames between them, so the start-up (the octree build, the
light pass, the window) is left out."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from contextlib import contextmanager

from .common import MESHES, find_data, md_table, render_levels

SIZES = ((640, 360), (1280, 720))
SUMMARY = re.compile(
    r"(\d+) frames rendered, ([\d.]+) ms each on average .*; (\d+) presented, ([\d.]+) ms each to present; "
    r"([\d.]+) frames/s in all"
)


@contextmanager
def display():
    """``DISPLAY`` where set, else an Xvfb display of our own for the runs."""
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    xvfb = shutil.which("Xvfb")
    if not xvfb:
        raise SystemExit("bench view: no DISPLAY and no Xvfb to start one (apt-get install xvfb)")
    for number in range(91, 140):
        if os.path.exists(f"/tmp/.X11-unix/X{number}") or os.path.exists(f"/tmp/.X{number}-lock"):
            continue
        proc = subprocess.Popen([xvfb, f":{number}", "-screen", "0", "1920x1080x24", "-nolisten", "tcp"])
        for _ in range(50):
            if os.path.exists(f"/tmp/.X11-unix/X{number}"):
                break
            time.sleep(0.1)
        try:
            yield f":{number}"
        finally:
            proc.terminate()
            proc.wait(10)
        return
    raise SystemExit("bench view: no free X display number for Xvfb")


VIEWS = ("still", "moving", "accumulating")


def run_view(scene: str | None, size, levels: int, frames: int, view: str, env) -> dict:
    """One scripted `svo view` run of one of VIEWS; what its summary line says."""
    cmd = [sys.executable, "-m", "svo", "view", *([scene] if scene else []), "--size", f"{size[0]}x{size[1]}"]
    cmd += ["--levels", str(levels), "--frames", str(frames), "--no-overlay"]
    cmd += {
        "still": ["--spin", "3"],
        "moving": ["--spin", "3", "--moving"],
        "accumulating": ["--spin", "3", "--samples", "4"],
    }[view]
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=1800)
    found = SUMMARY.search(done.stderr)
    if done.returncode != 0 or not found:
        raise SystemExit(f"bench view: {' '.join(cmd)} failed:\n{done.stderr}")
    presented, fps = int(found[3]), float(found[5])
    return {"render_ms": float(found[2]), "present_ms": float(found[4]), "seconds": presented / fps}


def run(args) -> str:
    import svo

    data = find_data(args.data)
    scenes = {"Cornell box": None, "Sponza": str(data / MESHES["sponza"])}
    levels = render_levels(args)
    rows = []
    with display() as name:
        env = {**os.environ, "DISPLAY": name}
        for label, scene in scenes.items():
            for size in SIZES:
                for view in VIEWS:
                    short = run_view(scene, size, levels, 10, view, env)
                    long = run_view(scene, size, levels, 40, view, env)
                    ms = (long["seconds"] - short["seconds"]) / 30 * 1e3
                    frame = {
                        "still": f"{size[0]}x{size[1]}",
                        "moving": f"{size[0] // 2}x{size[1] // 2}, step x2",
                        "accumulating": f"{size[0]}x{size[1]}, jittered + sum",
                    }[view]
                    rows.append(
                        [
                            label,
                            f"{size[0]}x{size[1]}",
                            view,
                            frame,
                            f"{ms:.0f}",
                            f"{1e3 / ms:.2f}",
                            f"{long['render_ms']:.0f}",
                            f"{long['present_ms']:.1f}",
                        ]
                    )
                    print(" | ".join(rows[-1]), file=sys.stderr)
    device = svo.device_info()
    head = (
        "| scene | window | view | frames rendered | ms a frame | frames/s | render ms (mean of 40) | "
        "present ms (mean of 40) |"
    )
    table = md_table(head, rows)
    about = f"Adapter: {device['name']} ({device['backend']}); levels {levels}; spins of 3 degrees a frame."
    return f"{about}\n\n{table}"
