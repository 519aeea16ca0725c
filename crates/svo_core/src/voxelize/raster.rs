//! The fragment list from the hardware rasterizer: per batch of triangles a setup pass
//! (`shaders/voxelize_setup.wgsl`: the voxel-space triangle, its dominant axis, raster polygon
//! and a bound of the fragments it can emit), then per chunk of triangles whose bounds fit one
//! list a compute pass (`shaders/voxelize_compute.wgsl`) that voxelizes the small triangles and
//! lists the rest for a render pass (`shaders/voxelize_raster.wgsl`), both appending the same
//! voxel fragments, and the arguments of the dispatches over them (`shaders/indirect_args.wgsl`).

use super::grid::{GridBuffers, C_FLAGS, C_FRAGS};
use crate::error::{Result, SvoError};
use crate::gpu::textures::TextureAtlas;
use crate::gpu::{bind, compute_pass, Context, Profiler, Size};
use crate::mesh::{Mesh, NO_TEXTURE};
use crate::shaders;
use std::sync::Arc;
use wgpu::BufferUsages as U;

/// Bytes of one `Tri` record (shaders/common/triangle.wgsl).
pub(crate) const TRI_BYTES: u64 = 176;
/// Bytes of one voxel fragment.
pub(crate) const FRAG_BYTES: u64 = 16;
/// Triangles set up at once (a multiple of 64, so index-buffer offsets stay 256-byte aligned).
pub(crate) const BATCH: u32 = 1 << 18;
/// Triangles whose pixel footprint (their box in the dominant-axis projection, whole pixels) is
/// at most this go through the compute pass instead of the rasterizer, on a CPU adapter
/// (lavapipe) and on a GPU ([`crate::gpu::Settings::small_triangle_pixels`] overrides both).
/// On lavapipe the larger the threshold the faster, up to the fragment bound past which a
/// triangle always goes to the rasterizer (`LOOP_BOUND` in the shader: lavapipe's loop limit);
/// BENCHMARKS.md. On GPUs the rasterizer's cost per triangle is small and one invocation's long
/// loop is slow: not yet measured there.
pub(crate) const SMALL_PIXELS: [u32; 2] = [4096, 64];
/// The raster pass needs a colour target of the viewport's size; nothing is written to it.
const ATTACHMENT_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R8Unorm;

/// A fragment list and each fragment's node index (written by the octree insertion).
pub(crate) struct FragmentList {
    pub cap: u32,
    pub frags: wgpu::Buffer,
    pub node: wgpu::Buffer,
}

impl FragmentList {
    pub fn new(ctx: &Context, cap: u32) -> Result<FragmentList> {
        Ok(FragmentList {
            cap,
            frags: ctx.buffer(
                "svo.voxelize.fragments",
                cap as u64 * FRAG_BYTES,
                U::STORAGE | U::COPY_DST,
            )?,
            node: ctx.buffer("svo.voxelize.fragment_nodes", cap as u64 * 4, U::STORAGE)?,
        })
    }
}

/// Consecutive triangles `start..end` of a batch whose fragment bounds sum to `bound`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Chunk {
    pub start: u32,
    pub end: u32,
    pub bound: u64,
}

/// Splits a batch into chunks whose fragment bounds fit one fragment list of `max_frags`.
pub(crate) fn plan_chunks(bounds: &[u32], max_frags: u32) -> Result<Vec<Chunk>> {
    let mut chunks = Vec::new();
    let mut current = Chunk {
        start: 0,
        end: 0,
        bound: 0,
    };
    for (t, &b) in bounds.iter().enumerate() {
        let b = b as u64;
        if b > max_frags as u64 {
            return Err(SvoError::OutOfMemory(format!(
                "one triangle may emit {b} fragments, more than one fragment list holds ({max_frags}): lower the resolution"
            )));
        }
        if current.bound + b > max_frags as u64 {
            chunks.push(current);
            current = Chunk {
                start: t as u32,
                end: t as u32,
                bound: 0,
            };
        }
        current.end = t as u32 + 1;
        current.bound += b;
    }
    chunks.push(current);
    Ok(chunks)
}

/// A mesh on the GPU for rasterization, and the per-batch triangle records and bounds.
pub(crate) struct RasterInput {
    positions: wgpu::Buffer,
    indices: wgpu::Buffer,
    colors: wgpu::Buffer,
    /// Per vertex: texture coordinates, atlas entry and alpha cutoff (`voxelize_setup.wgsl`).
    surface: wgpu::Buffer,
    /// The mesh's textures, where it has any.
    atlas: Option<Arc<TextureAtlas>>,
    /// A batch's: each vertex's mesh, and each mesh's grid (origin, voxels per unit).
    vertex_mesh: wgpu::Buffer,
    mesh_grids: wgpu::Buffer,
    tris: wgpu::Buffer,
    /// The chunk's triangles the compute pass leaves to the rasterizer, and the indirect draw
    /// of them it writes.
    large: wgpu::Buffer,
    draw: wgpu::Buffer,
    bounds: wgpu::Buffer,
    bounds_staging: wgpu::Buffer,
    view: wgpu::TextureView,
    pub triangles: u32,
}

impl RasterInput {
    /// Uploads `mesh` for a `resolution`^3 viewport; its textures are `atlas` (from
    /// [`Raster::atlas_for`]). A batch's mesh (many meshes appended) gives each vertex's mesh and
    /// each mesh's grid (origin, voxels per unit) as `batch`.
    pub fn new(
        ctx: &Context,
        mesh: &Mesh,
        resolution: u32,
        atlas: Option<Arc<TextureAtlas>>,
        batch: Option<(&[u32], &[[f32; 4]])>,
    ) -> Result<RasterInput> {
        let (vertex_mesh, mesh_grids) = batch.unwrap_or((&[0], &[[0.0; 4]]));
        let colors: Vec<u32> = match &mesh.colors {
            Some(c) => c.iter().map(|c| u32::from_le_bytes(*c)).collect(),
            None => vec![0],
        };
        let triangles = mesh.triangles.len() as u32;
        let batch = triangles.min(BATCH) as u64;
        let (surface, atlas) = match (&mesh.texture_of, &mesh.uvs[0], atlas) {
            (Some(of), Some(uvs), Some(atlas)) => {
                let cutoff = mesh.alpha_cutoff.as_deref();
                let words: Vec<[f32; 4]> = (0..mesh.positions.len())
                    .map(|v| {
                        let entry = match of[v] {
                            NO_TEXTURE => NO_TEXTURE,
                            t => atlas.entry_of[2 * t as usize + 1],
                        };
                        [
                            uvs[v][0],
                            uvs[v][1],
                            f32::from_bits(entry),
                            cutoff.map_or(0.0, |c| c[v]),
                        ]
                    })
                    .collect();
                (words, Some(atlas))
            }
            _ => (vec![[0.0; 4]], None),
        };
        let attachment = ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("svo.voxelize.attachment"),
            size: wgpu::Extent3d {
                width: resolution,
                height: resolution,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: ATTACHMENT_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        });
        Ok(RasterInput {
            positions: ctx.storage_with("svo.mesh.positions", bytemuck::cast_slice(&mesh.positions), U::empty())?,
            indices: ctx.storage_with("svo.mesh.indices", bytemuck::cast_slice(&mesh.triangles), U::empty())?,
            colors: ctx.storage_with("svo.mesh.colors", bytemuck::cast_slice(&colors), U::empty())?,
            surface: ctx.storage_with("svo.mesh.surface", bytemuck::cast_slice(&surface), U::empty())?,
            atlas,
            vertex_mesh: ctx.storage_with("svo.mesh.vertex_mesh", bytemuck::cast_slice(vertex_mesh), U::empty())?,
            mesh_grids: ctx.storage_with("svo.mesh.grids", bytemuck::cast_slice(mesh_grids), U::empty())?,
            tris: ctx.buffer("svo.voxelize.triangles", batch * TRI_BYTES, U::STORAGE)?,
            large: ctx.buffer("svo.voxelize.large_triangles", batch.max(1) * 4, U::STORAGE)?,
            draw: ctx.buffer("svo.voxelize.draw", 16, U::STORAGE | U::INDIRECT | U::COPY_DST)?,
            bounds: ctx.buffer("svo.voxelize.bounds", batch * 4, U::STORAGE | U::COPY_SRC)?,
            bounds_staging: ctx.buffer("svo.voxelize.bounds.readback", batch * 4, U::MAP_READ | U::COPY_DST)?,
            view: attachment.create_view(&Default::default()),
            triangles,
        })
    }

    /// Whether its triangles read textures.
    pub fn textured(&self) -> bool {
        self.atlas.is_some()
    }
}

/// The rasterizer's pipelines.
pub(crate) struct Raster {
    ctx: Arc<Context>,
    setup: wgpu::ComputePipeline,
    small: wgpu::ComputePipeline,
    raster: wgpu::RenderPipeline,
    /// The compute and raster pipelines that sample textures, made for the first textured mesh.
    textured: std::sync::OnceLock<(wgpu::ComputePipeline, wgpu::RenderPipeline)>,
    /// An atlas of no textures, bound where a mesh has none (the layout holds the group).
    no_textures: std::sync::OnceLock<TextureAtlas>,
    /// The last textured mesh's atlas, kept for the next mesh with the same textures (a
    /// renderer's every update): mip-mapping and uploading them again would cost each time.
    last_atlas: std::sync::Mutex<Option<Arc<TextureAtlas>>>,
    fragment_args: wgpu::ComputePipeline,
}

/// The raster pass's colour target: it only sets the viewport, nothing is written.
const TARGET: wgpu::ColorTargetState = wgpu::ColorTargetState {
    format: ATTACHMENT_FORMAT,
    blend: None,
    write_mask: wgpu::ColorWrites::empty(),
};

impl Raster {
    pub fn new(ctx: &Arc<Context>) -> Raster {
        // One pipeline for both modes: the fragment shader reads the mode from the grid.
        let raster = shaders::VOXELIZE_RASTER.render_pipeline(ctx, Some(("fs_voxelize", &[Some(TARGET)])), None);
        Raster {
            ctx: ctx.clone(),
            setup: shaders::VOXELIZE_SETUP.compute_pipeline(ctx, "setup"),
            small: shaders::VOXELIZE_COMPUTE.compute_pipeline(ctx, "voxelize_small"),
            raster,
            textured: Default::default(),
            no_textures: Default::default(),
            last_atlas: Default::default(),
            fragment_args: shaders::INDIRECT_ARGS.compute_pipeline(ctx, "fragment_args"),
        }
    }

    /// The atlas of a mesh's `textures` (read as colour), the last one where they are the same;
    /// None without textures.
    pub fn atlas_for(&self, mesh: &Mesh) -> Result<Option<Arc<TextureAtlas>>> {
        if mesh.textures.is_empty() || mesh.texture_of.is_none() || mesh.uvs[0].is_none() {
            return Ok(None);
        }
        let ways = vec![[false, true]; mesh.textures.len()];
        let mut last = self.last_atlas.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(a) = last.as_ref().filter(|a| a.holds(&mesh.textures, &ways)) {
            return Ok(Some(a.clone()));
        }
        let atlas = Arc::new(TextureAtlas::new(&self.ctx, &mesh.textures, &ways)?);
        *last = Some(atlas.clone());
        Ok(Some(atlas))
    }

    /// Sets up triangles `b0..b0 + n` of `input` and returns each one's fragment bound.
    pub fn setup(
        &self,
        grid: &mut GridBuffers,
        prof: &mut Profiler,
        input: &RasterInput,
        b0: u32,
        n: u32,
    ) -> Result<Vec<u32>> {
        let ctx = &*self.ctx;
        grid.params.tri_count = n;
        grid.write_params(ctx);
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        let indices = wgpu::BufferBinding {
            buffer: &input.indices,
            offset: b0 as u64 * 12,
            size: wgpu::BufferSize::new(n as u64 * 12),
        };
        let entries = [
            (0, grid.params_buffer.as_entire_binding()),
            (1, input.positions.as_entire_binding()),
            (2, wgpu::BindingResource::Buffer(indices)),
            (3, input.colors.as_entire_binding()),
            (4, input.tris.as_entire_binding()),
            (5, input.bounds.as_entire_binding()),
            (6, input.surface.as_entire_binding()),
            (7, input.vertex_mesh.as_entire_binding()),
            (8, input.mesh_grids.as_entire_binding()),
        ];
        let bg = bind(ctx, &self.setup, "svo.voxelize_setup", &entries);
        let timing = prof.compute("setup");
        compute_pass(
            &mut enc,
            "svo.voxelize_setup",
            timing,
            &self.setup,
            &[(0, &bg)],
            Size::Invocations(n),
        );
        enc.copy_buffer_to_buffer(&input.bounds, 0, &input.bounds_staging, 0, n as u64 * 4);
        prof.resolve(&mut enc);
        ctx.queue.submit([enc.finish()]);
        let bounds = ctx.map_read_with(&input.bounds_staging, |b| {
            bytemuck::pod_collect_to_vec(&b[..n as usize * 4])
        })?;
        prof.collect(ctx)?;
        Ok(bounds)
    }

    /// Voxelizes the set-up triangles `range` of the batch into `fl`, the small ones by the
    /// compute pass and the rest by the rasterizer (the counters hold its fragment count
    /// afterwards, and the overflow flag where it did not fit), and writes the fragment
    /// dispatches' arguments.
    pub fn rasterize(
        &self,
        grid: &mut GridBuffers,
        prof: &mut Profiler,
        input: &RasterInput,
        fl: &FragmentList,
        range: std::ops::Range<u32>,
    ) -> Result<()> {
        let ctx = &*self.ctx;
        grid.params.frag_capacity = fl.cap;
        grid.params.chunk_start = range.start;
        grid.params.chunk_end = range.end;
        let default = SMALL_PIXELS[(ctx.info.device_type != "Cpu") as usize];
        grid.params.small_pixels = ctx.settings().small_triangle_pixels.unwrap_or(default);
        grid.write_params(ctx);
        grid.set_counters(ctx, C_FRAGS, &[0]);
        grid.set_counters(ctx, C_FLAGS, &[0]);
        ctx.queue
            .write_buffer(&input.draw, 0, bytemuck::cast_slice(&[0u32, 1, 0, 0]));
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        let shared = [
            (0, grid.params_buffer.as_entire_binding()),
            (1, input.tris.as_entire_binding()),
            (2, fl.frags.as_entire_binding()),
            (3, grid.counters.as_entire_binding()),
            (4, input.large.as_entire_binding()),
        ];
        let (small, raster) = match &input.atlas {
            Some(_) => {
                let (small, raster) = self.textured.get_or_init(|| {
                    let fragment = Some(("fs_voxelize", &[Some(TARGET)][..]));
                    let textured = &[("TEXTURED", 1.0)];
                    (
                        shaders::VOXELIZE_COMPUTE.specialized_pipeline(ctx, "voxelize_small", textured),
                        shaders::VOXELIZE_RASTER.specialized_render_pipeline(ctx, fragment, None, textured, None),
                    )
                });
                (small, raster)
            }
            None => (&self.small, &self.raster),
        };
        let atlas = match input.atlas.as_deref() {
            Some(a) => a,
            None => match self.no_textures.get() {
                Some(a) => a,
                None => {
                    let made = TextureAtlas::new(ctx, &[], &[])?;
                    self.no_textures.get_or_init(|| made)
                }
            },
        };
        let mut entries = shared.to_vec();
        entries.extend([
            (5, input.draw.as_entire_binding()),
            (6, input.bounds.as_entire_binding()),
        ]);
        let bg = bind(ctx, small, "svo.voxelize_compute", &entries);
        let textures = atlas.bind_group(ctx, &small.get_bind_group_layout(1));
        compute_pass(
            &mut enc,
            "svo.voxelize_compute",
            prof.compute("compute"),
            small,
            &[(0, &bg), (1, &textures)],
            Size::Invocations(range.len() as u32),
        );
        let bg = ctx.bind_group(&raster.get_bind_group_layout(0), "svo.voxelize_raster", &shared);
        let textures = atlas.bind_group(ctx, &raster.get_bind_group_layout(1));
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("svo.voxelize_raster"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &input.view,
                    depth_slice: None,
                    resolve_target: None,
                    // SAFETY: nothing reads the attachment; it only sets the viewport.
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::DontCare(unsafe { wgpu::LoadOpDontCare::enabled() }),
                        store: wgpu::StoreOp::Discard,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: prof.render("raster"),
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(raster);
            pass.set_bind_group(0, &bg, &[]);
            pass.set_bind_group(1, &textures, &[]);
            pass.draw_indirect(&input.draw, 0);
        }
        self.record_fragment_args(&mut enc, grid);
        grid.submit_and_read(ctx, enc, prof)
    }

    /// Records the fragment dispatches' workgroup counts, from the fragment counter.
    pub fn record_fragment_args(&self, enc: &mut wgpu::CommandEncoder, grid: &GridBuffers) {
        let bg = grid.args_group(&self.ctx, &self.fragment_args);
        // One invocation (workgroup size 1, so any invocation count gives one workgroup).
        compute_pass(
            enc,
            "svo.indirect_args",
            None,
            &self.fragment_args,
            &[(0, &bg)],
            Size::Invocations(1),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_cover_every_triangle_within_the_list() {
        let bounds = [5, 5, 9, 1, 0, 10, 3];
        let chunks = plan_chunks(&bounds, 10).unwrap();
        let spans: Vec<_> = chunks.iter().map(|c| (c.start, c.end, c.bound)).collect();
        assert_eq!(spans, vec![(0, 2, 10), (2, 5, 10), (5, 6, 10), (6, 7, 3)]);
        assert!(plan_chunks(&[3, 11], 10).is_err());
        assert_eq!(
            plan_chunks(&[], 10).unwrap(),
            vec![Chunk {
                start: 0,
                end: 0,
                bound: 0
            }]
        );
    }
}
