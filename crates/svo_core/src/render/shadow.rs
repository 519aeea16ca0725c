//! Shadow maps: per light 6 depth layers of one 2D array texture, a cube around point and spot
//! lights (90-degree faces), one orthographic map over the scene for directional lights.

use super::geometry::Geometry;
use super::projection::{look_at, orthographic, perspective};
use super::scene::{Light, LightKind};
use crate::error::Result;
use crate::gpu::{Context, Profiler};
use crate::shaders;
use glam::{Mat4, Vec3};
use wgpu::BufferUsages as U;

pub(crate) const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// View-projection matrices (depth 0..1) of the light's 6 layers. `centre` and `radius` bound the
/// scene.
pub(crate) fn light_matrices(light: &Light, centre: Vec3, radius: f32) -> [Mat4; 6] {
    let pos = Vec3::from(light.position);
    match light.kind {
        LightKind::Directional => {
            let d = Vec3::from(light.direction);
            let up = if d.y.abs() > 0.9 { Vec3::Z } else { Vec3::Y };
            let view = look_at(centre - d * 2.0 * radius, centre, up);
            let proj = orthographic(-radius, radius, -radius, radius, 0.0, 4.0 * radius);
            [proj * view; 6]
        }
        LightKind::Point | LightKind::Spot => {
            let far = (pos - centre).length() + 2.0 * radius;
            let proj = perspective(std::f32::consts::FRAC_PI_2, 1.0, far * 1e-4, far);
            let faces = [
                (Vec3::X, Vec3::Y),
                (Vec3::NEG_X, Vec3::Y),
                (Vec3::Y, Vec3::Z),
                (Vec3::NEG_Y, Vec3::Z),
                (Vec3::Z, Vec3::Y),
                (Vec3::NEG_Z, Vec3::Y),
            ];
            faces.map(|(d, up)| proj * look_at(pos, pos + d, up))
        }
    }
}

pub(crate) struct ShadowMaps {
    pub size: u32,
    pub texture: wgpu::Texture,
    pub view: wgpu::TextureView,
    pub matrices: wgpu::Buffer,
    pub sampler: wgpu::Sampler,
    pipeline: wgpu::RenderPipeline,
    /// The pipeline whose fragments cut alpha-masked holes (made when a scene needs it).
    masked: std::sync::OnceLock<wgpu::RenderPipeline>,
}

impl ShadowMaps {
    /// The maps of `lights` around the scene's bounding sphere; the depth pipeline and sampler,
    /// and the texture where it has as many layers of this size, are `previous`'s.
    pub fn new(
        ctx: &Context,
        lights: &[Light],
        centre: Vec3,
        radius: f32,
        size: u32,
        previous: Option<&ShadowMaps>,
    ) -> Result<ShadowMaps> {
        let layers = 6 * lights.len().max(1) as u32;
        let mats: Vec<[f32; 16]> = lights
            .iter()
            .flat_map(|l| light_matrices(l, centre, radius))
            .chain(std::iter::repeat_n(Mat4::IDENTITY, 6))
            .take(layers as usize)
            .map(|m| m.to_cols_array())
            .collect();
        let matrices = ctx.storage_with("svo.render.shadow_matrices", bytemuck::cast_slice(&mats), U::empty())?;
        let fits = |p: &&ShadowMaps| p.size == size && p.texture.depth_or_array_layers() == layers;
        let (texture, view) = match previous.filter(fits) {
            Some(p) => (p.texture.clone(), p.view.clone()),
            None => {
                let texture = ctx.device.create_texture(&wgpu::TextureDescriptor {
                    label: Some("svo.render.shadow_maps"),
                    size: wgpu::Extent3d {
                        width: size,
                        height: size,
                        depth_or_array_layers: layers,
                    },
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    format: FORMAT,
                    usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
                    view_formats: &[],
                });
                let view = texture.create_view(&wgpu::TextureViewDescriptor {
                    dimension: Some(wgpu::TextureViewDimension::D2Array),
                    ..Default::default()
                });
                (texture, view)
            }
        };
        let (sampler, pipeline, masked) = match previous {
            Some(p) => (p.sampler.clone(), p.pipeline.clone(), p.masked.clone()),
            None => (
                ctx.device.create_sampler(&wgpu::SamplerDescriptor {
                    label: Some("svo.render.shadow_cmp"),
                    mag_filter: wgpu::FilterMode::Linear,
                    min_filter: wgpu::FilterMode::Linear,
                    compare: Some(wgpu::CompareFunction::LessEqual),
                    ..Default::default()
                }),
                shaders::RENDER_SHADOW.depth_pipeline(ctx, FORMAT, None),
                Default::default(),
            ),
        };
        Ok(ShadowMaps {
            size,
            texture,
            view,
            matrices,
            sampler,
            pipeline,
            masked,
        })
    }

    /// Records one depth pass per used layer of `lights`, drawing `geo`.
    pub fn encode(
        &self,
        ctx: &Context,
        enc: &mut wgpu::CommandEncoder,
        prof: &mut Profiler,
        lights: &[Light],
        geo: &Geometry,
    ) {
        let (positions, indices, vertices) = (&geo.positions, &geo.indices, geo.vertices);
        let pipeline = match geo.masked {
            true => self.masked.get_or_init(|| {
                shaders::RENDER_SHADOW.depth_pipeline_with(ctx, FORMAT, Some(&[]), &[("MASKED", 1.0)], None)
            }),
            false => &self.pipeline,
        };
        let mut entries = vec![
            (0, positions.as_entire_binding()),
            (1, indices.as_entire_binding()),
            (2, self.matrices.as_entire_binding()),
            (3, geo.uvs.as_entire_binding()),
            (4, geo.colors.as_entire_binding()),
            (5, geo.tri_material.as_entire_binding()),
            (6, geo.materials.as_entire_binding()),
        ];
        if geo.masked {
            // Only the fragment stage reads the maps.
            entries.push((7, geo.maps.as_entire_binding()));
        }
        let group = ctx.bind_group(&pipeline.get_bind_group_layout(0), "svo.render_shadow", &entries);
        let textures = geo
            .masked
            .then(|| geo.atlas.bind_group(ctx, &pipeline.get_bind_group_layout(1)));
        for (i, light) in lights.iter().enumerate() {
            let faces = if light.kind == LightKind::Directional { 1 } else { 6 };
            for f in 0..faces {
                let layer = 6 * i as u32 + f;
                let view = self.texture.create_view(&wgpu::TextureViewDescriptor {
                    dimension: Some(wgpu::TextureViewDimension::D2),
                    base_array_layer: layer,
                    array_layer_count: Some(1),
                    ..Default::default()
                });
                let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("svo.render_shadow"),
                    color_attachments: &[],
                    depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                        view: &view,
                        depth_ops: Some(wgpu::Operations {
                            load: wgpu::LoadOp::Clear(1.0),
                            store: wgpu::StoreOp::Store,
                        }),
                        stencil_ops: None,
                    }),
                    timestamp_writes: prof.render("shadow"),
                    occlusion_query_set: None,
                    multiview_mask: None,
                });
                pass.set_pipeline(pipeline);
                pass.set_bind_group(0, &group, &[]);
                if let Some(t) = &textures {
                    pass.set_bind_group(1, t, &[]);
                }
                pass.draw(0..vertices, layer..layer + 1);
            }
        }
    }
}
