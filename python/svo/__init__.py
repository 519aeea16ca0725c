"""svo: GPU sparse voxel octrees on wgpu.

Voxelize triangle meshes with the hardware rasterizer (thin or conservative), on a real GPU or on
Mesa's lavapipe, from numpy arrays or mesh files::

    import svo
    mesh = svo.load_mesh("bunny.obj")
    voxels = svo.voxelize(mesh, 512, mode="conservative")
    voxels.coords, voxels.colors, voxels.normals, voxels.coverage, voxels.timings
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
from .mesh import Mesh, demo_scene, load_mesh
from .voxels import Voxels, voxelize

__version__ = _svo.__version__


def device_info() -> dict:
    """The adapter svo runs on: ``name``, ``backend``, ``driver``, ``driver_info``,
    ``device_type``, ``timestamps`` and limits. Raises :class:`DeviceError` without one."""
    return dict(_svo.device_info())


__all__ = [
    "ArgumentError",
    "DeviceError",
    "FileError",
    "FormatError",
    "GpuError",
    "Mesh",
    "MeshError",
    "OutOfMemoryError",
    "SvoError",
    "Voxels",
    "demo_scene",
    "device_info",
    "load_mesh",
    "voxelize",
    "__version__",
]
