"""Type stubs of the compiled extension (crates/svo_py)."""

from collections.abc import Callable
from os import PathLike
from typing import final

import numpy as np
import numpy.typing as npt

__all__ = [
    "Animations",
    "LIGHT_KINDS",
    "GLTF_EXTENSIONS",
    "OUTPUTS",
    "Octree",
    "RADIANCE_FILTERS",
    "RENDER_DEFAULTS",
    "Renderer",
    "TiledWriter",
    "__version__",
    "build_octree",
    "build_octree_from_voxels",
    "build_octree_tiled",
    "build_scene_tiled",
    "build_tile",
    "check_camera",
    "check_light",
    "check_material",
    "check_environment",
    "check_transform",
    "check_pose",
    "conservative_eps",
    "device_info",
    "gpu_objects",
    "load_gltf",
    "load_obj",
    "load_octree",
    "load_scene",
    "octree_info",
    "reference_voxels",
    "release_scratch",
    "set_settings",
    "settings",
    "tile_levels_for",
    "tile_plan",
    "voxelize",
    "voxelize_many",
    "write_exr",
    "write_png",
]

__version__: str
OUTPUTS: list[str]
RADIANCE_FILTERS: list[str]
LIGHT_KINDS: list[str]
GLTF_EXTENSIONS: list[str]
RENDER_DEFAULTS: dict[str, object]

def device_info() -> dict[str, object]: ...
def gpu_objects() -> dict[str, int]: ...
def conservative_eps(resolution: int) -> float: ...
def reference_voxels(tris: npt.NDArray[np.float64], resolution: int, grow: float) -> npt.NDArray[np.int64]: ...
def settings() -> dict[str, object]: ...
def set_settings(
    *,
    fragment_limit: int | None,
    small_triangle_pixels: int | None,
    node_page_tiles: int | None,
    brick_staging_bytes: int | None,
    shader_patch: str | None,
    trace: bool,
) -> None: ...
def voxelize_many(
    meshes: list[object],
    resolution: int,
    mode: str,
    progress: Callable[[str, float], None] | None = None,
) -> list[dict[str, object] | BaseException]: ...
def voxelize(
    mesh: object,
    resolution: int,
    mode: str,
    origin: tuple[float, float, float] | None = None,
    size: float | None = None,
    progress: Callable[[str, float], None] | None = None,
) -> dict[str, object]: ...
def load_gltf(path: str | PathLike[str]) -> dict[str, object]: ...
def load_obj(path: str | PathLike[str]) -> dict[str, object]: ...
def write_png(image: npt.NDArray[np.uint8], path: str | PathLike[str]) -> None: ...

_Vec3 = tuple[float, float, float]

@final
class Octree:
    levels: int
    origin: _Vec3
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
    def default_camera(self) -> tuple[_Vec3, _Vec3, _Vec3, float]: ...
    def render_voxels(
        self, width: int, height: int, camera: object, level: int | None = None
    ) -> npt.NDArray[np.float32]: ...
    def save(self, path: str | PathLike[str]) -> None: ...

def build_octree(
    mesh: object,
    levels: int,
    mode: str,
    origin: tuple[float, float, float] | None = None,
    size: float | None = None,
    progress: Callable[[str, float], None] | None = None,
) -> Octree: ...
def load_octree(
    path: str | PathLike[str],
    max_levels: int | None = None,
    region: tuple[_Vec3, _Vec3] | None = None,
) -> Octree: ...
def build_octree_tiled(
    mesh: object,
    levels: int,
    mode: str,
    origin: _Vec3 | None,
    size: float | None,
    tile_levels: int,
    out: str | PathLike[str],
    progress: Callable[[str, float], None] | None = None,
) -> dict[str, object]: ...
def tile_levels_for(mesh: object, levels: int, origin: _Vec3 | None, size: float | None, limit: int) -> int: ...
def tile_plan(
    mesh: object, levels: int, origin: _Vec3 | None, size: float | None, tile_levels: int
) -> tuple[_Vec3, float, list[tuple[tuple[int, int, int], npt.NDArray[np.uint32]]]]: ...
def build_tile(
    mesh: object,
    triangles: npt.NDArray[np.uint32],
    levels: int,
    mode: str,
    origin: _Vec3,
    size: float,
    tile_levels: int,
    coords: tuple[int, int, int],
) -> tuple[bytes, list[int], int] | None: ...
def octree_info(path: str | PathLike[str]) -> dict[str, object]: ...
def build_scene_tiled(
    scene: object,
    levels: int,
    origin: _Vec3 | None,
    size: float | None,
    tile_levels: int | None,
    limit: int | None,
    out: str | PathLike[str],
    progress: Callable[[str, float], None] | None = None,
) -> dict[str, object]: ...

@final
class TiledWriter:
    def __new__(
        cls, path: str | PathLike[str], origin: _Vec3, size: float, levels: int, tile_levels: int
    ) -> TiledWriter: ...
    def push(self, coords: tuple[int, int, int], blob: bytes, level_nodes: list[int], fragments: int) -> None: ...
    def abort(self) -> None: ...
    def finish(self) -> dict[str, object]: ...

def build_octree_from_voxels(voxels: object, levels: int) -> Octree: ...
def release_scratch() -> None: ...

@final
class Animations:
    @property
    def clips(self) -> list[tuple[str, float]]: ...

@final
class Renderer:
    def __new__(
        cls,
        scene: object,
        options: object,
        progress: Callable[[str, float], None] | None = None,
        octree: str | PathLike[str] | None = None,
        max_levels: int | None = None,
    ) -> Renderer: ...
    def render(
        self, width: int, height: int, camera: object | None = None, outputs: list[str] | None = None
    ) -> dict[str, npt.NDArray[np.float32]]: ...
    def set_options(self, options: object, progress: object = None) -> None: ...
    @property
    def options(self) -> dict[str, object]: ...
    def set_lights(self, lights: object) -> None: ...
    def set_transform(self, part: str | int, transform: npt.NDArray[np.float64]) -> None: ...
    def add_part(
        self, mesh: object, transform: npt.NDArray[np.float64], material: object, name: str | None = None
    ) -> int: ...
    def remove_part(self, part: str | int) -> None: ...
    def update(self, progress: Callable[[str, float], None] | None = None) -> None: ...
    def set_time(self, t: float) -> None: ...
    def pose(self) -> dict: ...
    @property
    def update_timings(self) -> dict[str, float]: ...
    @property
    def parts(self) -> list[tuple[str, bool]]: ...
    @property
    def timings(self) -> dict[str, float]: ...
    @property
    def octree_info(self) -> dict: ...
    @property
    def texture_bytes(self) -> int: ...
    def view(
        self,
        width: int,
        height: int,
        camera: object,
        frames: int | None = None,
        screenshot: str | PathLike[str] | None = None,
        output: str | None = None,
        spin: float = 0.0,
        moving: bool = False,
        overlay: bool | None = None,
        samples: int | None = None,
    ) -> None: ...

def load_scene(path: str | PathLike[str]) -> dict: ...
def write_exr(image: npt.NDArray[np.float32], path: str | PathLike[str]) -> None: ...
def check_material(material: object) -> None: ...
def check_environment(environment: object) -> None: ...
def check_light(light: object) -> None: ...
def check_camera(camera: object) -> None: ...
def check_transform(transform: npt.NDArray[np.float64]) -> None: ...
def check_pose(transform: npt.NDArray[np.float64]) -> None: ...
