//! Wavefront OBJ + MTL loading with `tobj` (polygons fanned into triangles, negative indices,
//! several objects and groups): each material's diffuse colour Kd times vertex colours, where
//! present, becomes the vertex colour (linear); dissolve `d` becomes alpha; the diffuse texture
//! `map_Kd` is the mesh's texture at the vertices' UVs (OBJ's v runs up the image: flipped), which
//! the voxelizer and the renderer sample per fragment. A missing MTL file leaves colours white; a
//! missing texture file is an error naming it.

use super::texture::to_rgba8;
use super::{Image, Mesh, Sampler, Texture};
use crate::error::{Result, SvoError};
use glam::Vec4;
use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

pub fn load_obj(path: impl AsRef<Path>) -> Result<Mesh> {
    let path = path.as_ref();
    let (parts, any_color) = load_obj_parts(path)?;
    let mut mesh = Mesh::default();
    for (part, _) in &parts {
        mesh.append(part);
    }
    if !any_color {
        mesh.colors = None;
    }
    mesh.validate()?;
    Ok(mesh)
}

/// Each OBJ model as a mesh with its vertex colours (Kd times map_Kd times vertex colours), its
/// `vn` normals where every vertex has one, and its
/// material; whether any model had a colour.
pub(crate) type ObjParts = Vec<(Mesh, Option<tobj::Material>)>;

pub(crate) fn load_obj_parts(path: &Path) -> Result<(ObjParts, bool)> {
    if !path.exists() {
        return Err(SvoError::io(path, "no such file"));
    }
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, materials) = tobj::load_obj(path, &opts).map_err(|e| match e {
        tobj::LoadError::OpenFileFailed | tobj::LoadError::ReadError => SvoError::io(path, e.to_string()),
        other => SvoError::Format(format!("{}: not a valid OBJ file: {other}", path.display())),
    })?;
    // A missing or broken MTL file is not fatal: the geometry is still the mesh.
    let materials = materials.unwrap_or_default();
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut images: HashMap<String, Arc<Image>> = HashMap::new();
    let mut parts = Vec::new();
    let mut any_color = false;
    for model in &models {
        let m = &model.mesh;
        let n = m.positions.len() / 3;
        let positions: Vec<[f32; 3]> = m.positions.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
        let triangles: Vec<[u32; 3]> = m.indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
        let material = m.material_id.and_then(|i| materials.get(i));
        let mut colors = vec![Vec4::ONE; n];
        if m.vertex_color.len() == 3 * n {
            for (c, v) in colors.iter_mut().zip(m.vertex_color.chunks_exact(3)) {
                *c = Vec4::new(v[0], v[1], v[2], 1.0);
            }
            any_color = true;
        }
        let mut textures = Vec::new();
        if let Some(mat) = material {
            let kd = mat.diffuse.unwrap_or([1.0; 3]);
            let factor = Vec4::new(kd[0], kd[1], kd[2], mat.dissolve.unwrap_or(1.0));
            for c in colors.iter_mut() {
                *c *= factor;
            }
            if let Some(name) = &mat.diffuse_texture {
                let file = dir.join(name.replace('\\', "/"));
                let image = match images.get(name) {
                    Some(i) => i.clone(),
                    None => {
                        let img = image::open(&file)
                            .map_err(|e| SvoError::io(&file, format!("the texture map_Kd of {}: {e}", path.display())))?
                            .to_rgba8();
                        let (w, h) = img.dimensions();
                        let img = Arc::new(Image::new(name.clone(), w, h, img.into_raw())?);
                        images.insert(name.clone(), img.clone());
                        img
                    }
                };
                textures.push(Texture {
                    image,
                    sampler: Sampler::default(),
                });
            }
            any_color = true;
        }
        let uvs =
            (m.texcoords.len() == 2 * n).then(|| m.texcoords.chunks_exact(2).map(|t| [t[0], 1.0 - t[1]]).collect());
        let textured = !textures.is_empty() && uvs.is_some();
        let part = Mesh {
            positions,
            triangles,
            colors: Some(colors.into_iter().map(to_rgba8).collect()),
            // `vn`, one per vertex (single_index splits vertices whose normals differ).
            normals: (m.normals.len() == 3 * n).then(|| {
                m.normals
                    .chunks_exact(3)
                    .map(|v| glam::Vec3::new(v[0], v[1], v[2]).normalize_or_zero().to_array())
                    .collect()
            }),
            uvs: [uvs, None],
            texture_of: textured.then(|| vec![0; n]),
            textures: if textured { textures } else { Vec::new() },
            ..Mesh::default()
        };
        if !part.triangles.is_empty() {
            parts.push((part, material.cloned()));
        }
    }
    if parts.is_empty() {
        return Err(SvoError::Format(format!(
            "{}: the OBJ file has no triangles",
            path.display()
        )));
    }
    Ok((parts, any_color))
}
