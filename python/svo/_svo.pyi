"""Type stubs of the compiled extension (crates/svo_py)."""

from collections.abc import Callable
from os import PathLike

import numpy as np
import numpy.typing as npt

__version__: str

def device_info() -> dict[str, object]: ...
def voxelize(
    vertices: npt.NDArray[np.float32],
    faces: npt.NDArray[np.uint32],
    colors: npt.NDArray[np.uint8] | None,
    resolution: int,
    mode: str,
    origin: tuple[float, float, float] | None = None,
    size: float | None = None,
    progress: Callable[[str, float], None] | None = None,
) -> dict[str, object]: ...
def load_gltf(
    path: str | PathLike[str],
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.uint32], npt.NDArray[np.uint8]]: ...
def write_png(image: npt.NDArray[np.uint8], path: str | PathLike[str]) -> None: ...
