//! glTF 2.0 / GLB loading with the `gltf` crate: every mesh primitive of the default scene with its
//! node transform; base-colour factor times vertex colour times base-colour texture (sampled at
//! each vertex's UV) becomes the vertex colour. The renderer's scene loader (`render::load`)
//! walks the same nodes and keeps materials, lights and cameras too.

use super::texture::{to_rgba8, Texture};
use super::Mesh;
use crate::error::{Result, SvoError};
use glam::{Mat4, Vec3, Vec4};
use std::path::Path;

pub fn load_gltf(path: impl AsRef<Path>) -> Result<Mesh> {
    let path = path.as_ref();
    let (doc, buffers, images) = import(path)?;
    let mut mesh = Mesh::default();
    walk(&doc, &mut |node, world| {
        if let Some(m) = node.mesh() {
            for prim in m.primitives().filter(|p| p.mode() == gltf::mesh::Mode::Triangles) {
                let mut part = primitive(&prim, &buffers, &images, world)?;
                let factor = Vec4::from(prim.material().pbr_metallic_roughness().base_color_factor());
                for c in part.colors.iter_mut().flatten() {
                    *c = to_rgba8(Vec4::from(c.map(|v| v as f32 / 255.0)) * factor);
                }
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

/// A triangle primitive in world space; its colours are the vertex colours times the base-colour
/// texture sampled at each vertex's UV (the material's factor is left to the caller), its normals
/// the `NORMAL` attribute's (turned by the inverse transpose, unit length) where it has one.
pub(crate) fn primitive(
    prim: &gltf::Primitive,
    buffers: &[gltf::buffer::Data],
    images: &[gltf::image::Data],
    world: Mat4,
) -> Result<Mesh> {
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
    let mut colors: Vec<Vec4> = match reader.read_colors(0) {
        Some(c) => c.into_rgba_f32().map(Vec4::from).collect(),
        None => vec![Vec4::ONE; positions.len()],
    };
    if let Some(info) = prim.material().pbr_metallic_roughness().base_color_texture() {
        let (set, map) = uv_map(&info);
        if let (Some(tex), Some(uvs)) = (
            images.get(info.texture().source().index()).and_then(texture),
            reader.read_tex_coords(set),
        ) {
            for (c, uv) in colors.iter_mut().zip(uvs.into_f32()) {
                *c *= tex.sample(map(uv));
            }
        }
    }
    let colors = colors.into_iter().map(to_rgba8).collect();
    let normal_matrix = glam::Mat3::from_mat4(world).inverse().transpose();
    let normals = reader.read_normals().map(|ns| {
        ns.map(|v| (normal_matrix * Vec3::from(v)).normalize_or_zero().to_array())
            .collect()
    });
    Ok(Mesh {
        positions,
        triangles,
        colors: Some(colors),
        normals,
    })
}

/// The mean of a texture over a primitive's surface (`mesh`: the primitive from [`primitive`]):
/// per triangle, the texels at its corners' UVs and at their mean, decoded as sRGB colour or as
/// data (`srgb`), averaged and weighted by the triangle's area (repeat wrapping, as the base
/// colour's samples, through KHR_texture_transform; samplers are not read). None where the image or
/// the UVs are missing (or the surface has no area); triangles with bad indices are skipped here
/// (`Scene::add` refuses the mesh).
pub(crate) fn texture_mean(
    prim: &gltf::Primitive,
    buffers: &[gltf::buffer::Data],
    images: &[gltf::image::Data],
    mesh: &Mesh,
    info: &gltf::texture::Info,
    srgb: bool,
) -> Option<Vec4> {
    let tex = images.get(info.texture().source().index()).and_then(texture)?;
    let sample = |uv| if srgb { tex.sample(uv) } else { tex.sample_data(uv) };
    let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
    let (set, map) = uv_map(info);
    let uvs: Vec<[f32; 2]> = reader.read_tex_coords(set)?.into_f32().map(map).collect();
    let (mut sum, mut area) = (Vec4::ZERO, 0.0f32);
    for t in &mesh.triangles {
        let corner = |k: usize| mesh.positions.get(t[k] as usize).copied().map(Vec3::from);
        let (Some(a), Some(b), Some(c)) = (corner(0), corner(1), corner(2)) else {
            continue;
        };
        let w = (b - a).cross(c - a).length();
        let uv = t.map(|i| uvs.get(i as usize).copied().unwrap_or([0.0; 2]));
        let centre = [0, 1].map(|k| (uv[0][k] + uv[1][k] + uv[2][k]) / 3.0);
        let texels: Vec4 = uv.iter().map(|&u| sample(u)).sum();
        sum += w * (texels + sample(centre)) / 4.0;
        area += w;
    }
    (area > 0.0).then(|| sum / area)
}

/// The glTF image as a [`Texture`] (formats other than 8-bit give none: white).
fn texture(image: &gltf::image::Data) -> Option<Texture<'_>> {
    use gltf::image::Format;
    let channels = match image.format {
        Format::R8 => 1,
        Format::R8G8 => 2,
        Format::R8G8B8 => 3,
        Format::R8G8B8A8 => 4,
        _ => return None,
    };
    Some(Texture {
        width: image.width as usize,
        height: image.height as usize,
        channels,
        pixels: &image.pixels,
    })
}
