//! The scene's triangles and materials on the GPU, drawn by the shadow and G-buffer passes with
//! vertex pulling.

use super::scene::{AlphaMode, Material, Scene};
use crate::error::{Result, SvoError};
use crate::gpu::textures::TextureAtlas;
use crate::gpu::{bind, compute_pass, Context, Size};
use crate::mesh::{SLOTS, SRGB_SLOTS};
use crate::shaders;
use std::sync::Arc;
use wgpu::BufferUsages as U;

/// Mirrors `Material` in `shaders/common/materials.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct GpuMaterial {
    base_color: [f32; 3],
    metallic: f32,
    emissive: [f32; 3],
    roughness: f32,
    specular: f32,
    double_sided: u32,
    alpha: f32,
    alpha_cutoff: f32,
    normal_scale: f32,
    occlusion_strength: f32,
    alpha_mode: u32,
    unlit: u32,
}

impl From<&Material> for GpuMaterial {
    fn from(m: &Material) -> GpuMaterial {
        let (alpha_mode, alpha_cutoff) = match m.alpha_mode {
            AlphaMode::Opaque => (0, 0.0),
            AlphaMode::Mask(c) => (1, c),
            AlphaMode::Blend => (2, 0.0),
        };
        GpuMaterial {
            base_color: m.base_color,
            metallic: m.metallic,
            emissive: m.emissive,
            roughness: m.roughness,
            specular: m.specular,
            double_sided: m.double_sided as u32,
            alpha: m.alpha,
            alpha_cutoff,
            normal_scale: m.normal_scale,
            occlusion_strength: m.occlusion_strength,
            alpha_mode,
            unlit: m.unlit as u32,
        }
    }
}

/// Mirrors `MapSlot` in `shaders/common/textures.wgsl`: one of a material's maps (entry
/// `NO_TEXTURE`: none).
#[repr(C)]
#[derive(Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct GpuMapSlot {
    row0: [f32; 3],
    entry: u32,
    row1: [f32; 3],
    uv_set: u32,
}

const NO_TEXTURE: u32 = u32::MAX;

#[cfg(test)]
pub(super) fn mirrors() -> Vec<crate::shaders::Mirror> {
    use crate::shaders::{mirror, RENDER_GBUFFER, RENDER_SHADE};
    vec![
        mirror!(GpuMaterial => "Material" in RENDER_SHADE; base_color, metallic, emissive, roughness, specular,
            double_sided, alpha, alpha_cutoff, normal_scale, occlusion_strength, alpha_mode, unlit),
        mirror!(GpuMapSlot => "MapSlot" in RENDER_GBUFFER; row0, entry, row1, uv_set),
    ]
}

/// The scene's triangles on the GPU, for the shadow and G-buffer passes (vertex pulling).
pub(crate) struct Geometry {
    pub positions: wgpu::Buffer,
    pub indices: wgpu::Buffer,
    pub colors: wgpu::Buffer,
    /// Shading normals per vertex (zero: the triangle's face normal).
    pub normals: wgpu::Buffer,
    pub tri_material: wgpu::Buffer,
    pub materials: wgpu::Buffer,
    /// Per vertex: UV sets 0 and 1 (four floats), and the tangent (four; zero: derived).
    pub uvs: wgpu::Buffer,
    pub tangents: wgpu::Buffer,
    /// Per material, its maps in `textures::SLOTS` order.
    pub maps: wgpu::Buffer,
    /// Per triangle in draw order: the face normal and smooth flag (`render_faces.wgsl`), and
    /// the pipeline that wrote them (kept across a dynamic scene's updates).
    pub faces: wgpu::Buffer,
    faces_pipeline: Arc<wgpu::ComputePipeline>,
    pub atlas: std::sync::Arc<TextureAtlas>,
    /// Which maps any material has (bit k: `textures::SLOTS[k]`), `textures.wgsl`'s MAPS_USED.
    pub maps_used: u32,
    /// Whether a material is alpha MASKed (the shadow maps then cut its holes).
    pub masked: bool,
    /// The G-buffer's draws, vertex ranges of the triangles sorted by material kind: opaque
    /// double-sided, opaque single-sided (culled by the rasterizer), alpha-tested (whose fragment
    /// shader discards: only they lose the early depth test).
    pub draws: [std::ops::Range<u32>; 3],
    pub vertices: u32,
}

impl Geometry {
    /// The scene's geometry; the textures' atlas is `previous`'s where that holds the same
    /// textures read the same ways (a dynamic update keeps it).
    pub fn new(ctx: &Context, scene: &Scene, previous: Option<&Geometry>) -> Result<Geometry> {
        let m = &scene.mesh;
        let white = vec![[255u8; 4]; m.positions.len()];
        let colors = m.colors.as_ref().unwrap_or(&white);
        let flat = vec![[0.0f32; 3]; m.positions.len().max(1)];
        let normals = m.normals.as_ref().filter(|n| !n.is_empty()).unwrap_or(&flat);
        let mats: Vec<GpuMaterial> = scene.materials.iter().map(GpuMaterial::from).collect();
        // Triangles by draw kind (stable: the scene's order within each).
        let kind = |t: usize| {
            let mat = &scene.materials[scene.tri_material[t] as usize];
            match (mat.alpha_mode, mat.double_sided) {
                (AlphaMode::Opaque, true) => 0,
                (AlphaMode::Opaque, false) => 1,
                _ => 2,
            }
        };
        let mut order: Vec<usize> = (0..m.triangles.len()).collect();
        order.sort_by_key(|&t| kind(t));
        let draws: [std::ops::Range<u32>; 3] = std::array::from_fn(|k| {
            let first = order.partition_point(|&t| kind(t) < k) as u32 * 3;
            first..order.partition_point(|&t| kind(t) <= k) as u32 * 3
        });
        let indices: Vec<[u32; 3]> = order.iter().map(|&t| m.triangles[t]).collect();
        let tri_material: Vec<u32> = order.iter().map(|&t| scene.tri_material[t]).collect();
        // Which textures are read as colour and which as data.
        let mut srgb_use = vec![[false; 2]; scene.textures.len()];
        for m in &scene.materials {
            for (k, slot) in m.maps.iter().enumerate() {
                if let Some(s) = slot {
                    srgb_use[s.texture as usize][SRGB_SLOTS[k] as usize] = true;
                }
            }
        }
        let atlas = match previous.filter(|p| p.atlas.holds(&scene.textures, &srgb_use)) {
            Some(p) => p.atlas.clone(),
            None => std::sync::Arc::new(TextureAtlas::new(ctx, &scene.textures, &srgb_use)?),
        };
        let mut maps = Vec::with_capacity(scene.materials.len() * SLOTS.len());
        for m in &scene.materials {
            maps.extend(m.maps.iter().enumerate().map(|(k, slot)| match slot {
                Some(s) => GpuMapSlot {
                    row0: s.transform[0],
                    entry: atlas.entry_of[2 * s.texture as usize + SRGB_SLOTS[k] as usize],
                    row1: s.transform[1],
                    uv_set: s.uv_set,
                },
                None => GpuMapSlot {
                    entry: NO_TEXTURE,
                    ..GpuMapSlot::default()
                },
            }));
        }
        let nv = m.positions.len().max(1);
        let mut uvs = vec![[0.0f32; 4]; nv];
        for (k, set) in m.uvs.iter().enumerate() {
            for (o, uv) in uvs.iter_mut().zip(set.iter().flatten()) {
                o[2 * k..2 * k + 2].copy_from_slice(uv);
            }
        }
        let no_tangents = vec![[0.0f32; 4]; nv];
        let tangents = m.tangents.as_ref().filter(|t| !t.is_empty()).unwrap_or(&no_tangents);
        let vertices = m.triangles.len() as u64 * 3;
        if vertices > u32::MAX as u64 {
            return Err(SvoError::InvalidMesh(
                "the scene has more than 1.4 billion triangles".into(),
            ));
        }
        let positions = ctx.storage_with("svo.render.positions", bytemuck::cast_slice(&m.positions), U::empty())?;
        let indices = ctx.storage_with("svo.render.indices", bytemuck::cast_slice(&indices), U::empty())?;
        let normals = ctx.storage_with("svo.render.normals", bytemuck::cast_slice(normals), U::empty())?;
        let faces_pipeline = match previous {
            Some(p) => p.faces_pipeline.clone(),
            None => Arc::new(shaders::RENDER_FACES.compute_pipeline(ctx, "faces_of")),
        };
        let triangles = m.triangles.len() as u64;
        let faces = ctx.buffer("svo.render.faces", triangles.max(1) * 16, U::STORAGE)?;
        if triangles > 0 {
            let entries = [
                (0, positions.as_entire_binding()),
                (1, indices.as_entire_binding()),
                (2, normals.as_entire_binding()),
                (
                    3,
                    wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer: &faces,
                        offset: 0,
                        size: wgpu::BufferSize::new(triangles * 16),
                    }),
                ),
            ];
            let group = bind(ctx, &faces_pipeline, "svo.render_faces", &entries);
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            let size = Size::Invocations(triangles as u32);
            compute_pass(
                &mut enc,
                "svo.render_faces",
                None,
                &faces_pipeline,
                &[(0, &group)],
                size,
            );
            ctx.queue.submit([enc.finish()]);
        }
        Ok(Geometry {
            positions,
            indices,
            colors: ctx.storage_with("svo.render.colors", bytemuck::cast_slice(colors), U::empty())?,
            normals,
            faces,
            faces_pipeline,
            tri_material: ctx.storage_with(
                "svo.render.tri_material",
                bytemuck::cast_slice(&tri_material),
                U::empty(),
            )?,
            materials: ctx.storage_with("svo.render.materials", bytemuck::cast_slice(&mats), U::empty())?,
            uvs: ctx.storage_with("svo.render.uvs", bytemuck::cast_slice(&uvs), U::empty())?,
            tangents: ctx.storage_with("svo.render.tangents", bytemuck::cast_slice(tangents), U::empty())?,
            maps: ctx.storage_with("svo.render.maps", bytemuck::cast_slice(&maps), U::empty())?,
            atlas,
            maps_used: scene
                .materials
                .iter()
                .flat_map(|m| {
                    m.maps
                        .iter()
                        .enumerate()
                        .filter(|(_, s)| s.is_some())
                        .map(|(k, _)| 1 << k)
                })
                .fold(0, |a, b| a | b),
            masked: scene
                .materials
                .iter()
                .any(|m| matches!(m.alpha_mode, AlphaMode::Mask(_))),
            draws,
            vertices: vertices as u32,
        })
    }
}
