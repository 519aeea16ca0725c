//! The scene's triangles and materials on the GPU, drawn by the shadow and G-buffer passes with
//! vertex pulling.

use super::scene::{Material, Scene};
use crate::error::{Result, SvoError};
use crate::gpu::Context;
use wgpu::BufferUsages as U;

/// Mirrors `Material` in `shaders/render_gbuffer.wgsl` and `render_shade.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct GpuMaterial {
    base_color: [f32; 3],
    metallic: f32,
    emissive: [f32; 3],
    roughness: f32,
    specular: f32,
    double_sided: u32,
    _pad: [f32; 2],
}

impl From<&Material> for GpuMaterial {
    fn from(m: &Material) -> GpuMaterial {
        GpuMaterial {
            base_color: m.base_color,
            metallic: m.metallic,
            emissive: m.emissive,
            roughness: m.roughness,
            specular: m.specular,
            double_sided: m.double_sided as u32,
            _pad: [0.0; 2],
        }
    }
}

#[cfg(test)]
pub(super) fn mirrors() -> Vec<crate::shaders::Mirror> {
    use crate::shaders::{mirror, RENDER_SHADE};
    vec![
        mirror!(GpuMaterial => "Material" in RENDER_SHADE; base_color, metallic, emissive, roughness, specular, double_sided),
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
    pub vertices: u32,
}

impl Geometry {
    pub fn new(ctx: &Context, scene: &Scene) -> Result<Geometry> {
        let m = &scene.mesh;
        let white = vec![[255u8; 4]; m.positions.len()];
        let colors = m.colors.as_ref().unwrap_or(&white);
        let flat = vec![[0.0f32; 3]; m.positions.len().max(1)];
        let normals = m.normals.as_ref().filter(|n| !n.is_empty()).unwrap_or(&flat);
        let mats: Vec<GpuMaterial> = scene.materials.iter().map(GpuMaterial::from).collect();
        let vertices = m.triangles.len() as u64 * 3;
        if vertices > u32::MAX as u64 {
            return Err(SvoError::InvalidMesh(
                "the scene has more than 1.4 billion triangles".into(),
            ));
        }
        Ok(Geometry {
            positions: ctx.storage_with("svo.render.positions", bytemuck::cast_slice(&m.positions), U::empty())?,
            indices: ctx.storage_with("svo.render.indices", bytemuck::cast_slice(&m.triangles), U::empty())?,
            colors: ctx.storage_with("svo.render.colors", bytemuck::cast_slice(colors), U::empty())?,
            normals: ctx.storage_with("svo.render.normals", bytemuck::cast_slice(normals), U::empty())?,
            tri_material: ctx.storage_with(
                "svo.render.tri_material",
                bytemuck::cast_slice(&scene.tri_material),
                U::empty(),
            )?,
            materials: ctx.storage_with("svo.render.materials", bytemuck::cast_slice(&mats), U::empty())?,
            vertices: vertices as u32,
        })
    }
}
