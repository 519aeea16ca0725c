import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

# Property tests draw the same examples on every run (CI must not fail by chance); run with
# HYPOTHESIS_PROFILE=random to explore new ones.
settings.register_profile("deterministic", derandomize=True)
settings.register_profile("random", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("SVO_DATA", ROOT.parent / "shared" / "data"))


def shared(rel: str) -> Path:
    p = DATA / rel
    if not p.exists():
        pytest.fail(f"shared test data missing: {p} (set SVO_DATA to the shared/data folder)")
    return p


@pytest.fixture(scope="session")
def bunny():
    import svo

    return svo.load_mesh(shared("bunny/stanford-bunny.obj"))


@pytest.fixture(scope="session")
def dragon():
    import svo

    return svo.load_mesh(shared("dragon/dragon-100k-watertight.obj"))


def quad_mesh(corners, color=None):
    """Two triangles of the quad with the given 4 corners (in order)."""
    import svo

    v = np.asarray(corners, np.float32)
    colors = None if color is None else np.tile(np.asarray(color, np.uint8), (4, 1))
    return svo.Mesh(v, [[0, 1, 2], [0, 2, 3]], colors)
