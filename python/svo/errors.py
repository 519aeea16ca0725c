"""The svo exception hierarchy. Every error svo raises is an ``SvoError``; most are also the
standard exception a caller would catch for that kind of problem."""

from __future__ import annotations


class SvoError(Exception):
    """Base class of every svo error."""


class MeshError(SvoError, ValueError):
    """The mesh cannot be used: non-finite vertices, indices out of range, no triangles, bad shapes."""


class ArgumentError(SvoError, ValueError):
    """An argument is out of range: resolution, mode, grid origin or size."""


class FormatError(SvoError, ValueError):
    """A file was read but is malformed or of an unsupported kind."""


class FileError(SvoError, OSError):
    """A file could not be read or written."""


class OutOfMemoryError(SvoError, MemoryError):
    """The work does not fit in the device's memory or binding limits."""


class DeviceError(SvoError, RuntimeError):
    """No usable GPU adapter (install mesa-vulkan-drivers for lavapipe), or one lacking a feature."""


class GpuError(SvoError, RuntimeError):
    """The GPU reported a validation or internal error."""


__all__ = [
    "SvoError",
    "MeshError",
    "ArgumentError",
    "FormatError",
    "FileError",
    "OutOfMemoryError",
    "DeviceError",
    "GpuError",
]
