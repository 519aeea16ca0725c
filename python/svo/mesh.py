"""Triangle meshes: numpy in, validated, and loading from files through trimesh (OBJ, PLY, STL,
OFF) or svo's Rust glTF loader (glTF, GLB)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import _svo
from .errors import FileError, FormatError, MeshError

GLTF_SUFFIXES = (".gltf", ".glb")


def _rgba8(colors: np.ndarray, n: int) -> np.ndarray:
    c = np.asarray(colors)
    if c.ndim != 2 or c.shape[0] != n or c.shape[1] not in (3, 4):
        raise MeshError(f"colors must have shape ({n}, 3) or ({n}, 4), one per vertex, not {c.shape}")
    if c.dtype == np.uint8:
        out = c
    elif np.issubdtype(c.dtype, np.floating):
        if not np.all(np.isfinite(c)):
            raise MeshError("colors contain NaN or infinite values")
        out = np.round(np.clip(c, 0.0, 1.0) * 255.0).astype(np.uint8)
    elif np.issubdtype(c.dtype, np.integer):
        if c.min(initial=0) < 0 or c.max(initial=0) > 255:
            raise MeshError("integer colors must lie in 0..255")
        out = c.astype(np.uint8)
    else:
        raise MeshError(f"colors must be uint8 (0..255) or float (0..1), not {c.dtype}")
    if out.shape[1] == 3:
        out = np.concatenate([out, np.full((n, 1), 255, np.uint8)], axis=1)
    return np.ascontiguousarray(out)


def _per_vertex(values, n: int, width: int, what: str) -> np.ndarray | None:
    """An optional (n, width) finite float32 attribute, one row per vertex."""
    if values is None:
        return None
    a = np.asarray(values)
    if a.shape != (n, width) or not np.issubdtype(a.dtype, np.number):
        raise MeshError(f"{what}s must have shape ({n}, {width}), one per vertex, not {a.shape}")
    out = np.ascontiguousarray(a, dtype=np.float32)
    if not np.all(np.isfinite(out)):
        bad = int(np.flatnonzero(~np.isfinite(out).all(axis=1))[0])
        raise MeshError(f"{what} {bad} is not finite ({a[bad]}): fix it or give no {what}s")
    return out


def _textures(texture, index, n: int) -> tuple[list, np.ndarray | None]:
    """The mesh's textures and each vertex's index among them (-1: none)."""
    from .texture import Texture

    if texture is None:
        if index is not None:
            raise MeshError("texture_index needs textures: pass texture= as well")
        return [], None
    textures = [texture] if isinstance(texture, Texture) else list(texture)
    if not all(isinstance(t, Texture) for t in textures):
        raise MeshError("texture must be an svo.Texture or a list of them")
    if any(t.uv_set != 0 or t.transform is not None for t in textures):
        raise MeshError("a mesh's textures read its uvs as they are: map the uvs instead of giving uv_set or transform")
    if index is None:
        if len(textures) != 1:
            raise MeshError("several textures need texture_index: one index per vertex")
        return textures, np.zeros(n, np.int32)
    k = np.asarray(index)
    if (
        k.shape != (n,)
        or not np.issubdtype(k.dtype, np.integer)
        or k.min(initial=0) < -1
        or k.max(initial=-1) >= len(textures)
    ):
        raise MeshError(f"texture_index must be ({n},) integers in -1..{len(textures) - 1}, one per vertex")
    return textures, np.ascontiguousarray(k, dtype=np.int32)


class Mesh:
    """An indexed triangle mesh.

    ``vertices``: (N, 3) float (stored as float32); ``faces``: (M, 3) integer indices into
    ``vertices``; ``colors``: optional (N, 3|4) per-vertex colours, uint8 0..255 or float 0..1,
    linear RGB(A); ``normals``: optional (N, 3) per-vertex shading normals, which the renderer
    interpolates across each triangle (a triangle with a zero one is shaded flat, as is a mesh
    without them). Voxelization does not read them. ``uvs`` and ``uvs1``: optional (N, 2)
    texture coordinates (glTF's ``TEXCOORD_0`` and ``_1``: u to the right, v down from the
    image's top row) that the materials' textures are read at; ``tangents``: optional (N, 4)
    (glTF's ``TANGENT``: xyz along +u, w = +-1 the bitangent's sign) for normal maps (without
    them the renderer derives the frame from the UVs). ``texture``: an :class:`svo.Texture` (sRGB
    colour) that voxelization samples per voxel fragment at ``uvs``, multiplying the colours
    (filtered to the voxel's footprint; its alpha is the fragments' coverage), or a list of them
    with ``texture_index`` (N,) naming each vertex's (-1: none). ``alpha_cutoff``: optional (N,)
    per vertex, how voxelization reads alpha (glTF's alpha modes): above 0 a fragment whose alpha
    is below it is a hole (MASK), below 0 alpha is ignored (OPAQUE), 0 (the default) alpha is the
    voxels' coverage. In a :class:`svo.Scene` a mesh's single texture is its material's
    base-colour map.
    """

    def __init__(
        self,
        vertices,
        faces,
        colors=None,
        normals=None,
        uvs=None,
        uvs1=None,
        tangents=None,
        texture=None,
        texture_index=None,
        alpha_cutoff=None,
    ):
        v = np.asarray(vertices)
        if v.ndim != 2 or v.shape[1] != 3:
            raise MeshError(f"vertices must have shape (n, 3), not {v.shape}")
        if not (np.issubdtype(v.dtype, np.floating) or np.issubdtype(v.dtype, np.integer)):
            raise MeshError(f"vertices must be numbers, not {v.dtype}")
        f = np.asarray(faces)
        if f.size == 0:
            raise MeshError("the mesh has no triangles: pass at least one face")
        if f.ndim != 2 or f.shape[1] != 3:
            raise MeshError(f"faces must have shape (m, 3) (triangles), not {f.shape}")
        if not np.issubdtype(f.dtype, np.integer):
            raise MeshError(f"faces must be integer indices, not {f.dtype}")
        lo, hi = int(f.min()), int(f.max())
        if lo < 0 or hi >= len(v):
            raise MeshError(f"face indices span {lo}..{hi} but there are {len(v)} vertices: use 0..{len(v) - 1}")
        self.vertices = np.ascontiguousarray(v, dtype=np.float32)
        if not np.all(np.isfinite(self.vertices)):
            bad = int(np.flatnonzero(~np.isfinite(self.vertices).all(axis=1))[0])
            raise MeshError(f"vertex {bad} is not finite ({v[bad]}): remove or fix NaN/infinite vertices")
        self.faces = np.ascontiguousarray(f, dtype=np.uint32)
        self.colors = None if colors is None else _rgba8(colors, len(v))
        self.normals = _per_vertex(normals, len(v), 3, "normal")
        self.uvs = _per_vertex(uvs, len(v), 2, "uv")
        self.uvs1 = _per_vertex(uvs1, len(v), 2, "uvs1 entry")
        self.tangents = _per_vertex(tangents, len(v), 4, "tangent")
        self.textures, self.texture_index = _textures(texture, texture_index, len(v))
        self.alpha_cutoff = None
        if alpha_cutoff is not None:
            c = _per_vertex(np.asarray(alpha_cutoff, np.float32).reshape(-1, 1), len(v), 1, "alpha cutoff")
            if np.any(np.abs(c) > 1):
                raise MeshError("alpha cutoffs must be in [-1, 1]")
            self.alpha_cutoff = c[:, 0].copy()
        if self.textures and self.uvs is None:
            raise MeshError("a textured mesh needs uvs: give one (u, v) per vertex")

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3): lower and upper corner of the vertices the faces use."""
        used = self.vertices[self.faces.ravel()]
        return np.stack([used.min(axis=0), used.max(axis=0)])

    def __len__(self) -> int:
        return len(self.faces)

    def __repr__(self) -> str:
        colors, normals = self.colors is not None, self.normals is not None
        return f"Mesh({len(self.vertices)} vertices, {len(self.faces)} triangles, colors={colors}, normals={normals})"

    @classmethod
    def from_trimesh(cls, tm) -> Mesh:
        """Converts a ``trimesh.Trimesh``, keeping vertex, face or texture colours."""
        vertices, faces = np.asarray(tm.vertices), np.asarray(tm.faces)
        colors = None
        visual = getattr(tm, "visual", None)
        kind = getattr(visual, "kind", None)
        if kind == "texture":
            try:
                visual = visual.to_color()  # samples the base-colour texture at each vertex's UV
                kind = visual.kind
            except Exception:  # noqa: BLE001 - a material without a usable image keeps no colour
                kind = None
        if kind == "vertex":
            colors = np.asarray(visual.vertex_colors)
        elif kind == "face":
            # One vertex per face corner, so that each face keeps its own colour.
            vertices = vertices[faces.ravel()]
            colors = np.repeat(np.asarray(visual.face_colors), 3, axis=0)
            faces = np.arange(len(vertices)).reshape(-1, 3)
        return cls(vertices, faces, colors)


def _mesh_of(kw: dict) -> Mesh:
    """A mesh from the Rust loaders' keywords (textures as dicts of svo.Texture's)."""
    from .texture import Texture

    kw = dict(kw)
    textures = [Texture(**t) for t in kw.pop("textures", [])]
    return Mesh(**kw, texture=textures or None)


def load_mesh(path: str | os.PathLike) -> Mesh:
    """Reads OBJ (+ MTL) and glTF / GLB (svo's Rust loaders) or PLY, STL, OFF (trimesh) into a
    :class:`Mesh`.

    Scenes are flattened with their transforms; colours (linear) come from vertex or face colours
    and the material's diffuse / base colour; with svo's loaders its texture (glTF's base colour,
    OBJ's map_Kd) is the mesh's texture, which voxelization samples per voxel fragment (trimesh's
    formats: sampled at each vertex's UV).
    """
    p = Path(path)
    if not p.is_file():
        raise FileError(f"{p}: no such file")
    if not os.access(p, os.R_OK):
        raise FileError(f"{p}: not readable")
    if p.suffix.lower() in GLTF_SUFFIXES:
        return _mesh_of(_svo.load_gltf(str(p)))
    if p.suffix.lower() == ".obj":
        return _mesh_of(_svo.load_obj(str(p)))
    import trimesh

    try:
        loaded = trimesh.load(str(p), process=False)
    except Exception as e:  # noqa: BLE001 - trimesh raises many types for bad files
        raise FormatError(f"{p}: cannot read this mesh file ({type(e).__name__}: {e})") from e
    if isinstance(loaded, trimesh.Scene):
        parts = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh)]
        if not parts:
            raise FormatError(f"{p}: the file holds no triangle mesh")
        meshes = [Mesh.from_trimesh(g) for g in parts]
        return concatenate(meshes)
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise FormatError(f"{p}: the file holds no triangles")
    return Mesh.from_trimesh(loaded)


def concatenate(meshes: list[Mesh]) -> Mesh:
    """One mesh holding all of ``meshes`` (white where a part has no colours, flat where it has no
    normals, zero UVs and tangents where it has none)."""
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    vertices = np.concatenate([m.vertices for m in meshes])
    faces = np.concatenate([m.faces.astype(np.int64) + o for m, o in zip(meshes, offsets)])

    def joined(name: str, width: int, fill, dtype):
        if all(getattr(m, name) is None for m in meshes):
            return None
        return np.concatenate(
            [
                getattr(m, name) if getattr(m, name) is not None else np.full((len(m.vertices), width), fill, dtype)
                for m in meshes
            ]
        )

    # Each mesh's textures follow the earlier ones'.
    textures, index = [], None
    if any(m.textures for m in meshes):
        parts = []
        for m in meshes:
            k = m.texture_index if m.texture_index is not None else np.full(len(m.vertices), -1, np.int32)
            parts.append(np.where(k >= 0, k + len(textures), -1))
            textures += m.textures
        index = np.concatenate(parts)
    return Mesh(
        vertices,
        faces,
        joined("colors", 4, 255, np.uint8),
        joined("normals", 3, 0.0, np.float32),
        joined("uvs", 2, 0.0, np.float32),
        joined("uvs1", 2, 0.0, np.float32),
        joined("tangents", 4, 0.0, np.float32),
        texture=textures or None,
        texture_index=index,
        alpha_cutoff=None
        if all(m.alpha_cutoff is None for m in meshes)
        else np.concatenate(
            [m.alpha_cutoff if m.alpha_cutoff is not None else np.zeros(len(m.vertices)) for m in meshes]
        ),
    )


def demo_scene() -> Mesh:
    """The built-in scene: a red sphere, a gold torus and a blue box on a grey floor."""
    import trimesh.creation as tc

    def part(tm, rgb, offset):
        v = np.asarray(tm.vertices) + offset
        return Mesh(v, tm.faces, np.tile(np.array(rgb, np.uint8), (len(v), 1)))

    rot = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)
    torus = tc.torus(major_radius=0.55, minor_radius=0.18, major_sections=96, minor_sections=32)
    torus.vertices = torus.vertices @ rot.T
    box = tc.box(extents=(0.7, 0.7, 0.7))
    box.apply_transform(tc.tf.rotation_matrix(0.6, (0, 1, 0)))
    return concatenate(
        [
            part(tc.box(extents=(3.6, 0.1, 2.4)), (150, 150, 155), (0.0, -0.05, 0.0)),
            part(tc.icosphere(subdivisions=5, radius=0.5), (210, 40, 35), (-1.05, 0.5, 0.2)),
            part(torus, (225, 170, 40), (0.1, 0.75, -0.25)),
            part(box, (40, 90, 200), (1.15, 0.35, 0.3)),
        ]
    )
