"""Type stubs of the compiled extension (crates/svo_py)."""

from collections.abc import Callable
from os import PathLike

import numpy as np
import numpy.typing as npt

__version__: str
OUTPUTS: list[str]
RADIANCE_FILTERS: list[str]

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
def load_obj(
    path: str | PathLike[str],
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.uint32], npt.NDArray[np.uint8] | None]: ...
def write_png(image: npt.NDArray[np.uint8], path: str | PathLike[str]) -> None: ...

Vec3 = tuple[float, float, float]
Camera = tuple[Vec3, Vec3, Vec3, float]

class Octree:
    levels: int
    origin: Vec3
    size: float
    level_nodes: list[int]
    tile_count: int
    brick_count: int
    memory_bytes: int
    fragments: int
    timings: dict[str, float]
    def level_coords(self) -> list[npt.NDArray[np.uint32]]: ...
    def sample(self, points: npt.NDArray[np.float32], lod: float) -> npt.NDArray[np.float32]: ...
    def bricks(self) -> npt.NDArray[np.uint8]: ...
    def nodes(self) -> npt.NDArray[np.uint32]: ...
    def default_camera(self) -> Camera: ...
    def render_voxels(self, width: int, height: int, camera: Camera) -> npt.NDArray[np.float32]: ...
    def save(self, path: str | PathLike[str]) -> None: ...

def build_octree(
    vertices: npt.NDArray[np.float32],
    faces: npt.NDArray[np.uint32],
    colors: npt.NDArray[np.uint8] | None,
    levels: int,
    mode: str,
    origin: tuple[float, float, float] | None = None,
    size: float | None = None,
    progress: Callable[[str, float], None] | None = None,
) -> Octree: ...
def load_octree(path: str | PathLike[str]) -> Octree: ...
def build_octree_from_voxels(
    coords: npt.NDArray[np.uint32],
    colors: npt.NDArray[np.uint8],
    normals: npt.NDArray[np.float32],
    coverage: npt.NDArray[np.float32],
    resolution: int,
    origin: tuple[float, float, float],
    size: float,
    levels: int,
) -> Octree: ...
def release_scratch() -> None: ...

Part = tuple[npt.NDArray[np.float32], npt.NDArray[np.uint32], npt.NDArray[np.uint8] | None, tuple[float, ...]]
LightTuple = tuple[
    int, tuple[float, float, float], tuple[float, float, float], tuple[float, float, float], float, float, float
]

class Renderer:
    def __init__(
        self,
        parts: list[Part],
        lights: list[LightTuple],
        camera: Camera | None,
        levels: int,
        shadow_size: int,
        diffuse_cones: int,
        diffuse_aperture: float | None,
        step: float,
        lod_bias: float,
        max_distance: float | None,
        offset: float,
        ao_distance: float | None,
        specular: bool,
        indirect_step: int | None,
        bounces: int,
        radiance_filter: str,
        progress: Callable[[str, float], None] | None = None,
    ) -> None: ...
    def render(
        self, width: int, height: int, camera: Camera | None = None, outputs: list[str] | None = None
    ) -> dict[str, npt.NDArray[np.float32]]: ...
    def set_lights(self, lights: list[LightTuple]) -> None: ...
    @property
    def timings(self) -> dict[str, float]: ...
    @property
    def octree_info(self) -> dict: ...

def load_scene(path: str | PathLike[str]) -> dict: ...
def write_exr(image: npt.NDArray[np.float32], path: str | PathLike[str]) -> None: ...
