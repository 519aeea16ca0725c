//! glTF 2.0 / GLB loading with the `gltf` crate: every mesh primitive of the default scene with its
//! node transform; base-colour factor times vertex colour becomes the vertex colour, the
//! base-colour texture the mesh's (sampled per voxel fragment). The renderer's scene loader
//! (`render::load`) walks the same nodes and keeps materials, lights and cameras too.

use super::texture::to_rgba8;
use super::{Image, Mesh, Mipmaps, Sampler, Texture, Wrap};
use crate::error::{Result, SvoError};
use glam::{Mat4, Vec3, Vec4};
use std::path::Path;
use std::sync::Arc;

/// The mesh of a glTF / GLB file's default scene: every triangle primitive with its node
/// transform; colours are the vertex colours times the base-colour factor, and the base-colour
/// texture (with its sampler and KHR_texture_transform) is the mesh's texture, sampled per voxel
/// fragment; alpha as the material's mode says (MASK's cutoff cuts holes).
pub fn load_gltf(path: impl AsRef<Path>) -> Result<Mesh> {
    let path = path.as_ref();
    let (doc, buffers, images) = import(path)?;
    let mut mesh = Mesh::default();
    let mut cache: std::collections::HashMap<usize, Arc<Image>> = Default::default();
    walk(&doc, &mut |node, world| {
        if let Some(m) = node.mesh() {
            for prim in m.primitives().filter(|p| p.mode() == gltf::mesh::Mode::Triangles) {
                let mut part = primitive(&prim, &buffers, world)?;
                let material = prim.material();
                let pbr = material.pbr_metallic_roughness();
                let factor = Vec4::from(pbr.base_color_factor());
                for c in part.colors.iter_mut().flatten() {
                    *c = to_rgba8(Vec4::from(c.map(|v| v as f32 / 255.0)) * factor);
                }
                // The base-colour texture, sampled per voxel fragment at its (transformed) UVs.
                let uvs = std::mem::take(&mut part.uvs);
                let n = part.positions.len();
                if let Some(info) = pbr.base_color_texture() {
                    let (set, map) = uv_map(&info);
                    let source = info.texture().source().index();
                    if let (Some(data), Some(uv)) = (images.get(source), uvs.get(set as usize).cloned().flatten()) {
                        let image = match cache.get(&source) {
                            Some(i) => Arc::clone(i),
                            None => {
                                let img = Arc::new(Image::new(
                                    format!("image {source}"),
                                    data.width,
                                    data.height,
                                    rgba8(data),
                                )?);
                                cache.insert(source, img.clone());
                                img
                            }
                        };
                        part.uvs[0] = Some(uv.into_iter().map(&map).collect());
                        part.textures = vec![Texture {
                            image,
                            sampler: sampler(&info.texture().sampler()),
                        }];
                        part.texture_of = Some(vec![0; n]);
                    }
                }
                // Alpha as the material's mode says (opaque: ignored).
                let cutoff = match material.alpha_mode() {
                    gltf::material::AlphaMode::Opaque => -1.0,
                    gltf::material::AlphaMode::Mask => material.alpha_cutoff().unwrap_or(0.5).clamp(1e-6, 1.0),
                    gltf::material::AlphaMode::Blend => 0.0,
                };
                if cutoff != -1.0 || part.texture_of.is_some() {
                    part.alpha_cutoff = Some(vec![cutoff; n]);
                }
                part.normals = None;
                part.tangents = None;
                mesh.append(&part);
            }
        }
        Ok(())
    })?;
    if mesh.triangles.is_empty() {
        return Err(SvoError::Format(format!(
            "{}: the glTF scene has no triangles",
            path.display()
        )));
    }
    mesh.validate()?;
    Ok(mesh)
}

/// The glTF extensions svo reads (`load_scene`); a file that uses others loads without them (with
/// a warning), one that requires others is refused.
pub const GLTF_EXTENSIONS: &[&str] = &[
    "KHR_lights_punctual",
    "KHR_materials_emissive_strength",
    "KHR_materials_ior",
    "KHR_materials_specular",
    "KHR_materials_unlit",
    "KHR_texture_transform",
];

/// A texture reference's UV set and its UVs as KHR_texture_transform maps them (offset, then
/// rotation, then scale, applied as the specification's matrix T * R * S; its `texCoord` replaces
/// the reference's).
fn uv_map(info: &gltf::texture::Info) -> (u32, impl Fn([f32; 2]) -> [f32; 2]) {
    let t = info.texture_transform();
    let set = t.as_ref().and_then(|t| t.tex_coord()).unwrap_or(info.tex_coord());
    let (offset, rotation, scale) = t.map_or(([0.0; 2], 0.0, [1.0; 2]), |t| (t.offset(), t.rotation(), t.scale()));
    let (s, c) = rotation.sin_cos();
    let map = move |uv: [f32; 2]| {
        let (x, y) = (uv[0] * scale[0], uv[1] * scale[1]);
        [c * x + s * y + offset[0], -s * x + c * y + offset[1]]
    };
    (set, map)
}

/// A glTF sampler as svo's.
pub(crate) fn sampler(s: &gltf::texture::Sampler) -> Sampler {
    use gltf::texture::{MagFilter, MinFilter, WrappingMode};
    let wrap = |w: WrappingMode| match w {
        WrappingMode::ClampToEdge => Wrap::Clamp,
        WrappingMode::MirroredRepeat => Wrap::Mirror,
        WrappingMode::Repeat => Wrap::Repeat,
    };
    let (min_linear, mipmaps) = match s.min_filter() {
        Some(MinFilter::Nearest) => (false, Mipmaps::None),
        Some(MinFilter::Linear) => (true, Mipmaps::None),
        Some(MinFilter::NearestMipmapNearest) => (false, Mipmaps::Nearest),
        Some(MinFilter::LinearMipmapNearest) => (true, Mipmaps::Nearest),
        Some(MinFilter::NearestMipmapLinear) => (false, Mipmaps::Linear),
        Some(MinFilter::LinearMipmapLinear) | None => (true, Mipmaps::Linear),
    };
    Sampler {
        wrap: [wrap(s.wrap_s()), wrap(s.wrap_t())],
        mag_linear: s.mag_filter() != Some(MagFilter::Nearest),
        min_linear,
        mipmaps,
    }
}

/// The extensions in `names` that svo does not read.
pub(crate) fn unsupported<'a>(names: impl Iterator<Item = &'a str>) -> Vec<&'a str> {
    names.filter(|n| !GLTF_EXTENSIONS.contains(n)).collect()
}

/// Reads a glTF / GLB file with its buffers and images.
pub(crate) fn import(path: &Path) -> Result<(gltf::Document, Vec<gltf::buffer::Data>, Vec<gltf::image::Data>)> {
    if !path.exists() {
        return Err(SvoError::io(path, "no such file"));
    }
    let refused = |required: &[&str]| {
        SvoError::Format(format!(
            "{}: the file requires the glTF extension{} {}, which svo does not read (it reads {})",
            path.display(),
            if required.len() > 1 { "s" } else { "" },
            required.join(", "),
            GLTF_EXTENSIONS.join(", ")
        ))
    };
    // A missing image file: name it (the importer's error does not).
    if let Ok(doc) = gltf::Gltf::open(path) {
        let dir = path.parent().unwrap_or(Path::new("."));
        for image in doc.images() {
            if let gltf::image::Source::Uri { uri, .. } = image.source() {
                let file = dir.join(urlencoding::decode(uri).map_or(uri.into(), |d| d.into_owned()));
                if !uri.starts_with("data:") && !file.exists() {
                    return Err(SvoError::io(
                        &file,
                        format!("no such file (image {} of {})", image.index(), path.display()),
                    ));
                }
            }
        }
    }
    let imported = gltf::import(path).map_err(|e| match e {
        gltf::Error::Io(io) => SvoError::io(path, io),
        other => {
            // The validation refuses required extensions the gltf crate does not know: name them.
            let doc = std::fs::read(path)
                .ok()
                .and_then(|b| gltf::Gltf::from_slice_without_validation(&b).ok());
            let required = doc
                .as_ref()
                .map(|d| unsupported(d.extensions_required()))
                .unwrap_or_default();
            match required.is_empty() {
                false => refused(&required),
                true => SvoError::Format(format!("{}: not a valid glTF file: {other}", path.display())),
            }
        }
    })?;
    let required = unsupported(imported.0.extensions_required());
    if !required.is_empty() {
        return Err(refused(&required));
    }
    Ok(imported)
}

/// Calls `f` on every node of the default scene (else of the first, else every node) with its
/// world transform.
pub(crate) fn walk(doc: &gltf::Document, f: &mut dyn FnMut(&gltf::Node, Mat4) -> Result<()>) -> Result<()> {
    let scene = doc.default_scene().or_else(|| doc.scenes().next());
    let mut stack: Vec<(gltf::Node, Mat4)> = match scene {
        Some(s) => s.nodes().map(|n| (n, Mat4::IDENTITY)).collect(),
        None => doc.nodes().map(|n| (n, Mat4::IDENTITY)).collect(),
    };
    while let Some((node, parent)) = stack.pop() {
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        f(&node, world)?;
        stack.extend(node.children().map(|c| (c, world)));
    }
    Ok(())
}

/// A triangle primitive in world space: its vertex colours (RGBA, white where it has none), its
/// normals (the `NORMAL` attribute's, turned by the inverse transpose, unit length) and tangents
/// (`TANGENT`'s, turned by `world`) where it has them, and its two UV sets.
pub(crate) fn primitive(prim: &gltf::Primitive, buffers: &[gltf::buffer::Data], world: Mat4) -> Result<Mesh> {
    let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
    let positions: Vec<[f32; 3]> = reader
        .read_positions()
        .ok_or_else(|| SvoError::Format("a glTF primitive has no POSITION attribute".into()))?
        .map(|p| world.transform_point3(Vec3::from(p)).to_array())
        .collect();
    let n = positions.len() as u32;
    let triangles: Vec<[u32; 3]> = match reader.read_indices() {
        Some(ix) => {
            let flat: Vec<u32> = ix.into_u32().collect();
            flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
        }
        None => (0..n / 3).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect(),
    };
    let colors = match reader.read_colors(0) {
        Some(c) => c.into_rgba_f32().map(|c| to_rgba8(Vec4::from(c))).collect(),
        None => vec![[255; 4]; positions.len()],
    };
    let linear = glam::Mat3::from_mat4(world);
    let normal_matrix = linear.inverse().transpose();
    let normals = reader.read_normals().map(|ns| {
        ns.map(|v| (normal_matrix * Vec3::from(v)).normalize_or_zero().to_array())
            .collect()
    });
    let mirror = if linear.determinant() < 0.0 { -1.0 } else { 1.0 };
    // glTF: without normals, flat normals, and the file's tangents are ignored.
    let tangents = reader.read_tangents().filter(|_| normals.is_some()).map(|ts| {
        ts.map(|t| {
            let d = (linear * Vec3::new(t[0], t[1], t[2])).normalize_or_zero();
            [d.x, d.y, d.z, t[3].signum() * mirror]
        })
        .collect()
    });
    let uvs = [0, 1].map(|set| reader.read_tex_coords(set).map(|u| u.into_f32().collect()));
    Ok(Mesh {
        positions,
        triangles,
        colors: Some(colors),
        normals,
        uvs,
        tangents,
        ..Mesh::default()
    })
}

/// Tangents for `mesh`'s normal map on UV set `set`, generated the MikkTSpace way (the
/// `mikktspace` crate; the bitangent, cross(normal, tangent) x w, runs up the image as glTF's
/// normal maps' +y does) where the file has none and the mesh has normals and those UVs: a vertex
/// whose corners get different tangents (a mirrored UV seam) is split, one copy per tangent.
pub(crate) fn generate_tangents(mesh: &mut Mesh, set: usize) {
    if mesh.tangents.is_some() || mesh.normals.is_none() || mesh.uvs[set].is_none() {
        return;
    }
    struct Corners<'a> {
        mesh: &'a Mesh,
        set: usize,
        out: Vec<[f32; 4]>,
    }
    impl mikktspace::Geometry for Corners<'_> {
        fn num_faces(&self) -> usize {
            self.mesh.triangles.len()
        }
        fn num_vertices_of_face(&self, _: usize) -> usize {
            3
        }
        fn position(&self, f: usize, v: usize) -> [f32; 3] {
            self.mesh.positions[self.mesh.triangles[f][v] as usize]
        }
        fn normal(&self, f: usize, v: usize) -> [f32; 3] {
            self.mesh.normals.as_ref().expect("checked")[self.mesh.triangles[f][v] as usize]
        }
        fn tex_coord(&self, f: usize, v: usize) -> [f32; 2] {
            // MikkTSpace's v runs up the image (as Blender's, whose tangents glTF files carry);
            // glTF's runs down.
            let uv = self.mesh.uvs[self.set].as_ref().expect("checked")[self.mesh.triangles[f][v] as usize];
            [uv[0], 1.0 - uv[1]]
        }
        fn set_tangent_encoded(&mut self, t: [f32; 4], f: usize, v: usize) {
            self.out[3 * f + v] = t;
        }
    }
    let mut corners = Corners {
        mesh: &*mesh,
        set,
        out: vec![[0.0; 4]; 3 * mesh.triangles.len()],
    };
    if !mikktspace::generate_tangents(&mut corners) {
        return;
    }
    let out = corners.out;
    let mut tangents: Vec<Option<[f32; 4]>> = vec![None; mesh.positions.len()];
    let same = |a: &[f32; 4], b: &[f32; 4]| a[3] == b[3] && (0..3).all(|k| (a[k] - b[k]).abs() < 1e-4);
    for f in 0..mesh.triangles.len() {
        for c in 0..3 {
            let (v, t) = (mesh.triangles[f][c] as usize, out[3 * f + c]);
            match tangents[v] {
                None => tangents[v] = Some(t),
                Some(ref have) if same(have, &t) => {}
                Some(_) => {
                    // Split: a copy of the vertex with this corner's tangent.
                    let copy = mesh.positions.len();
                    let mut tail = mesh.empty_like();
                    tail.positions.push(mesh.positions[v]);
                    mesh.copy_attributes(v..v + 1, &mut tail);
                    let tris = std::mem::take(&mut mesh.triangles);
                    mesh.append(&tail);
                    mesh.triangles = tris;
                    mesh.triangles[f][c] = copy as u32;
                    tangents.push(Some(t));
                }
            }
        }
    }
    mesh.tangents = Some(tangents.into_iter().map(|t| t.unwrap_or([0.0; 4])).collect());
}

/// Where a material map reads its texture: the UV set (`tex_coord`, or the transform's) and
/// KHR_texture_transform's matrix (offset, then rotation, then scale: T * R * S, as rows) from the
/// reference's `extensions` JSON.
pub(crate) fn map_transform(extension: Option<&gltf::json::Value>, tex_coord: u32) -> (u32, [[f32; 3]; 2]) {
    let Some(t) = extension else {
        return (tex_coord, [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
    };
    let pair = |key: &str, d: f32| {
        t.get(key).and_then(|v| v.as_array()).map_or([d; 2], |a| {
            [0, 1].map(|k| a.get(k).and_then(|x| x.as_f64()).unwrap_or(d as f64) as f32)
        })
    };
    let (offset, scale) = (pair("offset", 0.0), pair("scale", 1.0));
    let rotation = t.get("rotation").and_then(|v| v.as_f64()).unwrap_or(0.0) as f32;
    let set = t
        .get("texCoord")
        .and_then(|v| v.as_u64())
        .map_or(tex_coord, |v| v as u32);
    let (s, c) = rotation.sin_cos();
    (
        set,
        [
            [c * scale[0], s * scale[1], offset[0]],
            [-s * scale[0], c * scale[1], offset[1]],
        ],
    )
}

/// The glTF image as RGBA8 (grey spread to RGB, 16-bit and float channels rounded to 8 bits,
/// alpha 255 where it has none).
pub(crate) fn rgba8(image: &gltf::image::Data) -> Vec<u8> {
    use gltf::image::Format;
    let px = &image.pixels;
    let from = |channels: usize, bytes: usize, get: &dyn Fn(&[u8]) -> f32| -> Vec<u8> {
        let q = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
        px.chunks_exact(channels * bytes)
            .flat_map(|t| {
                let c: Vec<f32> = t.chunks_exact(bytes).map(get).collect();
                match channels {
                    1 => [q(c[0]), q(c[0]), q(c[0]), 255],
                    2 => [q(c[0]), q(c[0]), q(c[0]), q(c[1])],
                    3 => [q(c[0]), q(c[1]), q(c[2]), 255],
                    _ => [q(c[0]), q(c[1]), q(c[2]), q(c[3])],
                }
            })
            .collect()
    };
    let u8s = |b: &[u8]| b[0] as f32 / 255.0;
    let u16s = |b: &[u8]| u16::from_le_bytes([b[0], b[1]]) as f32 / 65535.0;
    let f32s = |b: &[u8]| f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    match image.format {
        Format::R8G8B8A8 => px.clone(),
        Format::R8 => from(1, 1, &u8s),
        Format::R8G8 => from(2, 1, &u8s),
        Format::R8G8B8 => from(3, 1, &u8s),
        Format::R16 => from(1, 2, &u16s),
        Format::R16G16 => from(2, 2, &u16s),
        Format::R16G16B16 => from(3, 2, &u16s),
        Format::R16G16B16A16 => from(4, 2, &u16s),
        Format::R32G32B32FLOAT => from(3, 4, &f32s),
        Format::R32G32B32A32FLOAT => from(4, 4, &f32s),
    }
}
