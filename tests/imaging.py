"""Golden-image comparison for tests: a stated tolerance, and the actual and difference images
written beside the test output on failure. SVO_REGENERATE_GOLDEN=1 rewrites the references and
skips the tests (a regenerating run checks nothing); it is refused where CI is set."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

GOLDEN = Path(__file__).parent / "golden"
OUTPUT = Path(os.environ.get("SVO_TEST_OUTPUT", Path(__file__).parent / "output"))


def read_png(path: Path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB"))


def assert_matches_golden(
    name: str, actual: np.ndarray, mean_tol: float = 1.0, pixel_tol: int = 8, share: float = 0.995
):
    """``actual`` (H, W, 3) uint8 must match ``golden/<name>.png``: mean absolute difference at
    most ``mean_tol`` levels and at least ``share`` of pixels within ``pixel_tol`` in every channel."""
    from PIL import Image

    ref_path = GOLDEN / f"{name}.png"
    if os.environ.get("SVO_REGENERATE_GOLDEN"):
        # A regenerating run compares nothing, so it must not report passes; and CI checks the
        # committed references, never ones it wrote itself.
        if os.environ.get("CI"):
            raise AssertionError(f"{name}: SVO_REGENERATE_GOLDEN regeneration is refused under CI (CI is set)")
        Image.fromarray(actual).save(ref_path)
        pytest.skip(f"regenerated {ref_path}")
    assert ref_path.exists(), f"no golden image {ref_path}: run with SVO_REGENERATE_GOLDEN=1 to create it"
    ref = read_png(ref_path)
    ok = ref.shape == actual.shape
    if ok:
        diff = np.abs(ref.astype(np.int16) - actual.astype(np.int16))
        mean = float(diff.mean())
        within = float((diff.max(axis=2) <= pixel_tol).mean())
        ok = mean <= mean_tol and within >= share
    if not ok:
        OUTPUT.mkdir(parents=True, exist_ok=True)
        Image.fromarray(actual).save(OUTPUT / f"{name}.actual.png")
        if ref.shape == actual.shape:
            Image.fromarray(np.clip(diff * 8, 0, 255).astype(np.uint8)).save(OUTPUT / f"{name}.diff.png")
            raise AssertionError(
                f"{name}: mean difference {mean:.2f} (tolerance {mean_tol}), {within:.4f} of pixels within "
                f"{pixel_tol} (need {share}); wrote {OUTPUT}/{name}.actual.png and .diff.png"
            )
        raise AssertionError(f"{name}: shape {actual.shape}, golden {ref.shape}; wrote {OUTPUT}/{name}.actual.png")
