//! Triangle meshes: positions, triangles and optional per-vertex colours and normals, validated
//! once.

pub(crate) mod gltf_load;
pub(crate) mod obj_load;
pub(crate) mod texture;

pub use texture::{Image, Mipmaps, Sampler, Texture, TextureSlot, Wrap, SLOTS, SRGB_SLOTS};

pub use gltf_load::{load_gltf, GLTF_EXTENSIONS};
pub use obj_load::load_obj;

use crate::error::{Result, SvoError};

/// Refuses a non-finite value of a per-vertex attribute.
fn finite<const N: usize>(values: Option<&[[f32; N]]>, what: &str) -> Result<()> {
    if let Some(i) = values.and_then(|v| v.iter().position(|x| !x.iter().all(|c| c.is_finite()))) {
        return Err(SvoError::InvalidMesh(format!(
            "{what} {i} is not finite ({:?}): fix it or give no {what}s",
            values.map(|v| v[i].to_vec()).unwrap_or_default()
        )));
    }
    Ok(())
}

/// An indexed triangle mesh. Colours are linear RGBA8 per vertex (white where absent). Normals
/// (per vertex, the file's shading normals) are what the renderer interpolates across a
/// triangle; where absent, or zero at a vertex, its triangles are shaded flat (glTF's rule).
/// `uvs` are the texture coordinate sets (glTF's `TEXCOORD_0` and `_1`; v = 0 at an image's top
/// row), `tangents` glTF's `TANGENT` (xyz along +u, w = +-1 the bitangent's sign) for normal maps.
/// `textures` are colour (sRGB) textures the voxelizer samples per voxel fragment at `uvs[0]`,
/// multiplying the colours: vertex v reads `textures[texture_of[v]]` (`NO_TEXTURE`: none); where
/// `alpha_cutoff[v]` is above 0 a fragment whose alpha is below it is a hole, where it is below 0
/// alpha is ignored (opaque: 1), and at 0 (the default) alpha is the fragment's coverage.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    pub positions: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
    pub colors: Option<Vec<[u8; 4]>>,
    pub normals: Option<Vec<[f32; 3]>>,
    pub uvs: [Option<Vec<[f32; 2]>>; 2],
    pub tangents: Option<Vec<[f32; 4]>>,
    pub textures: Vec<Texture>,
    pub texture_of: Option<Vec<u32>>,
    pub alpha_cutoff: Option<Vec<f32>>,
}

/// `Mesh::texture_of` where a vertex reads no texture.
pub const NO_TEXTURE: u32 = u32::MAX;

/// `mine` (of `n` vertices) followed by `other`'s `m`, filled with `fill` where one has none.
fn extend_attribute<T: Copy>(mine: &mut Option<Vec<T>>, other: &Option<Vec<T>>, n: usize, m: usize, fill: T) {
    if mine.is_some() || other.is_some() {
        let mine = mine.get_or_insert_with(|| vec![fill; n]);
        match other {
            Some(v) => mine.extend_from_slice(v),
            None => mine.extend(std::iter::repeat_n(fill, m)),
        }
    }
}

impl Mesh {
    /// Builds a mesh and checks it: finite vertices, indices in range, at least one triangle,
    /// one colour per vertex.
    pub fn new(positions: Vec<[f32; 3]>, triangles: Vec<[u32; 3]>, colors: Option<Vec<[u8; 4]>>) -> Result<Mesh> {
        let mesh = Mesh {
            positions,
            triangles,
            colors,
            ..Mesh::default()
        };
        mesh.validate()?;
        Ok(mesh)
    }

    pub fn validate(&self) -> Result<()> {
        if self.triangles.is_empty() {
            return Err(SvoError::InvalidMesh(
                "the mesh has no triangles: pass at least one face".into(),
            ));
        }
        if let Some(i) = self.positions.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(SvoError::InvalidMesh(format!(
                "vertex {i} is not finite ({:?}): remove or fix NaN/infinite vertices",
                self.positions[i]
            )));
        }
        let n = self.positions.len() as u64;
        if let Some((t, tri)) = self
            .triangles
            .iter()
            .enumerate()
            .find(|(_, t)| t.iter().any(|&i| i as u64 >= n))
        {
            return Err(SvoError::InvalidMesh(format!(
                "face {t} has indices {tri:?} but the mesh has only {n} vertices: indices must be in 0..{n}"
            )));
        }
        let per_vertex = |len: Option<usize>, what: &str| match len {
            Some(len) if len != self.positions.len() => Err(SvoError::InvalidMesh(format!(
                "{len} {what}s for {} vertices: give one {what} per vertex",
                self.positions.len()
            ))),
            _ => Ok(()),
        };
        per_vertex(self.colors.as_ref().map(Vec::len), "colour")?;
        per_vertex(self.normals.as_ref().map(Vec::len), "normal")?;
        per_vertex(self.uvs[0].as_ref().map(Vec::len), "uv")?;
        per_vertex(self.uvs[1].as_ref().map(Vec::len), "second-set uv")?;
        per_vertex(self.tangents.as_ref().map(Vec::len), "tangent")?;
        finite(self.normals.as_deref(), "normal")?;
        finite(self.uvs[0].as_deref(), "uv")?;
        finite(self.uvs[1].as_deref(), "second-set uv")?;
        finite(self.tangents.as_deref(), "tangent")?;
        per_vertex(self.texture_of.as_ref().map(Vec::len), "texture index")?;
        per_vertex(self.alpha_cutoff.as_ref().map(Vec::len), "alpha cutoff")?;
        let n = self.textures.len();
        if let Some((v, t)) = self
            .texture_of
            .iter()
            .flatten()
            .enumerate()
            .find(|(_, &t)| t != NO_TEXTURE && t as usize >= n)
        {
            return Err(SvoError::InvalidMesh(format!(
                "vertex {v} reads texture {t} but the mesh has {n}: texture indices must be in 0..{n} (or none)"
            )));
        }
        if self.texture_of.is_some() && self.uvs[0].is_none() {
            return Err(SvoError::InvalidMesh(
                "the mesh's vertices read textures but it has no uvs: give one uv per vertex".into(),
            ));
        }
        if let Some(i) = self
            .alpha_cutoff
            .iter()
            .flatten()
            .position(|c| !(-1.0..=1.0).contains(c))
        {
            return Err(SvoError::InvalidMesh(format!("alpha cutoff {i} must be in [-1, 1]")));
        }
        Ok(())
    }

    /// The vertex attributes of `range` (a part of this mesh) appended to `out`'s (which has
    /// each attribute this one has).
    pub(crate) fn copy_attributes(&self, range: std::ops::Range<usize>, out: &mut Mesh) {
        fn copy<T: Copy>(o: &mut Option<Vec<T>>, v: &Option<Vec<T>>, r: std::ops::Range<usize>) {
            if let (Some(o), Some(v)) = (o, v) {
                o.extend_from_slice(&v[r]);
            }
        }
        copy(&mut out.colors, &self.colors, range.clone());
        copy(&mut out.normals, &self.normals, range.clone());
        copy(&mut out.uvs[0], &self.uvs[0], range.clone());
        copy(&mut out.uvs[1], &self.uvs[1], range.clone());
        copy(&mut out.tangents, &self.tangents, range.clone());
        copy(&mut out.texture_of, &self.texture_of, range.clone());
        copy(&mut out.alpha_cutoff, &self.alpha_cutoff, range);
    }

    /// Removes the vertex attributes of `range` (positions are the caller's).
    pub(crate) fn drain_attributes(&mut self, range: std::ops::Range<usize>) {
        fn drain<T>(v: &mut Option<Vec<T>>, r: std::ops::Range<usize>) {
            if let Some(v) = v {
                v.drain(r);
            }
        }
        drain(&mut self.colors, range.clone());
        drain(&mut self.normals, range.clone());
        drain(&mut self.uvs[0], range.clone());
        drain(&mut self.uvs[1], range.clone());
        drain(&mut self.tangents, range.clone());
        drain(&mut self.texture_of, range.clone());
        drain(&mut self.alpha_cutoff, range);
    }

    /// An empty mesh with the attributes (and textures) this one has.
    pub(crate) fn empty_like(&self) -> Mesh {
        Mesh {
            colors: self.colors.as_ref().map(|_| Vec::new()),
            normals: self.normals.as_ref().map(|_| Vec::new()),
            uvs: self.uvs.clone().map(|u| u.map(|_| Vec::new())),
            tangents: self.tangents.as_ref().map(|_| Vec::new()),
            textures: self.textures.clone(),
            texture_of: self.texture_of.as_ref().map(|_| Vec::new()),
            alpha_cutoff: self.alpha_cutoff.as_ref().map(|_| Vec::new()),
            ..Mesh::default()
        }
    }

    /// Axis-aligned bounds of the vertices that triangles use.
    pub fn bounds(&self) -> ([f32; 3], [f32; 3]) {
        self.bounds_of(0..self.triangles.len())
    }

    /// Axis-aligned bounds of the vertices that the triangles in `range` use (infinite and
    /// inverted where there are none).
    pub fn bounds_of(&self, range: std::ops::Range<usize>) -> ([f32; 3], [f32; 3]) {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for t in &self.triangles[range] {
            for &i in t {
                let p = self.positions[i as usize];
                for a in 0..3 {
                    lo[a] = lo[a].min(p[a]);
                    hi[a] = hi[a].max(p[a]);
                }
            }
        }
        (lo, hi)
    }

    /// The triangles `tris` (indices into this mesh's) with the vertices they use, every
    /// attribute kept, in the order first used (a tile of a tiled build).
    pub fn subset(&self, tris: &[u32]) -> Mesh {
        let mut remap = vec![u32::MAX; self.positions.len()];
        let mut used = Vec::new();
        let triangles = tris
            .iter()
            .map(|&t| {
                self.triangles[t as usize].map(|v| {
                    if remap[v as usize] == u32::MAX {
                        remap[v as usize] = used.len() as u32;
                        used.push(v as usize);
                    }
                    remap[v as usize]
                })
            })
            .collect();
        fn pick<T: Copy>(a: &Option<Vec<T>>, used: &[usize]) -> Option<Vec<T>> {
            a.as_ref().map(|a| used.iter().map(|&v| a[v]).collect())
        }
        Mesh {
            positions: used.iter().map(|&v| self.positions[v]).collect(),
            triangles,
            colors: pick(&self.colors, &used),
            normals: pick(&self.normals, &used),
            uvs: [pick(&self.uvs[0], &used), pick(&self.uvs[1], &used)],
            tangents: pick(&self.tangents, &used),
            textures: self.textures.clone(),
            texture_of: pick(&self.texture_of, &used),
            alpha_cutoff: pick(&self.alpha_cutoff, &used),
        }
    }

    /// Appends another mesh (used to merge glTF primitives). Where one of them lacks an
    /// attribute: white colours, zero normals (flat triangles), zero UVs and zero tangents (the
    /// renderer derives them).
    pub fn append(&mut self, other: &Mesh) {
        let base = self.positions.len() as u32;
        let (n, m) = (self.positions.len(), other.positions.len());
        extend_attribute(&mut self.colors, &other.colors, n, m, [255; 4]);
        extend_attribute(&mut self.normals, &other.normals, n, m, [0.0; 3]);
        for k in 0..2 {
            extend_attribute(&mut self.uvs[k], &other.uvs[k], n, m, [0.0; 2]);
        }
        extend_attribute(&mut self.tangents, &other.tangents, n, m, [0.0; 4]);
        // The other's textures follow this mesh's.
        let shift = self.textures.len() as u32;
        let shifted = other
            .texture_of
            .as_ref()
            .map(|t| t.iter().map(|&k| if k == NO_TEXTURE { k } else { k + shift }).collect());
        extend_attribute(&mut self.texture_of, &shifted, n, m, NO_TEXTURE);
        extend_attribute(&mut self.alpha_cutoff, &other.alpha_cutoff, n, m, 0.0);
        self.textures.extend(other.textures.iter().cloned());
        self.positions.extend_from_slice(&other.positions);
        self.triangles
            .extend(other.triangles.iter().map(|t| [t[0] + base, t[1] + base, t[2] + base]));
    }
}
