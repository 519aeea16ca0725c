"""A small progress bar on stderr for the CLI (redrawn in place on a terminal, else a line at end)."""

from __future__ import annotations

import sys
import time


class Progress:
    def __init__(self, label: str, stream=None):
        self.label = label
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.start = time.perf_counter()
        self.fraction = 0.0
        self.done = False

    def __call__(self, stage: str, fraction: float) -> None:
        self.fraction = max(0.0, min(1.0, fraction))
        if self.tty:
            filled = int(self.fraction * 30)
            bar = "#" * filled + "-" * (30 - filled)
            self.stream.write(f"\r{self.label} [{bar}] {self.fraction * 100:5.1f}% {stage}")
            self.stream.flush()

    def finish(self, message: str = "") -> None:
        if self.done:
            return
        self.done = True
        secs = time.perf_counter() - self.start
        if self.tty:
            self.stream.write("\r" + " " * 78 + "\r")
        self.stream.write(f"{self.label}: done in {secs:.2f} s{(' - ' + message) if message else ''}\n")
        self.stream.flush()
