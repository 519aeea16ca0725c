"""Voxel cone traced global illumination (Crassin et al. 2011): a :class:`Renderer` keeps a
scene's octree and its lights' radiance on the GPU and renders frames as linear radiance."""

from __future__ import annotations

import os
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from . import _svo
from ._args import number as _number
from ._args import vec3 as _vec3
from .errors import ArgumentError
from .mesh import Mesh
from .scene import LIGHT_KINDS, Camera, Environment, Light, Material, Scene, _part, _transform

OUTPUTS = tuple(_svo.OUTPUTS)  # a frame's images, by name
RADIANCE_FILTERS = tuple(_svo.RADIANCE_FILTERS)  # how radiance is pre-integrated for the cones
_DEFAULTS = dict(_svo.RENDER_DEFAULTS)  # the core's RenderOptions::default(), by keyword


@dataclass(frozen=True)
class ConeOptions:
    """Cone tracing settings:

    - ``diffuse_cones``: cones for indirect diffuse light and AO (1 to 32), one along the normal
      and the rest on rings around it, each weighted by its share of the cosine-weighted
      hemisphere (12, the default: rings of 5 and 6 at 38 and 72 degrees, unshifted, the centre
      weighing 0.13; 6, the paper's practice: a ring of 5 at 60 degrees, weights 1/4 and 3/20;
      16: rings of 6 and 9; four interleaved variants turn the rings and shift their boundaries).
      12 score HDR-FLIP 0.091 against Mitsuba at 512x512 where 6 score 0.126, at 1.2x the frame
      time (0.13 s against 0.11 s on lavapipe, BENCHMARKS.md's table);
    - ``diffuse_aperture``: each diffuse cone's half-angle, degrees (None: as much of the
      hemisphere covered as 6 cones of 30 degrees cover: 21 degrees for 12 cones, 18 for 16);
    - ``step``: the step along a cone as a fraction of its diameter there (0.7; the interleaved
      layouts start a quarter step apart, so the samples do not alias with walls); samples read the
      octree level as wide as the cone, so results do not depend on the resolution;
    - ``lod_bias``: added to log2(cone diameter / voxel) to choose the level a sample reads (-1:
      a sample's filter spans about two voxels of its level, so the level one finer than the cone
      matches its width and keeps the surface it leaves out of its samples);
    - ``max_distance``: the longest cone, world units (None: until it leaves the octree's cube);
    - ``offset``: cones start this many finest voxels off the surface, against self-occlusion
      (2: past the finest level's trilinear reach of the surface's own leaf; the start is
      farther in world units at fewer levels, so less helps indirect light depend less on the
      level count: 8% from 6 to 8 levels, against 11% at 3);
    - ``ao_distance``: ambient occlusion counts what the diffuse cones meet within this distance,
      weighted by 1 - distance / ao_distance (None: a quarter of the octree's edge);
    - ``specular``: trace the indirect specular cone (its aperture follows the roughness);
    - ``indirect_step``: the diffuse cones, and the specular cone of rough (>= 0.3) surfaces, run
      on one pixel in step x step (1 to 8) and are upsampled with joint-bilateral weights
      (normal and plane distance) under a tent two samples wide: that light is smooth, and these
      cones are most of a frame's cost (None: about 64 samples across the frame's shorter side,
      2 at 128x128, 8 from 512x512, as that light varies over the scene, not the pixels). Each
      2x2 block of samples traces four turns of the cone layout (rings turned and shifted in
      elevation), which the tent weighs equally; so even at step 1 a pixel's indirect light is
      the tent-weighted mean of its 3x3 neighbourhood.
    """

    diffuse_cones: int = _DEFAULTS["diffuse_cones"]
    diffuse_aperture: float | None = _DEFAULTS["diffuse_aperture"]
    step: float = _DEFAULTS["step"]
    lod_bias: float = _DEFAULTS["lod_bias"]
    max_distance: float | None = _DEFAULTS["max_distance"]
    offset: float = _DEFAULTS["offset"]
    ao_distance: float | None = _DEFAULTS["ao_distance"]
    specular: bool = _DEFAULTS["specular"]
    indirect_step: int | None = _DEFAULTS["indirect_step"]


def _camera(camera: Camera | None) -> Camera | None:
    if camera is not None and not isinstance(camera, Camera):
        raise ArgumentError(f"camera must be an svo.Camera, not {type(camera).__name__}")
    return camera


def _setting(name: str, value):
    """A renderer's setting as it keeps it: the cones checked, the grid's corner and edge read
    as numbers (the core checks every value)."""
    if name == "cones" and not isinstance(value, ConeOptions):
        raise ArgumentError(f"cones must be an svo.ConeOptions, not {type(value).__name__}")
    if name == "origin" and value is not None:
        return _vec3(value, "origin")
    if name == "size" and value is not None:
        return _number(value, "size")
    return value


@dataclass
class _Settings:
    """A renderer's settings apart from it, as the core reads them (by attribute)."""

    levels: int
    shadow_size: int
    radiance_filter: str
    bounces: int
    cones: ConeOptions
    origin: tuple | None
    size: float | None


class Renderer:
    """Builds ``scene``'s octree (``levels``: 2^levels voxels a side over its bounding cube,
    conservative voxelization), renders its shadow maps and injects and filters its direct light;
    then :meth:`render` renders frames from any camera. ``shadow_size`` is the shadow map
    resolution per cube face; ``radiance_filter`` is how radiance is pre-integrated for the cones
    (:data:`RADIANCE_FILTERS`): ``"lobe"`` (default; four pools: a linear lobe per voxel, a surface
    seen face on, a quarter of that edge on, not at all from behind, so walls stay opaque, a wide
    cone grazing a surface still sees it, and a surface does not light itself through its own
    coarse voxels), ``"axes"`` (six directional pools, Crassin et al.'s anisotropic
    pre-integration: nothing edge on) or ``"isotropic"`` (one pool, a quarter of the lobe's memory);
    ``bounces`` is 1 (direct light, and what the cones gather of it) or 2 (the light pass also
    gathers, per leaf voxel, what cones see of the first bounce: the paper's two bounces, at the
    cost of the leaves' cones at each light change); ``cones`` is a :class:`ConeOptions`.

    The octree's grid is the cube at ``origin`` with edge ``size`` (None: the scene's bounding
    cube with a margin), fixed for the renderer's life. Dynamic parts (``Scene.add_mesh(...,
    dynamic=True)``) move with :meth:`set_transform`, come with :meth:`add_part` and go with
    :meth:`remove_part`; the next :meth:`render` (or :meth:`update`) voxelizes them into the kept
    static voxels and re-runs the light pass, giving the octree a new renderer would build. Only
    what lies inside the grid is voxelized: give ``origin`` and ``size`` for the room parts move
    in.

    ``octree``: a tiled file of the scene's voxels (:meth:`Scene.build_octree`) to render over
    instead of voxelizing (its grid and levels replace ``levels``, ``origin`` and ``size``);
    ``max_levels``: load its levels 0..max_levels only, a coarser octree of the same scene whose
    finest nodes have their MIP colour and the file's normal for that node (the normalised sum of
    its children's), as the renderer of ``levels=max_levels`` would have voxelized them, near
    enough."""

    def __init__(
        self,
        scene: Scene,
        levels: int = _DEFAULTS["levels"],
        shadow_size: int = _DEFAULTS["shadow_size"],
        radiance_filter: str = _DEFAULTS["radiance_filter"],
        bounces: int = _DEFAULTS["bounces"],
        cones: ConeOptions | None = None,
        progress=None,
        origin=_DEFAULTS["origin"],
        size: float | None = _DEFAULTS["size"],
        octree: str | os.PathLike | None = None,
        max_levels: int | None = None,
    ):
        if not isinstance(scene, Scene):
            raise ArgumentError(f"Renderer needs an svo.Scene, not {type(scene).__name__}")
        if scene.environment is not None and not isinstance(scene.environment, Environment):
            raise ArgumentError(
                f"scene.environment must be an svo.Environment or None, not {type(scene.environment).__name__}"
            )
        self.scene = scene
        self.levels = levels
        self.shadow_size = shadow_size
        self.radiance_filter = radiance_filter
        self.bounces = bounces
        self.cones = _setting("cones", ConeOptions() if cones is None else cones)
        self.origin = _setting("origin", origin)
        self.size = _setting("size", size)
        # The core reads the scene and these settings by attribute and checks every value.
        path = None if octree is None else Path(octree)
        if max_levels is not None and (
            path is None or isinstance(max_levels, bool) or not isinstance(max_levels, int) or max_levels < 1
        ):
            raise ArgumentError(
                f"max_levels is a positive integer, with octree= (a tiled file to load in part), not {max_levels!r}"
            )
        self._inner = _svo.Renderer(scene, self, progress, path, max_levels)
        if path is not None:
            # The file's grid and levels are the renderer's.
            info = self._inner.octree_info
            self.levels, self.origin, self.size = info["levels"], tuple(info["origin"]), info["size"]

    def render_all(
        self, width: int = 512, height: int = 512, camera: Camera | None = None, *, supersample: int = 1
    ) -> dict[str, np.ndarray]:
        """One frame's every output (see :meth:`render`) by name."""
        return self._render(width, height, camera, supersample, None)

    def _render(
        self, width: int, height: int, camera: Camera | None, supersample: int, outputs: list[str] | None
    ) -> dict[str, np.ndarray]:
        _check_size(width, height)
        k = _check_supersample(supersample)
        frame = dict(self._inner.render(int(width) * k, int(height) * k, _camera(camera), outputs))
        return frame if k == 1 else {name: _downsample(img, k, name) for name, img in frame.items()}

    def render(
        self,
        width: int = 512,
        height: int = 512,
        camera: Camera | None = None,
        output: str = "color",
        *,
        supersample: int = 1,
    ) -> np.ndarray:
        """A (height, width, 3) float32 image of linear radiance, row 0 at the top. ``output``:
        ``color`` (the sum of the next three), ``direct`` (emission and direct light with
        shadows), ``indirect_diffuse``, ``indirect_specular`` (reflected cone-traced light),
        ``ao`` (ambient occlusion, 1 = open), ``albedo`` or ``normal`` (world space).
        ``supersample`` k (1 to 4) renders k x k samples per pixel and averages them (box filter,
        as a path tracer's pixels are): anti-aliased edges for up to k^2 the frame's cost (less
        where the automatic indirect step already spaces the cones by the frame's size)."""
        if output not in OUTPUTS:
            raise ArgumentError(f"output must be one of {', '.join(OUTPUTS)}, not {output!r}")
        return self._render(width, height, camera, supersample, [output])[output]

    def set_options(self, progress=None, **changes) -> None:
        """Changes the renderer's settings in place, by the constructor's names (``levels``,
        ``shadow_size``, ``radiance_filter``, ``bounces``, ``cones``, ``origin``, ``size``). Cone
        and filter settings re-run the light pass over the kept octree; a new grid (``levels``,
        ``origin``, ``size``) builds the octree again, as a new renderer of the scene as posed now
        would, and is refused for a renderer over a loaded file. A refused change leaves every
        setting as it was."""
        names = [f.name for f in fields(_Settings)]
        unknown = sorted(set(changes) - set(names))
        if unknown:
            raise ArgumentError(f"set_options takes {', '.join(names)}, not {', '.join(unknown)}")
        changes = {name: _setting(name, value) for name, value in changes.items()}
        settings = replace(_Settings(**{n: getattr(self, n) for n in names}), **changes)
        self._inner.set_options(settings, progress)  # checks every value
        for name, value in changes.items():
            setattr(self, name, value)

    def _take_options(self) -> None:
        """Takes the settings the core holds now (the viewer's panel and keys change them)."""
        o = self._inner.options
        self.levels, self.shadow_size = o["levels"], o["shadow_size"]
        self.radiance_filter, self.bounces = o["radiance_filter"], o["bounces"]
        cones = {f.name: o[f.name] for f in fields(ConeOptions)}

        def same(mine, core):  # the core holds floats as f32
            return np.float32(mine) == np.float32(core) if isinstance(core, float) else mine == core

        if not all(same(getattr(self.cones, n), v) for n, v in cones.items()):
            self.cones = ConeOptions(**cones)

    def set_lights(self, lights: list[Light]) -> None:
        """Replaces the lights and re-runs the light and filtering passes (the octree stays)."""
        if not isinstance(lights, (list, tuple)):
            raise ArgumentError(f"lights must be a list of svo.Light, not {type(lights).__name__}")
        bad = [type(li).__name__ for li in lights if not isinstance(li, Light)]
        if bad:
            raise ArgumentError(f"lights must be svo.Light objects, not {', '.join(bad)}")
        scene = self.scene.with_lights(lights)
        self._inner.set_lights(scene.lights)
        self.scene = scene

    def set_transform(self, part: str | int, transform) -> None:
        """Places the dynamic part ``part`` (its name or index) by ``transform`` (4x4, column
        vectors, as :meth:`Scene.add_mesh`); the next frame shows it."""
        t = _transform(transform, dynamic=True)
        self._inner.set_transform(part, t)  # refuses unknown and static parts
        names = [n for n, _ in self._inner.parts]
        i = names.index(part) if isinstance(part, str) else int(part)
        parts = list(self.scene.parts)  # the caller's scene is left as it was
        parts[i] = replace(parts[i], transform=t)
        self.scene = replace(self.scene, parts=parts)

    def add_part(self, mesh: Mesh, transform=None, material: Material | None = None, name: str | None = None) -> int:
        """Adds a dynamic part (as :meth:`Scene.add_mesh` with ``dynamic=True``); its index."""
        part = _part(mesh, transform, material, True, name)
        index = self._inner.add_part(part.mesh, part.transform, part.material, name)
        self.scene = replace(self.scene, parts=[*self.scene.parts, part])
        return index

    def remove_part(self, part: str | int) -> None:
        """Removes the dynamic part ``part`` (its name or index); later parts move down one index."""
        before = [n for n, _ in self._inner.parts]
        self._inner.remove_part(part)  # refuses unknown and static parts
        parts = list(self.scene.parts)
        del parts[before.index(part) if isinstance(part, str) else int(part)]
        self.scene = replace(self.scene, parts=parts)

    def set_time(self, t: float) -> None:
        """Poses the scene at ``t`` seconds of its glTF animations (every clip playing; before a
        channel's first keyframe it holds its first value, after its last its last): animated
        parts move (the next frame updates them), animated lights and the camera follow their
        nodes; :attr:`scene` is posed too."""
        self._inner.set_time(_number(t, "t"))
        pose = self._inner.pose()
        parts = list(self.scene.parts)
        for i, (name, _) in enumerate(self._inner.parts):
            t4 = np.asarray(pose["transforms"][name], np.float64)
            if not np.array_equal(t4, parts[i].transform):
                parts[i] = replace(parts[i], transform=t4)
        lights = [replace(li, position=p, direction=d) for li, (p, d) in zip(self.scene.lights, pose["lights"])]
        camera = self.scene.camera
        if pose["camera"] is not None and camera is not None:
            eye, target, up, fov = pose["camera"]
            camera = Camera(eye, target, up, fov)
        self.scene = replace(self.scene, parts=parts, lights=lights, camera=camera)

    def update(self, progress=None) -> None:
        """Brings the octree and the light up to the dynamic parts now (:meth:`render` does it
        where they changed): their voxels into the kept static ones, the light pass again."""
        self._inner.update(progress)

    @property
    def parts(self) -> list[tuple[str, bool]]:
        """The scene's parts as ``(name, dynamic)``, by index."""
        return list(self._inner.parts)

    @property
    def update_timings(self) -> dict[str, float]:
        """Wall milliseconds of the last :meth:`update`'s stages: ``octree`` (the dynamic parts
        voxelized into the static voxels and the octree's values finished), ``light`` (geometry
        and the light pass), ``static_octree`` where the static parts were voxelized first, and
        ``update`` (all of it)."""
        return dict(self._inner.update_timings)

    @property
    def timings(self) -> dict[str, float]:
        """GPU milliseconds by pass: ``shadow``, ``inject``, ``filter``, ``bounce`` (the last light pass),
        ``gbuffer``, ``diffuse`` (the sparse indirect samples' cones), ``shade`` (direct light,
        upsampling), ``edges`` (the cones of pixels no sample agrees with), ``specular`` (the
        specular cones of glossy pixels not upsampled; the last frame), ``light_total``,
        ``frame_total``."""
        return dict(self._inner.timings)

    @property
    def octree(self) -> dict:
        """The octree's ``levels``, ``origin``, ``size``, ``level_nodes``, ``memory_bytes`` and
        build ``timings``, with the dynamic parts as they are now (an :meth:`update` first)."""
        self._inner.update(None)
        return dict(self._inner.octree_info)

    @property
    def texture_memory_bytes(self) -> int:
        """Bytes of GPU memory the materials' textures take (their atlas, mip levels included)."""
        return int(self._inner.texture_bytes)


def _check_size(width, height) -> None:
    if int(width) < 1 or int(height) < 1:
        raise ArgumentError(f"image size must be positive, not {width}x{height}")


MAX_SUPERSAMPLE = 4


def _check_supersample(k) -> int:
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k <= MAX_SUPERSAMPLE:
        raise ArgumentError(f"supersample must be an integer from 1 to {MAX_SUPERSAMPLE}, not {k!r}")
    return int(k)


def _downsample(img: np.ndarray, k: int, name: str) -> np.ndarray:
    """The mean of each k x k block; normals renormalized (where any sample hit a surface)."""
    h, w = img.shape[0] // k, img.shape[1] // k
    out = img.reshape(h, k, w, k, -1).mean(axis=(1, 3), dtype=np.float64)
    if name == "normal":
        length = np.linalg.norm(out, axis=-1, keepdims=True)
        out = np.divide(out, length, out=np.zeros_like(out), where=length > 1e-6)
    return out.astype(np.float32)


def render(
    scene: Scene,
    width: int = 512,
    height: int = 512,
    camera: Camera | None = None,
    output: str = "color",
    levels: int = _DEFAULTS["levels"],
    supersample: int = 1,
    **kwargs,
) -> np.ndarray:
    """One-call form of :class:`Renderer`: builds and renders one frame (``supersample`` as in
    :meth:`Renderer.render`; other keywords go to :class:`Renderer`)."""
    return Renderer(scene, levels=levels, **kwargs).render(width, height, camera, output, supersample=supersample)


__all__ = ["ConeOptions", "LIGHT_KINDS", "OUTPUTS", "RADIANCE_FILTERS", "Renderer", "render"]
