"""What the benchmarks share: the shared meshes, medians of timed runs, Markdown tables."""

from __future__ import annotations

import os
import platform
import statistics
import time
from pathlib import Path

MESHES = {
    "bunny": "bunny/stanford-bunny.obj",
    "dragon": "dragon/dragon-100k-watertight.obj",
    "sponza": "sponza-dabrovic/sponza.obj",
}


def find_data(explicit: str | None) -> Path:
    candidates = [explicit, os.environ.get("SVO_DATA")]
    here = Path(__file__).resolve()
    candidates += [str(p / "shared" / "data") for p in list(here.parents)[:5]]
    candidates += [str(Path.cwd().parent / "shared" / "data"), str(Path.cwd() / "shared" / "data")]
    for c in candidates:
        if c and (Path(c) / MESHES["bunny"]).exists():
            return Path(c)
    raise SystemExit("bench: cannot find the shared meshes; pass --data PATH (the folder with bunny/, dragon/)")


def render_levels(args) -> int:
    """The renderer benchmarks' octree levels: the first given, or 8 where ``--levels`` was left at
    the octree table's default (9 10)."""
    return 8 if args.levels == [9, 10] else args.levels[0]


def median_ms(fn, repeats: int, slow_s: float = float("inf")) -> tuple[float, object]:
    """Median of ``repeats`` timed runs after a warm-up run; a warm-up slower than ``slow_s``
    seconds is itself the (single) measurement, so slow CPU peers do not take hours."""
    t = time.perf_counter()
    out = fn()  # warm-up (pipeline compilation, first allocations)
    first = (time.perf_counter() - t) * 1e3
    if first > slow_s * 1e3:
        return first, out
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times), out


def header(device: dict) -> str:
    machine = f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"
    return f"Adapter: {device['name']} ({device['backend']}, {device['driver_info']}); machine: {machine}.\n\n"


def md_table(head: str, rows: list[list[str]]) -> str:
    """A Markdown table: the header line, its rule, a line per row."""
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    lines += ["| " + " | ".join(cells) + " |" for cells in rows]
    return "\n".join(lines) + "\n"
