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

from . import _svo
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
from .scene import Camera, Light, Material, Scene, load_scene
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


__all__ = [
    "ArgumentError",
    "Camera",
    "ConeOptions",
    "RADIANCE_FILTERS",
    "Light",
    "Material",
    "Renderer",
    "Scene",
    "load_scene",
    "render",
    "DeviceError",
    "FileError",
    "FormatError",
    "GpuError",
    "Mesh",
    "Octree",
    "MeshError",
    "OutOfMemoryError",
    "SvoError",
    "Voxels",
    "build_octree",
    "demo_scene",
    "device_info",
    "load_mesh",
    "load_octree",
    "release_scratch",
    "save_image",
    "voxelize",
    "__version__",
]
