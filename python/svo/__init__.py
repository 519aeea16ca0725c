"""svo: GPU sparse voxel octrees on wgpu.

Voxelize triangle meshes with the hardware rasterizer (thin or conservative), on a real GPU or on
Mesa's lavapipe, from numpy arrays or mesh files::

    import svo
    mesh = svo.load_mesh("bunny.obj")
    voxels = svo.voxelize(mesh, 512, mode="conservative")
    voxels.coords, voxels.colors, voxels.normals, voxels.coverage, voxels.timings

and build the sparse voxel octree on the GPU, with MIP-mapped bricks sampled by the hardware::

    octree = svo.build_octree(mesh, levels=9)
    octree.sample(points, lod=0.0)

and render scenes with voxel cone traced global illumination (linear radiance out)::

    scene = svo.Scene.cornell_box()          # or svo.load_scene("scene.glb")
    renderer = svo.Renderer(scene, levels=8)
    image = renderer.render(512, 512, output="color")
    svo.save_image(image, "cornell.png")
"""

from __future__ import annotations

import contextlib

from . import _svo
from .animation import frame_times, render_animation
from .batch import build_octree_many, voxelize_many
from .errors import (
    ArgumentError,
    DeviceError,
    FileError,
    FormatError,
    GpuError,
    MeshError,
    OutOfMemoryError,
    SvoError,
)
from .io import save_image
from .mesh import Mesh, demo_scene, load_mesh
from .octree import Octree, build_octree, load_octree
from .render import RADIANCE_FILTERS, ConeOptions, Renderer, render
from .scene import Camera, Environment, Light, Material, Scene, Texture, load_scene
from .tiled import OctreeFile, octree_info
from .view import view
from .voxels import Voxels, voxelize

__version__ = _svo.__version__


def release_scratch() -> None:
    """Frees the GPU scratch memory (fragment list, pools) kept from the last voxelization or
    octree build so that the next one reuses it instead of allocating again."""
    _svo.release_scratch()


def device_info() -> dict:
    """The adapter svo runs on: ``name``, ``backend``, ``driver``, ``driver_info``,
    ``device_type``, ``timestamps`` and limits. Raises :class:`DeviceError` without one."""
    return dict(_svo.device_info())


def gpu_objects() -> dict[str, int]:
    """The wgpu objects alive in this process by kind (``buffers``, ``textures``, ``bind_groups``,
    ...): a long run checks that its calls release what they make."""
    return dict(_svo.gpu_objects())


@contextlib.contextmanager
def override_settings(**changes):
    """Overrides the GPU context's development and test settings inside a ``with`` block, then
    restores them: ``fragment_limit`` (fragments one list holds, at least 64: exercises chunking
    on small meshes), ``small_triangle_pixels`` (triangles whose pixel footprint is at most this
    are voxelized by a compute pass, the rest by the rasterizer: 0 sends every one to the
    rasterizer; the same voxels either way), ``brick_staging_bytes`` (bytes one range of the
    brick pass stages, and the node values of the radiance pools one brick pass writes),
    ``shader_patch`` (text replacements applied to the WGSL of pipelines made inside the block:
    pairs ``old\\n----\\nnew`` separated by ``\\n====\\n``) and ``trace`` (print build steps'
    wall times). Outside a block they are what the environment gave when the GPU was first used
    (``SVO_FRAGMENT_LIMIT``, ``SVO_SMALL_TRIANGLE_PIXELS``, ``SVO_BRICK_STAGING_BYTES``,
    ``SVO_SHADER_PATCH`` naming a file, ``SVO_TRACE``, and ``SVO_NODE_PAGE_TILES``, which is
    fixed from then on)."""
    before = dict(_svo.settings())
    unknown = set(changes) - set(before)
    if unknown:
        raise ArgumentError(f"unknown settings {sorted(unknown)}; known: {sorted(before)}")
    for name, value in changes.items():
        if name == "trace":
            ok = isinstance(value, bool)
        elif name == "shader_patch":
            ok = value is None or isinstance(value, str)
        elif name == "small_triangle_pixels":
            ok = value is None or (isinstance(value, int) and not isinstance(value, bool) and 0 <= value < 2**32)
        else:
            ok = value is None or (isinstance(value, int) and not isinstance(value, bool) and value > 0)
        if not ok:
            raise ArgumentError(f"setting {name} cannot be {value!r}: see svo.override_settings")
    _svo.set_settings(**{**before, **changes})
    try:
        yield
    finally:
        _svo.set_settings(**before)


__all__ = [
    "ArgumentError",
    "Camera",
    "ConeOptions",
    "Environment",
    "RADIANCE_FILTERS",
    "Light",
    "Material",
    "Texture",
    "Renderer",
    "Scene",
    "load_scene",
    "render",
    "render_animation",
    "frame_times",
    "DeviceError",
    "FileError",
    "FormatError",
    "GpuError",
    "Mesh",
    "Octree",
    "OctreeFile",
    "MeshError",
    "OutOfMemoryError",
    "SvoError",
    "Voxels",
    "build_octree",
    "octree_info",
    "build_octree_many",
    "demo_scene",
    "device_info",
    "gpu_objects",
    "override_settings",
    "load_mesh",
    "load_octree",
    "release_scratch",
    "save_image",
    "view",
    "voxelize",
    "voxelize_many",
    "__version__",
]
