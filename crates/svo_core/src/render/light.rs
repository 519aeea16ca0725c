//! The light pass (shadow maps, then the direct light each leaf reflects injected as radiance)
//! and the filtering pass (radiance MIP-mapped up the tree and written into rgba16float bricks),
//! re-run when the lights change.

use super::cone_set::{cone_constants, GpuCones};
use super::environment::Sky;
use super::geometry::Geometry;
use super::scene::Scene;
use super::shadow::ShadowMaps;
use super::RenderOptions;
use crate::build::Voxelizer;
use crate::error::{Result, SvoError};
use crate::gpu::{bind, compute_pass, Context, Profiler, Size};
use crate::octree::values::{
    brick_binding_limit, brick_staging, brick_texture, encode_mipmap, write_bricks, BrickTarget, ValuePass, Values,
};
use crate::octree::Octree;
use crate::shaders::{self, LIGHTS_GROUP, RADIANCE_GROUP};
use crate::voxelize::{Mode, VoxelizeOptions};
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

#[cfg(test)]
pub(super) fn mirrors() -> Vec<crate::shaders::Mirror> {
    use crate::shaders::{mirror, LIGHT_INJECT};
    vec![
        mirror!(GpuLight => "Light" in LIGHT_INJECT;
            position, kind, direction, range, rgb, cos_outer, cos_inner, layer),
        mirror!(InjectParams => "Inject" in LIGHT_INJECT;
            origin, voxel, light_count, shadow_size, shadow_extent, emission_scale),
    ]
}

/// One radiance pool (`common/radiance_values.wgsl`): its code (`value_filter`), interior values
/// and bricks.
struct Filter {
    code: wgpu::Buffer,
    texture: wgpu::Texture,
    view: wgpu::TextureView,
}

pub(crate) struct LightPass {
    pub lights: wgpu::Buffer,
    pub shadow: ShadowMaps,
    /// The lights and shadow maps as group 3 (`common/lights.wgsl`), made with them.
    pub lights_group: wgpu::BindGroup,
    /// World size of a directional light's map.
    pub shadow_extent: f32,
    leaf_radiance: wgpu::Buffer,
    /// The second bounce's leaf radiance, where `RenderOptions::bounces` is 2.
    leaf_bounced: Option<wgpu::Buffer>,
    /// Pools filtered together: their MIP-maps, then one brick pass for all of them (as many as
    /// one binding holds the node values of).
    pools_at_once: usize,
    /// Every node's radiance value in each of those pools (`common/radiance_values.wgsl`).
    node_values: wgpu::Buffer,
    /// The brick pass's staging buffer, for as many pools.
    staging: wgpu::Buffer,
    /// The pools of `RenderOptions::filter`.
    filters: Vec<Filter>,
    /// The octree's radiance lookup as group 2 (`common/radiance_fetch.wgsl`, `common/cones.wgsl`):
    /// its layout, the sampler, the pools (repeated where there are fewer than six), the cones,
    /// the sky's map and its sampler.
    pub radiance: wgpu::BindGroup,
    /// `common/cones.wgsl`'s settings (they depend on the grid and the sky only).
    cones: wgpu::Buffer,
    /// The sky's map (a renderer's scene keeps its environment).
    sky: Sky,
    /// The emissive voxels (`emit` in `shaders/light_inject.wgsl`) and their scale; whether a
    /// dynamic part glows (then they are voxelized again at each update).
    emissive: Option<(wgpu::Buffer, u32, f32)>,
    emissive_moves: bool,
    pipes: LightPipelines,
}

/// The light pass's pipelines, specialised on an octree's node pages and the cone settings.
#[derive(Clone)]
struct LightPipelines {
    pages: f64,
    inject: wgpu::ComputePipeline,
    emit: wgpu::ComputePipeline,
    bounce: wgpu::ComputePipeline,
    mipmap: wgpu::ComputePipeline,
    bricks: wgpu::ComputePipeline,
}

impl LightPipelines {
    fn new(ctx: &Context, octree: &Octree, opts: &RenderOptions) -> LightPipelines {
        let (pool, cones) = (octree.node_constants(), cone_constants(octree, opts));
        LightPipelines {
            pages: pool[0].1,
            inject: shaders::LIGHT_INJECT.specialized_pipeline(ctx, "inject", &pool),
            emit: shaders::LIGHT_INJECT.specialized_pipeline(ctx, "emit", &pool),
            bounce: shaders::LIGHT_BOUNCE.specialized_pipeline(ctx, "bounce", &cones),
            mipmap: shaders::RADIANCE_MIPMAP.specialized_pipeline(ctx, "mipmap", &pool),
            bricks: shaders::RADIANCE_BRICKS.specialized_pipeline(ctx, "write_bricks", &pool),
        }
    }
}

impl LightPass {
    pub fn new(vox: &Voxelizer, octree: &Octree, scene: &Scene, opts: &RenderOptions) -> Result<LightPass> {
        Self::build(vox, octree, scene, opts, None)
    }

    /// A light pass for another octree on the same grid (a dynamic scene's update) and the
    /// scene as it is now. It keeps what does not depend on the tree: the pipelines (where the
    /// node pool has as many pages), the shadow maps' pipeline and texture, the cone settings,
    /// and the emissive voxels where no dynamic part glows.
    pub fn for_octree(
        &self,
        vox: &Voxelizer,
        octree: &Octree,
        scene: &Scene,
        opts: &RenderOptions,
    ) -> Result<LightPass> {
        Self::build(vox, octree, scene, opts, Some(self))
    }

    fn build(
        vox: &Voxelizer,
        octree: &Octree,
        scene: &Scene,
        opts: &RenderOptions,
        previous: Option<&LightPass>,
    ) -> Result<LightPass> {
        let ctx = vox.context();
        let tiles = octree.layout.count as u64;
        let pipes = match previous.filter(|p| p.pipes.pages == octree.node_constants()[0].1) {
            Some(p) => p.pipes.clone(),
            None => LightPipelines::new(ctx, octree, opts),
        };
        let (lights, shadow, shadow_extent) = light_buffers(ctx, scene, opts, previous.map(|p| &p.shadow))?;
        let sky = match previous {
            Some(p) => p.sky.clone(),
            None => Sky::new(ctx, &scene.environment)?,
        };
        let cones = match previous {
            Some(p) => p.cones.clone(),
            None => ctx.storage_with(
                "svo.render.cones",
                bytemuck::bytes_of(&GpuCones::new(octree, opts, &scene.environment)),
                U::empty(),
            )?,
        };
        let emissive_moves = scene
            .parts
            .iter()
            .any(|p| p.dynamic && scene.materials[p.material as usize].glows());
        let emissive = match previous.filter(|p| !p.emissive_moves && !emissive_moves) {
            Some(p) => p.emissive.clone(),
            None => emissive_voxels(vox, octree, scene)?,
        };
        let node_bytes = tiles * 8 * 8;
        let codes = opts.filter.pools();
        let pools_at_once = ((brick_binding_limit(ctx) / node_bytes).max(1) as usize).min(codes.len());
        let filters: Vec<Filter> = codes
            .iter()
            .enumerate()
            .map(|(i, &k)| {
                let texture = brick_texture(ctx, &octree.layout, wgpu::TextureFormat::Rgba16Float, false);
                // The pool's range of the node values (its place among the pools filtered with it).
                let values_at = ((i % pools_at_once) as u64 * tiles * 8) as u32;
                Ok(Filter {
                    code: ctx.storage_with(
                        "svo.render.filter",
                        bytemuck::bytes_of(&[k, values_at, 0, 0u32]),
                        U::empty(),
                    )?,
                    view: texture.create_view(&Default::default()),
                    texture,
                })
            })
            .collect::<Result<_>>()?;
        let pools = (0..6).map(|i| wgpu::BindingResource::TextureView(&filters[i % filters.len()].view));
        let radiance = RADIANCE_GROUP.bind(
            ctx,
            [
                octree.layout_buf.as_entire_binding(),
                wgpu::BindingResource::Sampler(&octree.pipes.sampler),
            ]
            .into_iter()
            .chain(pools)
            .chain([
                cones.as_entire_binding(),
                wgpu::BindingResource::TextureView(&sky.view),
                wgpu::BindingResource::Sampler(&sky.sampler),
            ]),
        );
        Ok(LightPass {
            lights_group: lights_group(ctx, &lights, &shadow),
            lights,
            shadow,
            shadow_extent,
            leaf_radiance: ctx.buffer("svo.render.leaf_radiance", tiles * 8 * 8, U::STORAGE)?,
            leaf_bounced: match opts.bounces {
                2 => Some(ctx.buffer("svo.render.leaf_radiance", tiles * 8 * 8, U::STORAGE)?),
                _ => None,
            },
            pools_at_once,
            node_values: ctx.buffer(
                "svo.render.radiance_values",
                pools_at_once as u64 * node_bytes,
                U::STORAGE,
            )?,
            staging: brick_staging(ctx, &octree.layout, 8, pools_at_once as u32)?,
            filters,
            radiance,
            cones,
            sky,
            emissive,
            emissive_moves,
            pipes,
        })
    }

    /// New lights (and their shadow maps) for the next [`LightPass::run`]; the pools, pipelines and
    /// emissive voxels stay.
    pub fn set_lights(&mut self, ctx: &Context, scene: &Scene, opts: &RenderOptions) -> Result<()> {
        (self.lights, self.shadow, self.shadow_extent) = light_buffers(ctx, scene, opts, Some(&self.shadow))?;
        self.lights_group = lights_group(ctx, &self.lights, &self.shadow);
        Ok(())
    }

    /// The filtering pass: `leaves`' radiance MIP-mapped into every pool.
    fn filter(
        &self,
        vox: &Voxelizer,
        octree: &Octree,
        enc: &mut wgpu::CommandEncoder,
        prof: &mut Profiler,
        leaves: &wgpu::Buffer,
    ) -> Result<()> {
        let ctx = vox.context();
        let lists = &octree.leaves.as_ref().expect("checked by run").lists;
        let level = |l: u32| vox.level_buffer(l);
        // The bricks read only the node values the MIP-maps leave.
        let brick_values: &Values = &[(9, self.node_values.as_entire_binding())];
        let pass = |pipe, values| ValuePass {
            pipe,
            lists,
            values,
            nodes: &octree.groups.nodes,
            timing: "filter",
        };
        for group in self.filters.chunks(self.pools_at_once) {
            for f in group {
                let values = [
                    (8, leaves.as_entire_binding()),
                    (9, self.node_values.as_entire_binding()),
                    (11, f.code.as_entire_binding()),
                ];
                let mipmap = ValuePass {
                    values: &values,
                    ..pass(&self.pipes.mipmap, brick_values)
                };
                encode_mipmap(ctx, enc, prof, &mipmap, octree.levels, &level);
            }
            let textures: Vec<&wgpu::Texture> = group.iter().map(|f| &f.texture).collect();
            let target = BrickTarget {
                layout: &octree.layout,
                textures: &textures,
                texel_bytes: 8,
                staging: Some(&self.staging),
            };
            write_bricks(
                ctx,
                enc,
                prof,
                &pass(&self.pipes.bricks, brick_values),
                &target,
                &mut |_, _| {},
            )?;
        }
        Ok(())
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
        self.shadow.encode(ctx, &mut enc, &mut prof, &scene.lights, geo);
        let params = InjectParams {
            origin: octree.grid.origin,
            voxel: octree.grid.size / octree.resolution() as f32,
            light_count: scene.lights.len() as u32,
            shadow_size: self.shadow.size as f32,
            shadow_extent: self.shadow_extent,
            emission_scale: self.emissive.as_ref().map_or(0.0, |e| e.2),
        };
        let params = ctx.storage_with("svo.render.inject", bytemuck::bytes_of(&params), U::empty())?;
        let nodes = &octree.groups.nodes;
        let own = [
            (0, octree.layout_buf.as_entire_binding()),
            (1, params.as_entire_binding()),
            (2, lists.meta.as_entire_binding()),
            (3, lists.info.as_entire_binding()),
            (4, lists.level_tiles.as_entire_binding()),
            (5, leaves.colors.as_entire_binding()),
            (6, self.leaf_radiance.as_entire_binding()),
        ];
        let g = bind(ctx, &self.pipes.inject, "svo.light_inject", &own);
        let leaf_level = octree.levels as u64 - 1;
        compute_pass(
            &mut enc,
            "svo.light_inject",
            prof.compute("inject"),
            &self.pipes.inject,
            &[(0, &g), (1, nodes), (3, &self.lights_group)],
            Size::Indirect(&lists.args, leaf_level * 16),
        );
        if let Some((buf, count, _)) = &self.emissive {
            let own = [
                (0, octree.layout_buf.as_entire_binding()),
                (1, params.as_entire_binding()),
                (6, self.leaf_radiance.as_entire_binding()),
                (7, buf.as_entire_binding()),
            ];
            let g = bind(ctx, &self.pipes.emit, "svo.light_inject", &own);
            compute_pass(
                &mut enc,
                "svo.light_inject",
                prof.compute("inject"),
                &self.pipes.emit,
                &[(0, &g), (1, nodes)],
                Size::Invocations(*count),
            );
        }
        self.filter(vox, octree, &mut enc, &mut prof, &self.leaf_radiance)?;
        if let Some(bounced) = &self.leaf_bounced {
            let own = [
                (2, lists.meta.as_entire_binding()),
                (3, lists.info.as_entire_binding()),
                (4, lists.level_tiles.as_entire_binding()),
                (5, leaves.colors.as_entire_binding()),
                (6, self.leaf_radiance.as_entire_binding()),
                (7, bounced.as_entire_binding()),
            ];
            let g = bind(ctx, &self.pipes.bounce, "svo.light_bounce", &own);
            let args = Size::Indirect(&lists.args, leaf_level * 16);
            compute_pass(
                &mut enc,
                "svo.light_bounce",
                prof.compute("bounce"),
                &self.pipes.bounce,
                &[(0, &g), (1, nodes), (2, &self.radiance)],
                args,
            );
            self.filter(vox, octree, &mut enc, &mut prof, bounced)?;
        }
        prof.resolve(&mut enc);
        ctx.queue.submit([enc.finish()]);
        ctx.check()?;
        prof.collect(ctx)?;
        Ok(prof.totals())
    }
}

/// The scene's lights on the GPU, their shadow maps (6 layers a light; what fits reused from
/// `previous`) and the world size of a directional light's map.
fn light_buffers(
    ctx: &Context,
    scene: &Scene,
    opts: &RenderOptions,
    previous: Option<&ShadowMaps>,
) -> Result<(wgpu::Buffer, ShadowMaps, f32)> {
    let max_layers = ctx.limits.max_texture_array_layers;
    if 6 * scene.lights.len() as u32 > max_layers {
        return Err(SvoError::InvalidArgument(format!(
            "{} lights need {} shadow map layers; this device has {max_layers}: use at most {} lights",
            scene.lights.len(),
            6 * scene.lights.len(),
            max_layers / 6
        )));
    }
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
    let (centre, radius) = scene.bounding_sphere();
    Ok((
        ctx.storage_with("svo.render.lights", bytemuck::cast_slice(&gpu), U::empty())?,
        ShadowMaps::new(ctx, &scene.lights, centre, radius, opts.shadow_size, previous)?,
        2.0 * radius,
    ))
}

/// The lights' group 3 (`common/lights.wgsl`).
fn lights_group(ctx: &Context, lights: &wgpu::Buffer, shadow: &ShadowMaps) -> wgpu::BindGroup {
    LIGHTS_GROUP.bind(
        ctx,
        [
            lights.as_entire_binding(),
            shadow.matrices.as_entire_binding(),
            wgpu::BindingResource::TextureView(&shadow.view),
            wgpu::BindingResource::Sampler(&shadow.sampler),
        ],
    )
}

/// The scene's glowing triangles voxelized on the octree's grid (conservative, as the octree),
/// packed for `emit`: coordinates and RGB16 float emission as a fraction of the scale.
fn emissive_voxels(vox: &Voxelizer, octree: &Octree, scene: &Scene) -> Result<Option<(wgpu::Buffer, u32, f32)>> {
    let Some((mesh, scale)) = scene.emission_mesh() else {
        return Ok(None);
    };
    let g = &octree.grid;
    let opts = VoxelizeOptions {
        resolution: g.resolution,
        mode: Mode::Conservative,
        origin: Some(g.origin),
        size: Some(g.size),
    };
    let voxels = vox.voxelize(&mesh, &opts, &mut |_, _| {})?;
    let half =
        |a: f32, b: f32| half::f16::from_f32(a).to_bits() as u32 | (half::f16::from_f32(b).to_bits() as u32) << 16;
    let packed: Vec<[u32; 4]> = voxels
        .coords
        .iter()
        .zip(&voxels.colors)
        .map(|(c, col)| {
            let e = col.map(|v| v as f32 / 255.0);
            [c[0] | (c[1] << 16), c[2], half(e[0], e[1]), half(e[2], 1.0)]
        })
        .collect();
    let buf = vox
        .context()
        .storage_with("svo.render.emissive", bytemuck::cast_slice(&packed), U::empty())?;
    Ok(Some((buf, packed.len() as u32, scale)))
}
