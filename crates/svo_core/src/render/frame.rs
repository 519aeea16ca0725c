//! The camera pass, once a frame: the scene rasterized into a G-buffer
//! (`shaders/render_gbuffer.wgsl`), then one compute invocation per pixel for direct light and
//! the cones (`shaders/render_shade.wgsl`), read back as a packed frame.

use super::cone_set::cone_constants;
use super::geometry::Geometry;
use super::light::LightPass;
use super::projection::{look_at, perspective};
use super::scene::Scene;
use super::RenderOptions;
use crate::camera::Camera;
use crate::error::{Result, SvoError};
use crate::gpu::{bind, compute_pass, Context, Profiler, Size};
use crate::octree::Octree;
use crate::shaders;
use glam::Vec3;
use wgpu::BufferUsages as U;

/// The frame's outputs, in the order `Frame::output` takes them.
pub const OUTPUTS: [&str; 7] = [
    "color",
    "direct",
    "indirect_diffuse",
    "indirect_specular",
    "ao",
    "albedo",
    "normal",
];

/// Position, normal and material, albedo, the maps' metallic-roughness-occlusion, emission.
const TARGETS: [wgpu::TextureFormat; 5] = [
    wgpu::TextureFormat::Rgba32Float,
    wgpu::TextureFormat::Rgba32Float,
    wgpu::TextureFormat::Rgba16Float,
    wgpu::TextureFormat::Rgba16Float,
    wgpu::TextureFormat::Rgba16Float,
];
const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

#[cfg(test)]
pub(super) fn mirrors() -> Vec<crate::shaders::Mirror> {
    use crate::shaders::{mirror, RENDER_GBUFFER, RENDER_SHADE};
    vec![
        mirror!(GpuView => "View" in RENDER_GBUFFER; view_proj, eye),
        mirror!(ShadeParams => "Shade" in RENDER_SHADE;
            eye, width, origin, height, voxel, light_count, shadow_size, shadow_extent, specular_cone,
            min_specular_tan, indirect_step, inv_view_proj),
    ]
}

/// What a frame reads: the octree, the scene and its triangles, the light pass's radiance and
/// the settings.
pub(crate) struct SceneOnGpu<'a> {
    pub octree: &'a Octree,
    pub scene: &'a Scene,
    pub geo: &'a Geometry,
    pub light: &'a LightPass,
    pub opts: &'a RenderOptions,
}

/// Mirrors `View` in `shaders/render_gbuffer.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct GpuView {
    view_proj: [f32; 16],
    eye: [f32; 3],
    _pad: f32,
}

/// Mirrors `Shade` in `shaders/render_shade.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct ShadeParams {
    eye: [f32; 3],
    width: u32,
    origin: [f32; 3],
    height: u32,
    voxel: f32,
    light_count: u32,
    shadow_size: f32,
    shadow_extent: f32,
    specular_cone: u32,
    min_specular_tan: f32,
    indirect_step: u32,
    _pad: u32,
    inv_view_proj: [f32; 16],
}

/// A rendered frame: per pixel, eight words (direct + AO, indirect diffuse, indirect specular as
/// RGBA16 float pairs, then albedo RGBA8 and the octahedral normal), row 0 at the top.
pub struct Frame {
    pub width: u32,
    pub height: u32,
    pub words: Vec<[u32; 8]>,
}

fn half_pair(w: u32) -> [f32; 2] {
    [
        half::f16::from_bits(w as u16).to_f32(),
        half::f16::from_bits((w >> 16) as u16).to_f32(),
    ]
}

fn decode_normal(w: u32) -> [f32; 3] {
    let (qx, qy) = (w & 0x7fff, (w >> 15) & 0x7fff);
    if qx == 0 {
        return [0.0; 3];
    }
    let p = [
        (qx - 1) as f32 / 32766.0 * 2.0 - 1.0,
        (qy - 1) as f32 / 32766.0 * 2.0 - 1.0,
    ];
    let mut n = Vec3::new(p[0], p[1], 1.0 - p[0].abs() - p[1].abs());
    if n.z < 0.0 {
        let (x, y) = (n.x, n.y);
        n.x = (1.0 - y.abs()) * x.signum();
        n.y = (1.0 - x.abs()) * y.signum();
    }
    n.normalize().into()
}

impl Frame {
    /// One output (a name of [`OUTPUTS`]) as linear RGB per pixel; `ao` is grey, `normal` the
    /// world-space normal (zero where nothing was hit).
    pub fn output(&self, name: &str) -> Result<Vec<[f32; 3]>> {
        let which = OUTPUTS.iter().position(|o| *o == name).ok_or_else(|| {
            SvoError::InvalidArgument(format!("output must be one of {}, not {name:?}", OUTPUTS.join(", ")))
        })?;
        let rgb = |a: u32, b: u32| {
            let (x, y) = (half_pair(a), half_pair(b));
            [x[0], x[1], y[0]]
        };
        Ok(self
            .words
            .iter()
            .map(|w| {
                let direct = rgb(w[0], w[1]);
                let diffuse = rgb(w[2], w[3]);
                let specular = rgb(w[4], w[5]);
                match which {
                    0 => std::array::from_fn(|a| direct[a] + diffuse[a] + specular[a]),
                    1 => direct,
                    2 => diffuse,
                    3 => specular,
                    4 => [half_pair(w[1])[1]; 3],
                    5 => {
                        let c = w[6].to_le_bytes();
                        [c[0], c[1], c[2]].map(|v| v as f32 / 255.0)
                    }
                    _ => decode_normal(w[7]),
                }
            })
            .collect())
    }
}

struct Targets {
    size: (u32, u32),
    views: Vec<wgpu::TextureView>,
    depth: wgpu::TextureView,
    frame: wgpu::Buffer,
    staging: wgpu::Buffer,
    /// The diffuse (and rough specular) cones' samples, `indirect_step` apart, and that step.
    diffuse: wgpu::Buffer,
    specular: wgpu::Buffer,
    step: u32,
    /// The pixels traced apart (`shaders/render_shade.wgsl`'s EDGES, no sample agrees with them,
    /// and SPECULARS, their own specular cone): the lists' counts, pixels and dispatch args.
    list_counts: wgpu::Buffer,
    lists: wgpu::Buffer,
    list_args: wgpu::Buffer,
    /// The frame's parameters (`GpuView`, `ShadeParams`), rewritten each frame.
    view: wgpu::Buffer,
    params: wgpu::Buffer,
}

/// GPU milliseconds by pass.
type Timings = Vec<(String, f64)>;

pub(crate) struct CameraPass {
    gbuffer: [wgpu::RenderPipeline; 3],
    diffuse: wgpu::ComputePipeline,
    shade: wgpu::ComputePipeline,
    list_dispatch: wgpu::ComputePipeline,
    edges: wgpu::ComputePipeline,
    speculars: wgpu::ComputePipeline,
    targets: Option<Targets>,
    /// The specular lobe's albedo table (`super::specular`), the same for every frame.
    specular_albedo: wgpu::Buffer,
    /// The maps the G-buffer pipeline samples (`Geometry::maps_used`).
    maps_used: u32,
    /// The node pages the cone pipelines were specialised on.
    pages: f64,
}

fn texture(ctx: &Context, w: u32, h: u32, format: wgpu::TextureFormat) -> wgpu::TextureView {
    let usage = wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING;
    ctx.texture_2d("svo.render.gbuffer", w, h, format, usage)
        .create_view(&Default::default())
}

/// The G-buffer pipelines of `Geometry::draws`' kinds, sampling the maps `maps_used` names:
/// without discards (so the early depth test runs), the same culling back faces, and the one
/// whose fragments may discard (alpha, single-sided).
fn gbuffer_pipelines(ctx: &Context, maps_used: u32) -> [wgpu::RenderPipeline; 3] {
    let targets: Vec<Option<wgpu::ColorTargetState>> = TARGETS.iter().map(|&f| Some(f.into())).collect();
    let make = |discards: bool, cull| {
        let constants = [("MAPS_USED", maps_used as f64), ("DISCARDS", discards as u32 as f64)];
        shaders::RENDER_GBUFFER.depth_pipeline_with(ctx, DEPTH, Some(&targets), &constants, cull)
    };
    [make(false, None), make(false, Some(wgpu::Face::Back)), make(true, None)]
}

impl CameraPass {
    /// The passes' pipelines, their cones tracing `octree` as `opts` say.
    pub fn new(ctx: &Context, octree: &Octree, opts: &RenderOptions) -> Result<CameraPass> {
        let gbuffer = gbuffer_pipelines(ctx, 0);
        let constants = cone_constants(octree, opts);
        let shade = |entry| shaders::RENDER_SHADE.specialized_pipeline(ctx, entry, &constants);
        let table = super::specular::specular_albedo_table();
        let specular_albedo =
            ctx.storage_with("svo.render.specular_albedo", bytemuck::cast_slice(table), U::empty())?;
        Ok(CameraPass {
            gbuffer,
            maps_used: 0,
            diffuse: shade("diffuse"),
            shade: shade("shade"),
            list_dispatch: shade("list_dispatch"),
            edges: shade("edges"),
            speculars: shade("speculars"),
            targets: None,
            specular_albedo,
            pages: octree.node_constants()[0].1,
        })
    }

    /// Whether the pipelines serve `octree` (another build on the same grid) as well.
    pub fn serves(&self, octree: &Octree) -> bool {
        self.pages == octree.node_constants()[0].1
    }

    fn ensure_targets(&mut self, ctx: &Context, w: u32, h: u32, step: u32) -> Result<()> {
        if self.targets.as_ref().is_none_or(|t| t.size != (w, h) || t.step != step) {
            self.targets = None;
            let bytes = w as u64 * h as u64 * 32;
            let samples = w.div_ceil(step) as u64 * h.div_ceil(step) as u64;
            self.targets = Some(Targets {
                size: (w, h),
                views: TARGETS.iter().map(|&f| texture(ctx, w, h, f)).collect(),
                depth: texture(ctx, w, h, DEPTH),
                frame: ctx.buffer("svo.render.frame", bytes, U::STORAGE | U::COPY_SRC)?,
                staging: ctx.buffer("svo.render.frame.readback", bytes, U::MAP_READ | U::COPY_DST)?,
                diffuse: ctx.buffer("svo.render.diffuse", samples * 16, U::STORAGE)?,
                specular: ctx.buffer("svo.render.specular", samples * 16, U::STORAGE)?,
                step,
                list_counts: ctx.buffer("svo.render.list_counts", 8, U::STORAGE | U::COPY_DST)?,
                lists: ctx.buffer("svo.render.lists", w as u64 * h as u64 * 8, U::STORAGE)?,
                list_args: ctx.buffer("svo.render.list_args", 24, U::STORAGE | U::INDIRECT)?,
                view: ctx.buffer("svo.render.view", size_of::<GpuView>() as u64, U::STORAGE | U::COPY_DST)?,
                params: ctx.buffer(
                    "svo.render.shade",
                    size_of::<ShadeParams>() as u64,
                    U::STORAGE | U::COPY_DST,
                )?,
            });
        }
        Ok(())
    }

    /// The last frame's packed words on the GPU (`Frame::words`' layout, rows from the top).
    pub fn frame_buffer(&self) -> Option<&wgpu::Buffer> {
        self.targets.as_ref().map(|t| &t.frame)
    }

    /// Renders a `width` x `height` frame of the scene `on_gpu` from `cam` (its image shifted
    /// `jitter` pixels right and down), read back where `read_back` says (else left in
    /// [`CameraPass::frame_buffer`]); GPU milliseconds by pass.
    pub fn render(
        &mut self,
        ctx: &Context,
        on_gpu: &SceneOnGpu<'_>,
        (width, height): (u32, u32),
        cam: &Camera,
        jitter: [f32; 2],
        read_back: bool,
    ) -> Result<(Option<Frame>, Timings)> {
        let SceneOnGpu {
            octree,
            scene,
            geo,
            light,
            opts,
        } = *on_gpu;
        let max = ctx.limits.max_texture_dimension_2d;
        if width == 0 || height == 0 || width > max || height > max {
            return Err(SvoError::InvalidArgument(format!(
                "image size must be between 1 and {max} pixels a side, not {width}x{height}"
            )));
        }
        let pixels = width as u64 * height as u64;
        if pixels * 32 > ctx.max_binding() {
            return Err(SvoError::OutOfMemory(format!(
                "a {width}x{height} frame needs {} MiB, more than this device binds at once: render smaller",
                (pixels * 32) >> 20
            )));
        }
        cam.basis()?;
        let (centre, radius) = scene.bounding_sphere();
        let eye = Vec3::from(cam.eye);
        let reach = (eye - centre).length() + radius;
        // A jitter moves clip space by whole fractions of a pixel (pixel rows run down, y up).
        let shift = glam::Vec3::new(2.0 * jitter[0] / width as f32, -2.0 * jitter[1] / height as f32, 0.0);
        let proj = glam::Mat4::from_translation(shift)
            * perspective(
                cam.fov_y.to_radians(),
                width as f32 / height as f32,
                (reach * 1e-4).max(1e-6),
                reach * 1.01,
            );
        let view_proj = proj * look_at(eye, Vec3::from(cam.target), Vec3::from(cam.up));
        let view = GpuView {
            view_proj: view_proj.to_cols_array(),
            eye: cam.eye,
            _pad: 0.0,
        };
        let h = octree.grid.size / octree.resolution() as f32;
        let indirect_step = opts.indirect_step_for(width, height);
        let params = ShadeParams {
            eye: cam.eye,
            width,
            origin: octree.grid.origin,
            height,
            voxel: h,
            light_count: scene.lights.len() as u32,
            shadow_size: light.shadow.size as f32,
            shadow_extent: light.shadow_extent,
            specular_cone: opts.specular as u32,
            min_specular_tan: 0.02,
            indirect_step,
            _pad: 0,
            inv_view_proj: view_proj.inverse().to_cols_array(),
        };
        self.ensure_targets(ctx, width, height, indirect_step)?;
        if self.maps_used != geo.maps_used {
            self.gbuffer = gbuffer_pipelines(ctx, geo.maps_used);
            self.maps_used = geo.maps_used;
        }
        let (gbuffer, diffuse, shade) = (&self.gbuffer, &self.diffuse, &self.shade);
        let (list_dispatch, edges, speculars) = (&self.list_dispatch, &self.edges, &self.speculars);
        let t = self.targets.as_ref().expect("just made");
        ctx.queue.write_buffer(&t.view, 0, bytemuck::bytes_of(&view));
        ctx.queue.write_buffer(&t.params, 0, bytemuck::bytes_of(&params));
        let (view, params) = (&t.view, &t.params);
        let mut prof = Profiler::new(ctx)?;
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        {
            let res = [
                view.as_entire_binding(),
                geo.positions.as_entire_binding(),
                geo.indices.as_entire_binding(),
                geo.colors.as_entire_binding(),
                geo.tri_material.as_entire_binding(),
                geo.materials.as_entire_binding(),
                geo.normals.as_entire_binding(),
                geo.uvs.as_entire_binding(),
                geo.tangents.as_entire_binding(),
                geo.maps.as_entire_binding(),
                geo.faces.as_entire_binding(),
            ];
            let entries: Vec<_> = res.into_iter().enumerate().map(|(i, r)| (i as u32, r)).collect();
            // The three pipelines share their layouts' shapes: one group each serves them all.
            let group = ctx.bind_group(&gbuffer[2].get_bind_group_layout(0), "svo.render_gbuffer", &entries);
            let textures = geo.atlas.bind_group(ctx, &gbuffer[2].get_bind_group_layout(1));
            let color: Vec<Option<wgpu::RenderPassColorAttachment>> = t
                .views
                .iter()
                .map(|v| {
                    Some(wgpu::RenderPassColorAttachment {
                        view: v,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                            store: wgpu::StoreOp::Store,
                        },
                    })
                })
                .collect();
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("svo.render_gbuffer"),
                color_attachments: &color,
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &t.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: prof.render("gbuffer"),
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &group, &[]);
            pass.set_bind_group(1, &textures, &[]);
            for (pipeline, range) in gbuffer.iter().zip(&geo.draws) {
                if !range.is_empty() {
                    pass.set_pipeline(pipeline);
                    pass.draw(range.clone(), 0..1);
                }
            }
        }
        // What the shading stages read: the G-buffer and materials; those tracing cones also the
        // octree's node pool and radiance (groups 1 and 2); those reading the indirect samples,
        // them; the direct light, the lights (group 3).
        let surfaces = || {
            vec![
                (0, params.as_entire_binding()),
                (1, wgpu::BindingResource::TextureView(&t.views[0])),
                (2, wgpu::BindingResource::TextureView(&t.views[1])),
                (4, geo.materials.as_entire_binding()),
                (11, wgpu::BindingResource::TextureView(&t.views[3])),
                (12, wgpu::BindingResource::TextureView(&t.views[4])),
            ]
        };
        let (nodes, radiance) = (&octree.groups.nodes, &light.radiance);
        let samples = || [(6, t.diffuse.as_entire_binding()), (7, t.specular.as_entire_binding())];
        let mut entries = surfaces();
        entries.extend(samples());
        let g = bind(ctx, diffuse, "svo.render_shade", &entries);
        let sample_count = width.div_ceil(t.step) * height.div_ceil(t.step);
        let timing = prof.compute("diffuse");
        compute_pass(
            &mut enc,
            "svo.render_shade",
            timing,
            diffuse,
            &[(0, &g), (1, nodes), (2, radiance)],
            Size::Invocations(sample_count),
        );
        let mut entries = surfaces();
        entries.extend(samples());
        let shaded = || {
            [
                (3, wgpu::BindingResource::TextureView(&t.views[2])),
                (5, t.frame.as_entire_binding()),
                (8, t.list_counts.as_entire_binding()),
                (9, t.lists.as_entire_binding()),
            ]
        };
        let weighted = (13, self.specular_albedo.as_entire_binding());
        entries.extend(shaded());
        entries.push(weighted.clone());
        let g = bind(ctx, shade, "svo.render_shade", &entries);
        enc.clear_buffer(&t.list_counts, 0, None);
        let timing = prof.compute("shade");
        compute_pass(
            &mut enc,
            "svo.render_shade",
            timing,
            shade,
            &[(0, &g), (2, radiance), (3, &light.lights_group)],
            Size::Invocations(pixels as u32),
        );
        let args = [
            (8, t.list_counts.as_entire_binding()),
            (10, t.list_args.as_entire_binding()),
        ];
        let g = bind(ctx, list_dispatch, "svo.render_shade", &args);
        compute_pass(
            &mut enc,
            "svo.render_shade",
            None,
            list_dispatch,
            &[(0, &g)],
            Size::Invocations(1),
        );
        // Each list's traces, dispatched with the args `list_dispatch` wrote (12 bytes each).
        for (list, (pipeline, name)) in [(edges, "edges"), (speculars, "specular")].into_iter().enumerate() {
            let mut entries = surfaces();
            entries.extend(shaded());
            if name == "specular" {
                entries.push(weighted.clone());
            }
            let g = bind(ctx, pipeline, "svo.render_shade", &entries);
            let timing = prof.compute(name);
            compute_pass(
                &mut enc,
                "svo.render_shade",
                timing,
                pipeline,
                &[(0, &g), (1, nodes), (2, radiance)],
                Size::Indirect(&t.list_args, 12 * list as u64),
            );
        }
        if read_back {
            enc.copy_buffer_to_buffer(&t.frame, 0, &t.staging, 0, pixels * 32);
        }
        prof.resolve(&mut enc);
        ctx.queue.submit([enc.finish()]);
        let frame = match read_back {
            true => Some(Frame {
                width,
                height,
                words: ctx.map_read_with(&t.staging, |b| bytemuck::pod_collect_to_vec(&b[..pixels as usize * 32]))?,
            }),
            false => None,
        };
        ctx.check()?;
        prof.collect(ctx)?;
        Ok((frame, prof.totals()))
    }
}

/// Writes `w` x `h` linear RGB values (rows from the top) to `path` as 32-bit float OpenEXR.
pub fn write_exr(path: &std::path::Path, rgb: &[[f32; 3]], w: u32, h: u32) -> Result<()> {
    if rgb.len() != w as usize * h as usize {
        return Err(SvoError::InvalidArgument(format!(
            "an EXR image of {w}x{h} needs {} pixels, not {}",
            w as usize * h as usize,
            rgb.len()
        )));
    }
    image::save_buffer_with_format(
        path,
        bytemuck::cast_slice(rgb),
        w,
        h,
        image::ExtendedColorType::Rgb32F,
        image::ImageFormat::OpenExr,
    )
    .map_err(|e| SvoError::io(path, e))
}
