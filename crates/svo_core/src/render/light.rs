//! The light pass (shadow maps, then the direct light each leaf reflects injected as radiance)
//! and the filtering pass (radiance MIP-mapped up the tree and written into rgba16float bricks),
//! re-run when the lights change.

use super::camera::Geometry;
use super::scene::Scene;
use super::shadow::ShadowMaps;
use super::RenderOptions;
use crate::error::{Result, SvoError};
use crate::gpu::{bind_numbered, compute_pass, numbered, Context, Profiler, Size};
use crate::octree::values::{brick_texture, encode_mipmap, write_bricks, Values};
use crate::octree::Octree;
use crate::shaders;
use crate::voxelize::{NodePool, Voxelizer};
use glam::Vec3;
use wgpu::BufferUsages as U;

/// Mirrors `Light` in `shaders/common/lights.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct GpuLight {
    position: [f32; 3],
    kind: u32,
    direction: [f32; 3],
    range: f32,
    rgb: [f32; 3],
    cos_outer: f32,
    cos_inner: f32,
    layer: u32,
    _pad: [u32; 2],
}

/// Mirrors `Inject` in `shaders/light_inject.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct InjectParams {
    origin: [f32; 3],
    voxel: f32,
    light_count: u32,
    shadow_size: f32,
    shadow_extent: f32,
    emission_scale: f32,
}

/// The scene's bounding sphere.
pub(crate) fn bounding_sphere(scene: &Scene) -> (Vec3, f32) {
    let (lo, hi) = scene.mesh.bounds();
    let (lo, hi) = (Vec3::from(lo), Vec3::from(hi));
    ((lo + hi) * 0.5, ((hi - lo).length() * 0.5).max(1e-6))
}

pub(crate) struct LightPass {
    pub lights: wgpu::Buffer,
    pub shadow: ShadowMaps,
    /// World size of a directional light's map.
    pub shadow_extent: f32,
    pub radiance: wgpu::Texture,
    leaf_radiance: wgpu::Buffer,
    value_rg: wgpu::Buffer,
    value_ba: wgpu::Buffer,
    inject: wgpu::ComputePipeline,
    mipmap: wgpu::ComputePipeline,
    bricks: wgpu::ComputePipeline,
}

impl LightPass {
    pub fn new(ctx: &Context, octree: &Octree, scene: &Scene, opts: &RenderOptions) -> Result<LightPass> {
        let tiles = octree.layout.count as u64;
        let (centre, radius) = bounding_sphere(scene);
        let gpu: Vec<GpuLight> = scene
            .lights
            .iter()
            .enumerate()
            .map(|(i, l)| GpuLight {
                position: l.position,
                kind: l.kind as u32,
                direction: l.direction,
                range: l.range,
                rgb: l.rgb,
                cos_outer: l.outer_cone.cos(),
                cos_inner: l.inner_cone.cos(),
                layer: 6 * i as u32,
                _pad: [0; 2],
            })
            .chain(std::iter::once(GpuLight::default()))
            .collect();
        let max_layers = ctx.limits.max_texture_array_layers;
        if 6 * scene.lights.len() as u32 > max_layers {
            return Err(SvoError::InvalidArgument(format!(
                "{} lights need {} shadow map layers; this device has {max_layers}: use at most {} lights",
                scene.lights.len(),
                6 * scene.lights.len(),
                max_layers / 6
            )));
        }
        Ok(LightPass {
            lights: ctx.storage_with("svo.render.lights", bytemuck::cast_slice(&gpu), U::empty())?,
            shadow: ShadowMaps::new(ctx, &scene.lights, centre, radius, opts.shadow_size)?,
            shadow_extent: 2.0 * radius,
            radiance: brick_texture(ctx, &octree.layout, wgpu::TextureFormat::Rgba16Float),
            leaf_radiance: ctx.buffer("svo.render.leaf_radiance", tiles * 8 * 8, U::STORAGE)?,
            value_rg: ctx.buffer("svo.render.radiance_values", tiles * 4, U::STORAGE)?,
            value_ba: ctx.buffer("svo.render.radiance_values", tiles * 4, U::STORAGE)?,
            inject: shaders::LIGHT_INJECT.compute_pipeline(ctx, "inject"),
            mipmap: shaders::RADIANCE_MIPMAP.compute_pipeline(ctx, "mipmap"),
            bricks: shaders::RADIANCE_BRICKS.compute_pipeline(ctx, "write_bricks"),
        })
    }

    /// The light bindings (20-23) of `common/lights.wgsl`.
    pub fn entries(&self) -> Vec<(u32, wgpu::BindingResource<'_>)> {
        vec![
            (20, self.lights.as_entire_binding()),
            (21, self.shadow.matrices.as_entire_binding()),
            (22, wgpu::BindingResource::TextureView(&self.shadow.view)),
            (23, wgpu::BindingResource::Sampler(&self.shadow.sampler)),
        ]
    }

    /// Shadow maps, injection and filtering; GPU milliseconds by pass.
    pub fn run(&self, vox: &Voxelizer, octree: &Octree, scene: &Scene, geo: &Geometry) -> Result<Vec<(String, f64)>> {
        let ctx = vox.context();
        let leaves = octree.leaves.as_ref().ok_or_else(|| {
            SvoError::InvalidArgument("the octree was built without its leaves; build it for rendering".into())
        })?;
        let lists = &leaves.lists;
        let mut prof = Profiler::new(ctx)?;
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        self.shadow.encode(
            ctx,
            &mut enc,
            &mut prof,
            &scene.lights,
            &geo.positions,
            &geo.indices,
            geo.vertices,
        );
        let params = InjectParams {
            origin: octree.grid.origin,
            voxel: octree.grid.size / octree.resolution() as f32,
            light_count: scene.lights.len() as u32,
            shadow_size: self.shadow.size as f32,
            shadow_extent: self.shadow_extent,
            emission_scale: 0.0,
        };
        let params = ctx.storage_with("svo.render.inject", bytemuck::bytes_of(&params), U::UNIFORM)?;
        let pages = NodePool::entries(&octree.nodes, &octree.dummy);
        let own = [
            octree.layout_buf.as_entire_binding(),
            params.as_entire_binding(),
            lists.meta.as_entire_binding(),
            lists.info.as_entire_binding(),
            lists.level_tiles.as_entire_binding(),
            leaves.colors.as_entire_binding(),
            self.leaf_radiance.as_entire_binding(),
        ];
        let mut entries = numbered(own, pages.clone());
        entries.extend(self.entries());
        let g = bind_numbered(ctx, &self.inject, "svo.light_inject", entries);
        let leaf_level = octree.levels as u64 - 1;
        compute_pass(
            &mut enc,
            "svo.light_inject",
            prof.compute("inject"),
            &self.inject,
            &[g],
            Size::Indirect(&lists.args, leaf_level * 16),
        );
        let values: Values = [
            self.leaf_radiance.as_entire_binding(),
            self.value_rg.as_entire_binding(),
            self.value_ba.as_entire_binding(),
        ];
        let level = |l: u32| vox.level_uniform(l);
        encode_mipmap(
            ctx,
            &mut enc,
            &mut prof,
            "filter",
            &self.mipmap,
            lists,
            octree.levels,
            &level,
            &values,
            &pages,
        );
        write_bricks(
            ctx,
            &mut enc,
            &mut prof,
            "filter",
            &self.bricks,
            lists,
            &octree.layout,
            &self.radiance,
            8,
            &values,
            &pages,
            &mut |_, _| {},
        )?;
        prof.resolve(&mut enc);
        ctx.queue.submit([enc.finish()]);
        ctx.check()?;
        prof.collect(ctx)?;
        Ok(prof.totals())
    }
}
