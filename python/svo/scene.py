"""Scenes to render: meshes with transforms and materials, punctual lights and a camera, built in
Python or loaded from glTF 2.0 / GLB or OBJ + MTL, and the built-in Cornell box.

Units (see the README): linear radiance; a point or spot light's ``intensity`` is radiant
intensity (W/sr), so a facing Lambertian surface of albedo rho at distance d has the radiance
rho * I / (pi * d^2); a directional light's ``intensity`` is the irradiance (W/m^2) it gives a
surface facing it.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from . import _svo
from ._args import number as _number
from ._args import vec3 as _vec3
from .errors import ArgumentError, FileError
from .mesh import Mesh, _mesh_of, load_mesh
from .texture import Texture, _texture

Vec3 = tuple[float, float, float]
LIGHT_KINDS = tuple(_svo.LIGHT_KINDS)


ALPHA_MODES = ("opaque", "mask", "blend")


@dataclass(frozen=True)
class Material:
    """glTF's metallic-roughness model: ``base_color`` (linear RGB, multiplies the mesh's vertex
    colours), ``metallic`` and ``roughness`` in [0, 1], ``specular`` in [0, 1] (dielectric
    reflectance F0 = 0.08 * specular; glTF's 0.04 is 0.5, 0 is a pure Lambertian surface),
    ``emissive`` radiance (linear RGB, W/(sr m^2)) and ``double_sided`` (False: the camera does
    not see the surface from behind, as glTF's ``doubleSided: false``; its shadows and voxels
    stay two-sided).

    Maps (:class:`Texture`, each multiplying its factor as glTF says, sampled per pixel by the
    camera; the voxels take them per voxel fragment too: the base colour darkened by the metallic map
    texel by texel, where both read the same UVs, else by its value at the vertices, and the emissive
    map):
    ``base_color_texture`` (sRGB RGBA), ``metallic_roughness_texture`` (roughness in green,
    metallic in blue), ``normal_texture`` (tangent space, xy scaled by ``normal_scale``),
    ``occlusion_texture`` (red; darkens indirect light, by ``occlusion_strength``) and
    ``emissive_texture`` (sRGB). ``alpha`` is the base colour's alpha factor; ``alpha_mode``:
    ``"opaque"`` (alpha ignored), ``"mask"`` (texels below ``alpha_cutoff`` are holes for the
    camera) or ``"blend"`` (the camera keeps a pixel with probability alpha: screen-door
    transparency, the approximation a deferred renderer makes). ``unlit``
    (KHR_materials_unlit): the surface shows its base colour as it is, and glows with it into
    the indirect light."""

    base_color: Vec3 = (0.8, 0.8, 0.8)
    metallic: float = 0.0
    roughness: float = 0.5
    specular: float = 0.5
    emissive: Vec3 = (0.0, 0.0, 0.0)
    double_sided: bool = True
    base_color_texture: Texture | None = None
    metallic_roughness_texture: Texture | None = None
    normal_texture: Texture | None = None
    occlusion_texture: Texture | None = None
    emissive_texture: Texture | None = None
    normal_scale: float = 1.0
    occlusion_strength: float = 1.0
    alpha: float = 1.0
    alpha_mode: str = "opaque"
    alpha_cutoff: float = 0.5
    unlit: bool = False

    def __post_init__(self):
        for flag in ("double_sided", "unlit"):
            value = getattr(self, flag)
            if not isinstance(value, (bool, np.bool_)):
                raise ArgumentError(f"{flag} must be True or False, not {value!r}")
            object.__setattr__(self, flag, bool(value))
        object.__setattr__(self, "base_color", _vec3(self.base_color, "base_color"))
        object.__setattr__(self, "emissive", _vec3(self.emissive, "emissive"))
        for name in (
            "metallic",
            "roughness",
            "specular",
            "normal_scale",
            "occlusion_strength",
            "alpha",
            "alpha_cutoff",
        ):
            object.__setattr__(self, name, _number(getattr(self, name), name))
        for name in ("base_color", "metallic_roughness", "normal", "occlusion", "emissive"):
            key = f"{name}_texture"
            object.__setattr__(self, key, _texture(getattr(self, key), key))
        if self.alpha_mode not in ALPHA_MODES:
            raise ArgumentError(f"alpha_mode must be one of {', '.join(ALPHA_MODES)}, not {self.alpha_mode!r}")
        _svo.check_material(self)

    @classmethod
    def diffuse(cls, rgb: Vec3) -> Material:
        """A pure Lambertian surface of albedo ``rgb``."""
        return cls(base_color=rgb, roughness=1.0, specular=0.0)


@dataclass(frozen=True)
class Environment:
    """The sky: radiance ``color`` times ``intensity`` (linear RGB, W/(sr m^2)) from every
    direction, times an equirectangular image's where ``path`` names one (see :meth:`load`). It
    is the background, and the cones gather it where they leave the scene without meeting a
    surface, so an open scene is lit by its sky (in the ``indirect_diffuse`` and
    ``indirect_specular`` outputs; the background is ``direct``) and a closed room is not.
    ``sun``: the map's sun is taken out of it as a directional light with shadows (see
    :meth:`load`)."""

    color: Vec3 = (1.0, 1.0, 1.0)
    intensity: float = 1.0
    path: str | None = None
    rotation: float = 0.0
    sun: bool = False

    def __post_init__(self):
        object.__setattr__(self, "color", _vec3(self.color, "color"))
        object.__setattr__(self, "intensity", _number(self.intensity, "intensity"))
        object.__setattr__(self, "rotation", _number(self.rotation, "rotation"))
        if not isinstance(self.sun, (bool, np.bool_)):
            raise ArgumentError(f"sun must be True or False, not {self.sun!r}")
        object.__setattr__(self, "sun", bool(self.sun))
        if self.path is not None:
            if not isinstance(self.path, (str, os.PathLike)):
                raise ArgumentError(f"path must be a file path, not {type(self.path).__name__}")
            object.__setattr__(self, "path", os.fspath(self.path))
        _svo.check_environment(self)

    @classmethod
    def load(
        cls,
        path: str | os.PathLike,
        intensity: float = 1.0,
        rotation: float = 0.0,
        color: Vec3 = (1.0, 1.0, 1.0),
        sun: bool = False,
    ) -> Environment:
        """The sky of an equirectangular HDR image (``.hdr`` or ``.exr``, linear RGB): its top row
        looks up (+y), its left column along -z, and its columns turn through +x (as Mitsuba's
        ``envmap`` reads it); ``rotation`` turns it by that many degrees about +y (right-handed,
        as Mitsuba's ``rotate``). The cones
        read it box-filtered to their aperture (a mip chain).

        ``sun=True`` takes the map's sun out as a directional light with shadow maps, the last of
        the renderer's lights, where the cones would under-sample a small, bright source: the
        brightest texel and those within 10 degrees of it brighter than the geometric mean of its
        radiance and the map's mean are clamped to that level, and the light they lose (over their
        solid angle) is the sun's irradiance, from their mean direction. A map whose brightest
        texel is under 16 times its mean has no sun (ArgumentError)."""
        return cls(color=color, intensity=intensity, path=os.fspath(path), rotation=rotation, sun=sun)

    @property
    def radiance(self) -> Vec3:
        """``color`` times ``intensity``."""
        return tuple(c * self.intensity for c in self.color)


@dataclass(frozen=True)
class Light:
    """A punctual light (glTF KHR_lights_punctual): ``kind`` is ``point``, ``spot`` or
    ``directional``; ``direction`` is where the light travels (spot, directional); spot cones are
    half-angles in radians with glTF's smooth falloff between them; ``range`` > 0 fades the light
    out before that distance as glTF recommends (0: no limit)."""

    kind: str = "point"
    intensity: float = 1.0
    color: Vec3 = (1.0, 1.0, 1.0)
    position: Vec3 = (0.0, 0.0, 0.0)
    direction: Vec3 = (0.0, -1.0, 0.0)
    inner_cone: float = 0.0
    outer_cone: float = math.pi / 4
    range: float = 0.0

    def __post_init__(self):
        if not isinstance(self.kind, str):
            raise ArgumentError(f"light kind must be one of {', '.join(LIGHT_KINDS)}, not {self.kind!r}")
        for name in ("color", "position", "direction"):
            object.__setattr__(self, name, _vec3(getattr(self, name), name))
        for name in ("intensity", "inner_cone", "outer_cone", "range"):
            object.__setattr__(self, name, _number(getattr(self, name), name))
        _svo.check_light(self)


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: ``eye`` looks at ``target``; ``fov`` is the vertical field of view in
    degrees."""

    eye: Vec3
    target: Vec3
    up: Vec3 = (0.0, 1.0, 0.0)
    fov: float = 45.0

    def __post_init__(self):
        for name in ("eye", "target", "up"):
            object.__setattr__(self, name, _vec3(getattr(self, name), name))
        object.__setattr__(self, "fov", _number(self.fov, "fov"))
        _svo.check_camera(self)


@dataclass(frozen=True)
class Part:
    """One mesh of a scene, in world space once ``transform`` (4x4, column vectors) is applied;
    a ``dynamic`` part may move (:meth:`svo.Renderer.set_transform`); ``name`` addresses it
    (None: ``part<index>``)."""

    mesh: Mesh
    transform: np.ndarray
    material: Material
    dynamic: bool = False
    name: str | None = None

    def world_vertices(self) -> np.ndarray:
        v = self.mesh.vertices.astype(np.float64)
        t = self.transform
        return (v @ t[:3, :3].T + t[:3, 3]).astype(np.float32)


def _transform(m, dynamic: bool = False) -> np.ndarray:
    """``m`` as a (4, 4) float64 array, checked as the core will: finite; a dynamic part's also
    affine and invertible (it is placed again from its own vertices)."""
    if m is None:
        return np.eye(4)
    try:
        t = np.ascontiguousarray(m, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ArgumentError(f"transform must be a 4x4 matrix of numbers: {e}") from None
    if t.shape != (4, 4):
        raise ArgumentError(f"transform must be a 4x4 matrix, not shape {t.shape}")
    (_svo.check_pose if dynamic else _svo.check_transform)(t)
    return t


@dataclass
class Scene:
    """Meshes with materials, lights and a camera. Build one with :meth:`add_mesh`,
    :meth:`add_light` and :attr:`camera`, load one with :func:`load_scene`, or start from
    :meth:`cornell_box`. ``environment`` is the sky (an :class:`svo.Environment`; None: black).
    ``cameras`` are a loaded file's cameras in its order (the first is ``camera`` as loaded; the
    viewer's C key steps through them).
    ``animation`` holds a loaded glTF file's animations (opaque; see :attr:`animations` and
    :meth:`svo.Renderer.set_time`)."""

    parts: list[Part] = field(default_factory=list)
    lights: list[Light] = field(default_factory=list)
    camera: Camera | None = None
    environment: Environment | None = None
    animation: _svo.Animations | None = field(default=None, repr=False)
    cameras: list[Camera] = field(default_factory=list)

    @property
    def animations(self) -> list[tuple[str, float]]:
        """The glTF animations as (name, duration in seconds); :meth:`svo.Renderer.set_time`
        plays them all."""
        return [] if self.animation is None else list(self.animation.clips)

    def build_octree(
        self,
        levels: int,
        out: str | os.PathLike,
        *,
        tile_levels: int | None = None,
        memory_limit: int | str | None = None,
        origin=None,
        size: float | None = None,
        progress=None,
    ):
        """Builds the octree a :class:`svo.Renderer` of this scene voxelizes (every part's
        triangles, coloured by their diffuse albedo) tile by tile into the file ``out``, on the
        grid the renderer would use with the same ``levels``, ``origin`` and ``size``; tiles of
        ``2**tile_levels`` voxels or the largest whose build fits ``memory_limit`` (as
        :func:`svo.build_octree` with ``out=``). ``svo.Renderer(scene, octree=out)`` then renders
        over it without voxelizing again. Returns the :class:`svo.OctreeFile`."""
        from .tiled import OctreeFile, _levels_arg, parse_bytes

        levels = _levels_arg(levels, "levels")
        if (tile_levels is None) == (memory_limit is None):
            from .errors import ArgumentError

            raise ArgumentError("give tile_levels or memory_limit (one of them)")
        tile_levels = None if tile_levels is None else _levels_arg(tile_levels, "tile_levels")
        limit = None if memory_limit is None else parse_bytes(memory_limit)
        origin = None if origin is None else _vec3(origin, "origin")
        size = None if size is None else _number(size, "size")
        info = _svo.build_scene_tiled(self, levels, origin, size, tile_levels, limit, Path(out), progress)
        return OctreeFile._of(info)

    def add_mesh(
        self,
        mesh: Mesh,
        transform=None,
        material: Material | None = None,
        *,
        dynamic: bool = False,
        name: str | None = None,
    ) -> Scene:
        """Adds ``mesh`` (a :class:`svo.Mesh`) placed by ``transform`` (4x4, column vectors) with
        ``material``. A ``dynamic`` part may move, be removed, or come later, in a
        :class:`svo.Renderer` without rebuilding the rest (static is the default). ``name`` (each
        part its own; None: ``part<index>``) or the index addresses the part."""
        self.parts.append(_part(mesh, transform, material, dynamic, name))
        return self

    def add_light(self, light: Light) -> Scene:
        if not isinstance(light, Light):
            raise ArgumentError(f"add_light needs an svo.Light, not {type(light).__name__}")
        self.lights.append(light)
        return self

    def bounds(self) -> np.ndarray:
        """(2, 3) world-space box of every part."""
        if not self.parts:
            raise ArgumentError("the scene has no meshes: add one with Scene.add_mesh")
        v = np.concatenate([p.world_vertices() for p in self.parts])
        return np.stack([v.min(axis=0), v.max(axis=0)])

    def default_camera(self) -> Camera:
        """The scene's camera, or one looking at its centre from the front, above and right; where
        the scene is enclosed (from there its surfaces hide its centre, below the centre is a
        floor and around the point a quarter of the way up from it walls face inwards on at
        least 6 of 8 sides: a room, a courtyard), one standing at that point instead, looking
        along the scene's longer horizontal side."""
        if self.camera is not None:
            return self.camera
        lo, hi = self.bounds()
        centre = (lo + hi) / 2
        radius = float(np.linalg.norm(hi - lo)) / 2
        d = np.array([0.55, 0.45, 0.75]) / np.linalg.norm([0.55, 0.45, 0.75])
        fov = 40.0
        eye = centre + d * radius / math.sin(math.radians(fov / 2))
        inside = self._inside_view(lo, hi, eye)
        return inside or Camera(tuple(eye), tuple(centre), fov=fov)

    def _inside_view(self, lo: np.ndarray, hi: np.ndarray, outside: np.ndarray) -> Camera | None:
        """The view from inside an enclosed scene (see :meth:`default_camera`), else None."""
        tris = np.concatenate([p.world_vertices()[p.mesh.faces] for p in self.parts]).astype(np.float64)
        centre = (lo + hi) / 2
        to_centre = float(np.linalg.norm(centre - outside))
        if _first_hit(tris, outside, (centre - outside) / to_centre)[0] >= to_centre:
            return None  # the outside view sees the centre
        floor, facing = _first_hit(tris, centre, np.array([0.0, -1.0, 0.0]))
        if not (math.isfinite(floor) and facing[1] > 0.7):
            return None
        eye = centre.copy()
        eye[1] = centre[1] - floor + 0.25 * (hi[1] - lo[1])
        walls = 0
        for k in range(8):
            a = k * math.pi / 4
            t, n = _first_hit(tris, eye, np.array([math.cos(a), 0.0, math.sin(a)]))
            walls += math.isfinite(t) and (n[0] * math.cos(a) + n[2] * math.sin(a)) < 0
        if walls < 6:
            return None
        along = np.zeros(3)
        along[0 if hi[0] - lo[0] >= hi[2] - lo[2] else 2] = 1.0
        return Camera(tuple(eye), tuple(eye + along), fov=60.0)

    def triangle_count(self) -> int:
        return sum(len(p.mesh) for p in self.parts)

    @classmethod
    def cornell_box(cls, mesh: Mesh | str | os.PathLike | None = "bunny", light: str = "point") -> Scene:
        """The classic box, 2 units a side, open at the front (+z): white floor, ceiling and back
        wall, red left and green right wall (Mitsuba's cbox albedos), a glossy ``mesh`` standing
        on the floor (``"bunny"``: the shared Stanford bunny; a path or :class:`svo.Mesh`; None:
        none), and a ``light`` under the ceiling (``"point"``, or ``"spot"`` pointing down)."""
        white, red, green = (0.725, 0.71, 0.68), (0.63, 0.065, 0.05), (0.14, 0.45, 0.091)
        quads = {  # corners counter-clockwise seen from inside the box
            "floor": ([(-1, 0, -1), (-1, 0, 1), (1, 0, 1), (1, 0, -1)], white),
            "ceiling": ([(-1, 2, -1), (1, 2, -1), (1, 2, 1), (-1, 2, 1)], white),
            "back": ([(-1, 0, -1), (1, 0, -1), (1, 2, -1), (-1, 2, -1)], white),
            "left": ([(-1, 0, -1), (-1, 2, -1), (-1, 2, 1), (-1, 0, 1)], red),
            "right": ([(1, 0, -1), (1, 0, 1), (1, 2, 1), (1, 2, -1)], green),
        }
        scene = cls()
        for corners, rgb in quads.values():
            scene.add_mesh(Mesh(np.array(corners, np.float32), [[0, 1, 2], [0, 2, 3]]), material=Material.diffuse(rgb))
        if mesh is not None:
            if isinstance(mesh, str) and mesh == "bunny":
                mesh = _bunny()
            elif not isinstance(mesh, Mesh):
                mesh = load_mesh(mesh)
            scene.add_mesh(mesh, _fit_on_floor(mesh, height=0.9), Material((0.8, 0.8, 0.8), roughness=0.35))
        if light == "point":
            scene.add_light(Light("point", intensity=6.0, position=(0.0, 1.75, 0.0)))
        elif light == "spot":
            scene.add_light(Light("spot", intensity=8.0, position=(0.0, 1.95, 0.0), inner_cone=0.6, outer_cone=1.1))
        else:
            raise ArgumentError(f"cornell_box light must be 'point' or 'spot', not {light!r}")
        scene.camera = Camera((0.0, 1.0, 3.9), (0.0, 1.0, 0.0), fov=37.0)
        return scene

    def with_lights(self, lights: list[Light]) -> Scene:
        """A copy of the scene with other lights (the meshes are shared)."""
        return replace(self, parts=list(self.parts), lights=list(lights))


def _fit_on_floor(mesh: Mesh, height: float) -> np.ndarray:
    """A transform scaling ``mesh`` to ``height`` and standing it on y = 0, centred in x and z,
    turned a little towards the camera."""
    lo, hi = mesh.bounds
    s = height / float(max(hi - lo))
    c = (lo + hi) / 2
    a = math.radians(-25.0)
    rot = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    t = np.eye(4)
    t[:3, :3] = rot * s
    t[:3, 3] = -(rot @ np.array([c[0], lo[1], c[2]])) * s + np.array([0.15, 0.0, -0.1])
    return t


def _part(mesh, transform, material, dynamic, name) -> Part:
    """A checked :class:`Part`."""
    if not isinstance(mesh, Mesh):
        raise ArgumentError(f"a part needs an svo.Mesh, not {type(mesh).__name__}")
    if material is not None and not isinstance(material, Material):
        raise ArgumentError(f"material must be an svo.Material, not {type(material).__name__}")
    if not isinstance(dynamic, bool):
        raise ArgumentError(f"dynamic must be True or False, not {dynamic!r}")
    if name is not None and not isinstance(name, str):
        raise ArgumentError(f"name must be a string or None, not {type(name).__name__}")
    return Part(mesh, _transform(transform, dynamic), material or Material(), dynamic, name)


def _bunny() -> Mesh:
    """The shared Stanford bunny, or (without the shared data) a sphere on a rounded box."""
    try:
        return load_mesh(shared_data() / "bunny" / "stanford-bunny.obj")
    except FileError:
        import trimesh

        sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.5)
        sphere.apply_translation((0, 1.2, 0))
        box = trimesh.creation.box((1.2, 0.7, 1.2))
        box.apply_translation((0, 0.35, 0))
        return Mesh.from_trimesh(trimesh.util.concatenate([sphere, box]))


def _first_hit(tris: np.ndarray, origin: np.ndarray, direction: np.ndarray) -> tuple[float, np.ndarray]:
    """The distance along the ray (unit ``direction``) to the nearest of ``tris`` (Moller-Trumbore,
    double precision) and that triangle's unit normal (counter-clockwise); inf and zero where it
    meets none."""
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    e1, e2 = b - a, c - a
    p = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origin - a
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ direction) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9)
    if not hit.any():
        return math.inf, np.zeros(3)
    i = int(np.flatnonzero(hit)[np.argmin(t[hit])])
    n = np.cross(e1[i], e2[i])
    return float(t[i]), n / max(float(np.linalg.norm(n)), 1e-300)


def shared_data() -> Path:
    """The shared test data folder: ``SVO_DATA``, or ``shared/data`` beside the checkout (found
    from this file, for an editable install, or from the working directory)."""
    env = os.environ.get("SVO_DATA")
    candidates = [Path(env)] if env else []
    for start in (Path(__file__).resolve(), Path.cwd().resolve() / "_"):
        candidates += [p / "shared" / "data" for p in start.parents]
    for c in candidates:
        if (c / "bunny").is_dir():
            return c
    raise FileError("the shared data folder (../shared/data) was not found: set SVO_DATA to it")


def load_scene(path: str | os.PathLike) -> Scene:
    """Loads a glTF 2.0 / GLB scene (meshes with their node transforms, metallic-roughness
    materials, emission, cameras, KHR_lights_punctual lights; the extensions it reads are
    ``svo._svo.GLTF_EXTENSIONS``, also in ``svo info``: one a file only uses is left out with a
    warning naming it, one it requires raises FormatError) or an OBJ + MTL file (Kd, Ke).
    Materials are per primitive: ``NORMAL`` attributes are the shading normals (interpolated; a
    primitive without them is shaded flat), the material's five textures (with their samplers,
    ``TEXCOORD_0``/``_1`` and KHR_texture_transform) are :class:`Texture` maps sampled per pixel,
    normal maps in the ``TANGENT`` frame (generated the MikkTSpace way where absent), alpha modes
    and KHR_materials_unlit as glTF says. Parts are named by their glTF nodes (``#k`` for a mesh's
    k-th primitive where it has several, ``~n`` where a name repeats). Animated nodes (translation,
    rotation and scale channels; STEP, LINEAR and CUBICSPLINE samplers) make their meshes dynamic
    parts and move their lights and camera (:meth:`svo.Renderer.set_time`); skins and morph
    targets are not animated: those meshes keep their rest pose."""
    p = Path(path)
    raw = _svo.load_scene(str(p))
    scene = Scene()
    for mesh_kw, material, name, transform, dynamic in raw["parts"]:
        maps = {k: Texture(**v) for k, v in material.items() if k.endswith("_texture")}
        scene.add_mesh(_mesh_of(mesh_kw), transform, Material(**{**material, **maps}), dynamic=dynamic, name=name)
    for light in raw["lights"]:
        scene.add_light(Light(**light))
    if raw["camera"] is not None:
        scene.camera = Camera(**raw["camera"])
    scene.cameras = [Camera(**c) for c in raw["cameras"]]
    scene.animation = raw["animation"]
    for message in raw["warnings"]:
        warnings.warn(message, stacklevel=2)
    return scene
