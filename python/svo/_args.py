"""Python values converted to what the core reads (the core checks the values themselves): a
wrong type or shape is an ArgumentError naming the argument."""

from __future__ import annotations

import numpy as np

from .errors import ArgumentError


def vec3(v, name: str) -> tuple[float, float, float]:
    """Three numbers as a tuple of floats (the values are checked by the core)."""
    try:
        a = np.asarray(v, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        a = np.zeros(0)
    if a.shape != (3,):
        raise ArgumentError(f"{name} must be three numbers, not {v!r}")
    return (float(a[0]), float(a[1]), float(a[2]))


def number(v, name: str) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        raise ArgumentError(f"{name} must be a number, not {v!r}") from None
