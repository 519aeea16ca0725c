//! Triangle meshes: positions, triangles and optional per-vertex colours and normals, validated
//! once.

pub(crate) mod gltf_load;
pub(crate) mod obj_load;
mod texture;

pub use gltf_load::{load_gltf, GLTF_EXTENSIONS};
pub use obj_load::load_obj;

use crate::error::{Result, SvoError};

/// An indexed triangle mesh. Colours are linear RGBA8 per vertex (white where absent). Normals
/// (per vertex, the file's shading normals) are what the renderer interpolates across a
/// triangle; where absent, or zero at a vertex, its triangles are shaded flat (glTF's rule).
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    pub positions: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
    pub colors: Option<Vec<[u8; 4]>>,
    pub normals: Option<Vec<[f32; 3]>>,
}

impl Mesh {
    /// Builds a mesh and checks it: finite vertices, indices in range, at least one triangle,
    /// one colour per vertex.
    pub fn new(positions: Vec<[f32; 3]>, triangles: Vec<[u32; 3]>, colors: Option<Vec<[u8; 4]>>) -> Result<Mesh> {
        let mesh = Mesh {
            positions,
            triangles,
            colors,
            normals: None,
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
        if let Some(nv) = &self.normals {
            if let Some(i) = nv.iter().position(|v| !v.iter().all(|c| c.is_finite())) {
                return Err(SvoError::InvalidMesh(format!(
                    "normal {i} is not finite ({:?}): fix it or give no normals",
                    nv[i]
                )));
            }
        }
        Ok(())
    }

    /// Axis-aligned bounds of the vertices that triangles use.
    pub fn bounds(&self) -> ([f32; 3], [f32; 3]) {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for t in &self.triangles {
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

    /// Appends another mesh (used to merge glTF primitives).
    pub fn append(&mut self, other: &Mesh) {
        let base = self.positions.len() as u32;
        if self.colors.is_some() || other.colors.is_some() {
            let n = self.positions.len();
            let mine = self.colors.get_or_insert_with(|| vec![[255; 4]; n]);
            match &other.colors {
                Some(c) => mine.extend_from_slice(c),
                None => mine.extend(std::iter::repeat_n([255u8; 4], other.positions.len())),
            }
        }
        if self.normals.is_some() || other.normals.is_some() {
            // Zero normals: the other mesh's triangles stay flat.
            let n = self.positions.len();
            let mine = self.normals.get_or_insert_with(|| vec![[0.0; 3]; n]);
            match &other.normals {
                Some(v) => mine.extend_from_slice(v),
                None => mine.extend(std::iter::repeat_n([0.0f32; 3], other.positions.len())),
            }
        }
        self.positions.extend_from_slice(&other.positions);
        self.triangles
            .extend(other.triangles.iter().map(|t| [t[0] + base, t[1] + base, t[2] + base]));
    }
}
