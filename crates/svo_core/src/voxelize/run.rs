//! Drives the voxelizer's passes: batches, chunks, pool growth and compaction.

use super::buffers::{accumulators, create_list, voxel_store, Growable, NodePool};
use super::grid::{Grid, MAX_RESOLUTION};
use super::pipelines::{bind, GridParams, Pipelines, ATTACHMENT_FORMAT, FRAG_BYTES, TRI_BYTES};
use super::sort::sort;
use super::split::split_large;
use super::{Mode, VoxelizeOptions, Voxels};
use crate::error::{Result, SvoError};
use crate::gpu::{bind_numbered, compute_pass, Context, Profiler, Size};
use crate::mesh::Mesh;
use std::sync::Arc;
use std::time::Instant;
use wgpu::BufferUsages as U;

/// Triangles set up at once (a multiple of 64, so index-buffer offsets stay 256-byte aligned).
const BATCH: u32 = 1 << 18;
// Counter indices and flags, as in shaders/common/grid.wgsl.
const C_FRAGS: usize = 0;
const C_NODE_TILES: usize = 1;
const C_VOXELS: usize = 2;
const C_FLAGS: usize = 3;
const FLAG_FRAG_OVERFLOW: u32 = 1;
const FLAG_NODE_OVERFLOW: u32 = 2;
const FLAG_VOXEL_OVERFLOW: u32 = 4;

/// The counter indices and flags above, as the shaders declare them.
#[cfg(test)]
pub(crate) fn constants() -> Vec<crate::shaders::SharedConstant> {
    let stage = &crate::shaders::OCTREE_FLAG;
    let mut v: Vec<crate::shaders::SharedConstant> = [
        ("C_FRAGS", C_FRAGS),
        ("C_NODE_TILES", C_NODE_TILES),
        ("C_VOXELS", C_VOXELS),
        ("C_FLAGS", C_FLAGS),
    ]
    .into_iter()
    .map(|(n, c)| (n, stage, c as f64))
    .collect();
    v.extend(
        [
            ("FLAG_FRAG_OVERFLOW", FLAG_FRAG_OVERFLOW),
            ("FLAG_NODE_OVERFLOW", FLAG_NODE_OVERFLOW),
            ("FLAG_VOXEL_OVERFLOW", FLAG_VOXEL_OVERFLOW),
        ]
        .map(|(n, c)| (n, stage, c as f64)),
    );
    v.push(("NODE_PAGES", stage, super::buffers::NODE_PAGES as f64));
    v
}

/// Voxelizes meshes on one GPU context; pipelines are compiled once and reused.
pub struct Voxelizer {
    ctx: Arc<Context>,
    pipes: Pipelines,
    levels: Vec<wgpu::Buffer>,
    /// The last build's pools, kept for the next one (see `release_scratch`).
    pools: std::sync::Mutex<Option<Pools>>,
}

/// The growable pools of a build: create list, node pool, voxel store, accumulators.
struct Pools {
    flagged: Growable,
    nodes: NodePool,
    store: Growable,
    acc: Growable,
}

/// Fragment list and its per-fragment node index.
struct Fragments {
    cap: u32,
    frags: wgpu::Buffer,
    node: wgpu::Buffer,
}

impl Fragments {
    fn new(ctx: &Context, cap: u32) -> Result<Fragments> {
        Ok(Fragments {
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
struct Chunk {
    start: u32,
    end: u32,
    bound: u64,
}

/// Splits a batch into chunks whose fragment bounds fit one fragment list of `max_frags`.
fn plan_chunks(bounds: &[u32], max_frags: u32) -> Result<Vec<Chunk>> {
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

/// The grid's parameters for the shaders (capacities and counts are set as the build goes).
fn grid_params(grid: &Grid, mode: Mode) -> GridParams {
    let r = grid.resolution;
    GridParams {
        origin: grid.origin,
        inv_h: r as f32 / grid.size,
        resolution: r,
        levels: grid.levels(),
        mode: (mode == Mode::Conservative) as u32,
        // Tolerance (voxels) for float32 rounding of positions and products, which grows with R.
        eps: super::conservative_eps(r),
        ..Default::default()
    }
}

/// Uniforms holding `[l, 0, 0, 0]` for l < 32, one per level of the per-level dispatches.
fn level_uniforms(ctx: &Context) -> Vec<wgpu::Buffer> {
    (0..32u32)
        .map(|l| {
            let b = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("svo.octree.level"),
                size: 16,
                usage: U::STORAGE | U::COPY_DST,
                mapped_at_creation: false,
            });
            ctx.queue.write_buffer(&b, 0, bytemuck::cast_slice(&[l, 0, 0, 0]));
            b
        })
        .collect()
}

fn as_u32s(bytes: &[u8]) -> Vec<u32> {
    bytemuck::pod_collect_to_vec(bytes)
}

impl Voxelizer {
    pub fn new(ctx: Arc<Context>) -> Voxelizer {
        let pipes = Pipelines::new(&ctx);
        let levels = level_uniforms(&ctx);
        Voxelizer {
            ctx,
            pipes,
            levels,
            pools: std::sync::Mutex::new(None),
        }
    }

    pub fn context(&self) -> &Arc<Context> {
        &self.ctx
    }

    /// A uniform holding `[l, 0, 0, 0]`: the level of a per-level dispatch.
    pub(crate) fn level_uniform(&self, l: u32) -> &wgpu::Buffer {
        &self.levels[l as usize]
    }

    /// Largest resolution this device can rasterize (its largest 2-D texture).
    pub fn max_resolution(&self) -> u32 {
        self.ctx.info.max_texture_2d.min(MAX_RESOLUTION)
    }

    /// Fragments one list holds: what one binding holds, or less where
    /// [`crate::gpu::Settings::fragment_limit`] says (at least 64).
    fn fragment_limit(&self) -> u32 {
        let device = (self.ctx.max_binding() / FRAG_BYTES).min(u32::MAX as u64 / 2) as u32;
        self.ctx
            .settings()
            .fragment_limit
            .map_or(device, |e| e.clamp(64, device))
    }

    /// Voxelizes `mesh`. `progress(stage, fraction)` is called as batches and chunks complete.
    pub fn voxelize(&self, mesh: &Mesh, opts: &VoxelizeOptions, progress: &mut dyn FnMut(&str, f64)) -> Result<Voxels> {
        let mut b = self.build(mesh, opts, progress)?;
        let voxels = self.read_voxels(&mut b)?;
        self.ctx.trace(b.wall, "compacted and read back");
        progress("voxelize", 1.0);
        let mut out = sort(voxels);
        self.ctx.trace(b.wall, "sorted");
        out.grid = b.grid;
        out.fragments = b.fragments;
        out.timings = b.timings();
        self.recycle(b);
        Ok(out)
    }

    /// Rasterizes, builds the octree and merges the fragments into their voxels, leaving all of
    /// it on the GPU with the voxel values compacted in place.
    pub(crate) fn build(
        &self,
        mesh: &Mesh,
        opts: &VoxelizeOptions,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<Built> {
        let wall = Instant::now();
        mesh.validate()?;
        let grid = Grid::resolve(mesh, opts.resolution, opts.origin, opts.size, self.max_resolution())?;
        let ctx = &*self.ctx;
        let max_frags = self.fragment_limit();
        let mesh = split_large(mesh, &grid, max_frags as u64 / 2);
        let mesh = &*mesh;
        let r = grid.resolution;
        let params = GridParams {
            has_colors: mesh.colors.is_some() as u32,
            ..grid_params(&grid, opts.mode)
        };

        let positions = ctx.storage_with("svo.mesh.positions", bytemuck::cast_slice(&mesh.positions), U::empty())?;
        let indices = ctx.storage_with("svo.mesh.indices", bytemuck::cast_slice(&mesh.triangles), U::empty())?;
        let colors: Vec<u32> = match &mesh.colors {
            Some(c) => c.iter().map(|c| u32::from_le_bytes(*c)).collect(),
            None => vec![0],
        };
        let colors = ctx.storage_with("svo.mesh.colors", bytemuck::cast_slice(&colors), U::empty())?;
        let mut b = self.start(grid, params, wall)?;
        let ntri = mesh.triangles.len() as u32;
        let batch_len = ntri.min(BATCH);
        let tris = ctx.buffer("svo.voxelize.triangles", batch_len as u64 * TRI_BYTES, U::STORAGE)?;
        let bounds = ctx.buffer("svo.voxelize.bounds", batch_len as u64 * 4, U::STORAGE | U::COPY_SRC)?;
        let bounds_staging = ctx.buffer(
            "svo.voxelize.bounds.readback",
            batch_len as u64 * 4,
            U::MAP_READ | U::COPY_DST,
        )?;
        let attachment = ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("svo.voxelize.attachment"),
            size: wgpu::Extent3d {
                width: r,
                height: r,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: ATTACHMENT_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        });
        let view = attachment.create_view(&Default::default());
        let raster = &self.pipes.raster;

        self.ctx.trace(wall, "uploaded");
        let mut frags: Option<Fragments> = None;

        for b0 in (0..ntri).step_by(BATCH as usize) {
            let n = (ntri - b0).min(BATCH);
            b.params.tri_count = n;
            ctx.queue.write_buffer(&b.uniform, 0, bytemuck::bytes_of(&b.params));
            // Setup: one record and one fragment bound per triangle.
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            {
                let bg = bind(
                    ctx,
                    &self.pipes.setup.get_bind_group_layout(0),
                    "svo.voxelize_setup",
                    &[
                        b.uniform.as_entire_buffer_binding(),
                        positions.as_entire_buffer_binding(),
                        wgpu::BufferBinding {
                            buffer: &indices,
                            offset: b0 as u64 * 12,
                            size: wgpu::BufferSize::new(n as u64 * 12),
                        },
                        colors.as_entire_buffer_binding(),
                        tris.as_entire_buffer_binding(),
                        bounds.as_entire_buffer_binding(),
                    ],
                );
                let timing = b.prof.compute("setup");
                compute_pass(
                    &mut enc,
                    "svo.voxelize_setup",
                    timing,
                    &self.pipes.setup,
                    &[bg],
                    Size::Invocations(n),
                );
            }
            enc.copy_buffer_to_buffer(&bounds, 0, &bounds_staging, 0, n as u64 * 4);
            b.prof.resolve(&mut enc);
            ctx.queue.submit([enc.finish()]);
            let tri_bounds = ctx.map_read_with(&bounds_staging, |b| as_u32s(&b[..n as usize * 4]))?;
            b.prof.collect(ctx)?;
            self.ctx.trace(wall, "setup read back");

            let chunks = plan_chunks(&tri_bounds, max_frags)?;
            let mut bound_done = 0u64;
            for &Chunk {
                start: c0,
                end: c1,
                bound,
            } in &chunks
            {
                let need = (bound.max(1) as u32).min(max_frags);
                if frags.as_ref().is_none_or(|f| f.cap < need) {
                    frags = Some(Fragments::new(ctx, need)?);
                }
                // Raster: the fragment count sizes the pools before the first insertion.
                loop {
                    let fl = frags.as_ref().expect("fragments");
                    b.params.frag_capacity = fl.cap;
                    ctx.queue.write_buffer(&b.uniform, 0, bytemuck::bytes_of(&b.params));
                    ctx.queue
                        .write_buffer(&b.counters, (C_FRAGS * 4) as u64, bytemuck::bytes_of(&0u32));
                    ctx.queue
                        .write_buffer(&b.counters, (C_FLAGS * 4) as u64, bytemuck::bytes_of(&0u32));
                    let mut enc = ctx.device.create_command_encoder(&Default::default());
                    self.record_raster(
                        &mut enc,
                        &mut b.prof,
                        raster,
                        &view,
                        &b.uniform,
                        &tris,
                        fl,
                        &b.counters,
                        &b.args,
                        c0..c1,
                    );
                    b.last = self.submit_and_read(enc, &mut b.prof, &b.counters, &b.staging)?;
                    self.ctx.trace(wall, "raster done");
                    if b.last[C_FLAGS] & FLAG_FRAG_OVERFLOW == 0 {
                        break;
                    }
                    // The bound was exceeded (it should not be): a larger list, and raster again.
                    let cap = (b.last[C_FRAGS] as u64).max(fl.cap as u64 * 2);
                    if cap > max_frags as u64 {
                        return Err(SvoError::OutOfMemory(format!(
                            "a chunk emitted {} fragments, more than one fragment list holds ({max_frags})",
                            b.last[C_FRAGS]
                        )));
                    }
                    frags = Some(Fragments::new(ctx, cap as u32)?);
                }
                let fl = frags.as_ref().expect("fragments");
                // Share of all the work done after this chunk (it sizes the accumulators once).
                bound_done += bound;
                let batch_share = bound_done as f64 / chunks.iter().map(|c| c.bound).sum::<u64>().max(1) as f64;
                let share = ((b0 as f64 + batch_share * n as f64) / ntri as f64).clamp(1e-3, 1.0);
                self.insert_and_merge(&mut b, fl, share)?;
                let done = b0 as f64 + c1 as f64;
                progress("voxelize", done / ntri as f64);
            }
        }
        drop(frags);
        self.compact(&mut b)?;
        self.ctx.trace(wall, "compacted");
        Ok(b)
    }

    /// Frees the pools kept from the last build (GPU scratch memory, the size of that build's).
    pub fn release_scratch(&self) {
        *self.pools.lock().unwrap_or_else(|p| p.into_inner()) = None;
    }

    /// Keeps a finished build's pools for the next build.
    pub(crate) fn recycle(&self, b: Built) {
        *self.pools.lock().unwrap_or_else(|p| p.into_inner()) = Some(Pools {
            flagged: b.flagged,
            nodes: b.nodes,
            store: b.store,
            acc: b.acc,
        });
    }

    /// The build state before any fragment: empty pools (the last build's, cleared, where kept)
    /// and counters (tile 0 holds the root).
    fn start(&self, grid: Grid, params: GridParams, wall: Instant) -> Result<Built> {
        let ctx = &*self.ctx;
        let kept = self.pools.lock().unwrap_or_else(|p| p.into_inner()).take();
        let pools = match kept {
            Some(p) => {
                // New tiles are cleared by the init step and voxel records written before they
                // are read; the root and the sums must start at zero.
                let mut enc = ctx.device.create_command_encoder(&Default::default());
                if let Some(page) = p.nodes.pages.first() {
                    enc.clear_buffer(page, 0, Some(32));
                }
                for buf in &p.acc.bufs {
                    enc.clear_buffer(buf, 0, None);
                }
                ctx.queue.submit([enc.finish()]);
                p
            }
            None => Pools {
                flagged: create_list(),
                nodes: NodePool::new(ctx)?,
                store: voxel_store(),
                acc: accumulators(),
            },
        };
        let uniform = ctx.buffer(
            "svo.voxelize.grid",
            std::mem::size_of::<GridParams>() as u64,
            U::STORAGE | U::COPY_DST,
        )?;
        ctx.queue.write_buffer(&uniform, 0, bytemuck::bytes_of(&params));
        Ok(Built {
            grid,
            params,
            uniform,
            counters: ctx.storage_with(
                "svo.voxelize.counters",
                bytemuck::cast_slice(&[0u32, 1, 0, 0, 0, 0, 0, 0]),
                U::COPY_SRC,
            )?,
            args: ctx.buffer("svo.voxelize.indirect", 48, U::STORAGE | U::INDIRECT)?,
            staging: ctx.buffer("svo.voxelize.counters.readback", 32, U::MAP_READ | U::COPY_DST)?,
            flagged: pools.flagged,
            nodes: pools.nodes,
            store: pools.store,
            acc: pools.acc,
            prof: Profiler::new(ctx)?,
            last: [0, 1, 0, 0, 0, 0, 0, 0],
            fragments: 0,
            wall,
        })
    }

    /// Inserts the fragment list `fl` (its count in `b.last`) into the octree and merges it into
    /// the voxels; `share` is the part of all the work done after it (for sizing).
    fn insert_and_merge(&self, b: &mut Built, fl: &Fragments, share: f64) -> Result<()> {
        let ctx = &*self.ctx;
        let nfrag = b.last[C_FRAGS];
        // Surfaces need about 1/3 node tile per new fragment; at most one new voxel each.
        // These are bounds, clamped to what the device holds: overflow grows the pools.
        let tiles = b.last[C_NODE_TILES]
            .saturating_add(nfrag / 3)
            .min(b.nodes.max_tiles(ctx));
        b.nodes.ensure(ctx, tiles.max(b.last[C_NODE_TILES] + 1), 1024)?;
        let voxels = b.last[C_VOXELS].saturating_add(nfrag).min(b.store.max_entries(ctx));
        b.store.ensure(ctx, voxels.max(b.last[C_VOXELS] + 1), 0)?;
        // A level flags at most one new node per fragment (and per new voxel).
        b.flagged.ensure(ctx, nfrag.clamp(1, b.flagged.max_entries(ctx)), 0)?;
        // Insert, growing the pools until nothing overflows (insertion is idempotent).
        loop {
            b.params.node_capacity = b.nodes.cap;
            b.params.voxel_capacity = b.store.cap;
            b.params.list_capacity = b.flagged.cap;
            ctx.queue.write_buffer(&b.uniform, 0, bytemuck::bytes_of(&b.params));
            ctx.queue
                .write_buffer(&b.counters, (C_FLAGS * 4) as u64, bytemuck::bytes_of(&[0u32, 0]));
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            self.record_insert(
                &mut enc,
                &mut b.prof,
                &b.uniform,
                fl,
                &b.nodes,
                &b.store,
                &b.flagged,
                &b.counters,
                &b.args,
                b.params.levels,
            );
            b.last = self.submit_and_read(enc, &mut b.prof, &b.counters, &b.staging)?;
            self.ctx.trace(b.wall, "insert done");
            let flags = b.last[C_FLAGS];
            if flags & (FLAG_NODE_OVERFLOW | FLAG_VOXEL_OVERFLOW) == 0 {
                break;
            }
            if flags & FLAG_NODE_OVERFLOW != 0 {
                b.nodes.ensure(ctx, b.last[C_NODE_TILES], 0)?;
            }
            if flags & FLAG_VOXEL_OVERFLOW != 0 {
                // The voxel store or the create list was full.
                if b.last[C_VOXELS] > b.store.cap {
                    b.store.ensure(ctx, b.last[C_VOXELS], 0)?;
                } else {
                    b.flagged.ensure(ctx, b.flagged.cap.saturating_add(1), 0)?;
                }
            }
        }
        b.fragments += nfrag as u64;
        // Voxels expected in all, from the share of the work done: chunked work then
        // allocates the accumulators once.
        let hint = (b.last[C_VOXELS] as f64 / share * 1.1).min(b.store.cap as f64);
        b.acc.ensure(ctx, b.last[C_VOXELS], hint as u32)?;
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        self.record_merge(
            &mut enc,
            &mut b.prof,
            &b.uniform,
            fl,
            &b.nodes,
            &b.acc,
            &b.counters,
            &b.args,
        );
        b.last = self.submit_and_read(enc, &mut b.prof, &b.counters, &b.staging)?;
        self.ctx.trace(b.wall, "merge done");
        Ok(())
    }

    #[allow(clippy::too_many_arguments)]
    fn record_raster(
        &self,
        enc: &mut wgpu::CommandEncoder,
        prof: &mut Profiler,
        pipeline: &wgpu::RenderPipeline,
        view: &wgpu::TextureView,
        uniform: &wgpu::Buffer,
        tris: &wgpu::Buffer,
        fl: &Fragments,
        counters: &wgpu::Buffer,
        args: &wgpu::Buffer,
        range: std::ops::Range<u32>,
    ) {
        let ctx = &*self.ctx;
        let bg = bind(
            ctx,
            &pipeline.get_bind_group_layout(0),
            "svo.voxelize_raster",
            &[
                uniform.as_entire_buffer_binding(),
                tris.as_entire_buffer_binding(),
                fl.frags.as_entire_buffer_binding(),
                counters.as_entire_buffer_binding(),
            ],
        );
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("svo.voxelize_raster"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view,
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
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &bg, &[]);
            pass.draw(range.start * 6..range.end * 6, 0..1);
        }
        self.record_fragment_args(enc, uniform, counters, args);
    }

    /// The fragment dispatches' workgroup counts, from the fragment counter.
    fn record_fragment_args(
        &self,
        enc: &mut wgpu::CommandEncoder,
        uniform: &wgpu::Buffer,
        counters: &wgpu::Buffer,
        args: &wgpu::Buffer,
    ) {
        let bg = bind(
            &self.ctx,
            &self.pipes.fragment_args.get_bind_group_layout(0),
            "svo.indirect_args",
            &[
                uniform.as_entire_buffer_binding(),
                counters.as_entire_buffer_binding(),
                args.as_entire_buffer_binding(),
            ],
        );
        // One invocation (workgroup size 1, so any invocation count gives one workgroup).
        compute_pass(
            enc,
            "svo.indirect_args",
            None,
            &self.pipes.fragment_args,
            &[bg],
            Size::Invocations(1),
        );
    }

    /// Builds from given voxel fragments instead of a raster pass (one fragment per voxel:
    /// `svo.build_octree` of a `Voxels`), in chunks of one fragment list.
    pub(crate) fn build_from_fragments(
        &self,
        grid: Grid,
        fragments: &[[u32; 4]],
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<Built> {
        let wall = Instant::now();
        let ctx = &*self.ctx;
        // The mode only steers the raster pass, which given fragments skip.
        let mut b = self.start(grid, grid_params(&grid, Mode::Conservative), wall)?;
        let limit = self.fragment_limit() as usize;
        let fl = Fragments::new(ctx, fragments.len().clamp(1, limit) as u32)?;
        b.params.frag_capacity = fl.cap;
        let total = fragments.len().max(1) as f64;
        let mut done = 0usize;
        for chunk in fragments.chunks(limit) {
            ctx.queue.write_buffer(&fl.frags, 0, bytemuck::cast_slice(chunk));
            ctx.queue.write_buffer(&b.uniform, 0, bytemuck::bytes_of(&b.params));
            let n = chunk.len() as u32;
            ctx.queue
                .write_buffer(&b.counters, (C_FRAGS * 4) as u64, bytemuck::bytes_of(&n));
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            self.record_fragment_args(&mut enc, &b.uniform, &b.counters, &b.args);
            // The count is known here: no read-back; the insertion's submission follows in order.
            ctx.queue.submit([enc.finish()]);
            b.last[C_FRAGS] = n;
            done += chunk.len();
            self.insert_and_merge(&mut b, &fl, done as f64 / total)?;
            progress("octree", done as f64 / total);
        }
        self.compact(&mut b)?;
        Ok(b)
    }

    /// The octree build proper, top-down: for each level 0 ..= L (L: the voxels) a flag, a create
    /// and an init step, each sized by indirect args the GPU writes from its counters.
    #[allow(clippy::too_many_arguments)]
    fn record_insert(
        &self,
        enc: &mut wgpu::CommandEncoder,
        prof: &mut Profiler,
        uniform: &wgpu::Buffer,
        fl: &Fragments,
        nodes: &NodePool,
        store: &Growable,
        flagged: &Growable,
        counters: &wgpu::Buffer,
        args: &wgpu::Buffer,
        levels: u32,
    ) {
        let ctx = &*self.ctx;
        let p = &self.pipes;
        let args_group = |pipe: &wgpu::ComputePipeline| {
            bind(
                ctx,
                &pipe.get_bind_group_layout(0),
                "svo.indirect_args",
                &[
                    uniform.as_entire_buffer_binding(),
                    counters.as_entire_buffer_binding(),
                    args.as_entire_buffer_binding(),
                ],
            )
        };
        let (create_args, init_args) = (args_group(&p.create_args), args_group(&p.init_args));
        let init = bind_numbered(
            ctx,
            &p.init,
            "svo.octree_init",
            [(0, uniform.as_entire_binding()), (2, counters.as_entire_binding())]
                .into_iter()
                .chain(nodes.page_entries())
                .collect(),
        );
        for l in 0..=levels {
            let level = self.levels[l as usize].as_entire_binding();
            let mut entries = vec![
                (0, uniform.as_entire_binding()),
                (1, level.clone()),
                (2, fl.frags.as_entire_binding()),
                (3, fl.node.as_entire_binding()),
                (5, counters.as_entire_binding()),
                (6, flagged.bufs[0].as_entire_binding()),
            ];
            entries.extend(nodes.page_entries());
            let flag = bind_numbered(ctx, &p.flag, "svo.octree_flag", entries);
            let mut entries = vec![
                (0, uniform.as_entire_binding()),
                (1, level),
                (2, fl.frags.as_entire_binding()),
                (4, counters.as_entire_binding()),
                (5, flagged.bufs[0].as_entire_binding()),
                (6, nodes.meta.bufs[0].as_entire_binding()),
                (7, store.bufs[0].as_entire_binding()),
                (8, store.bufs[1].as_entire_binding()),
            ];
            entries.extend(nodes.page_entries());
            let create = bind_numbered(ctx, &p.create, "svo.octree_create", entries);
            let t = prof.compute("flag");
            compute_pass(enc, "svo.octree_flag", t, &p.flag, &[flag], Size::Indirect(args, 0));
            compute_pass(
                enc,
                "svo.indirect_args",
                None,
                &p.create_args,
                std::slice::from_ref(&create_args),
                Size::Invocations(1),
            );
            let t = prof.compute("create");
            compute_pass(
                enc,
                "svo.octree_create",
                t,
                &p.create,
                &[create],
                Size::Indirect(args, 16),
            );
            compute_pass(
                enc,
                "svo.indirect_args",
                None,
                &p.init_args,
                std::slice::from_ref(&init_args),
                Size::Invocations(1),
            );
            let t = prof.compute("init");
            compute_pass(
                enc,
                "svo.octree_init",
                t,
                &p.init,
                std::slice::from_ref(&init),
                Size::Indirect(args, 32),
            );
        }
    }

    /// Submits `enc` with a copy of the counters, waits, and returns them.
    fn submit_and_read(
        &self,
        mut enc: wgpu::CommandEncoder,
        prof: &mut Profiler,
        counters: &wgpu::Buffer,
        staging: &wgpu::Buffer,
    ) -> Result<[u32; 8]> {
        enc.copy_buffer_to_buffer(counters, 0, staging, 0, 32);
        prof.resolve(&mut enc);
        self.ctx.queue.submit([enc.finish()]);
        let v = as_u32s(&self.ctx.map_read(staging, 32)?);
        prof.collect(&self.ctx)?;
        Ok(std::array::from_fn(|i| v[i]))
    }

    #[allow(clippy::too_many_arguments)]
    fn record_merge(
        &self,
        enc: &mut wgpu::CommandEncoder,
        prof: &mut Profiler,
        uniform: &wgpu::Buffer,
        fl: &Fragments,
        nodes: &NodePool,
        acc: &Growable,
        counters: &wgpu::Buffer,
        args: &wgpu::Buffer,
    ) {
        let mut entries = vec![
            (0, uniform.as_entire_binding()),
            (1, fl.frags.as_entire_binding()),
            (2, fl.node.as_entire_binding()),
            (4, counters.as_entire_binding()),
        ];
        entries.extend(
            acc.bufs
                .iter()
                .enumerate()
                .map(|(i, b)| (5 + i as u32, b.as_entire_binding())),
        );
        entries.extend(nodes.page_entries());
        let bg = bind_numbered(&self.ctx, &self.pipes.merge, "svo.voxels_merge", entries);
        let timing = prof.compute("merge");
        compute_pass(
            enc,
            "svo.voxels_merge",
            timing,
            &self.pipes.merge,
            &[bg],
            Size::Indirect(args, 0),
        );
    }

    /// Turns the sums into voxel values in place.
    fn compact(&self, b: &mut Built) -> Result<()> {
        let ctx = &*self.ctx;
        let k = b.voxel_count();
        b.params.voxel_count = k;
        ctx.queue.write_buffer(&b.uniform, 0, bytemuck::bytes_of(&b.params));
        let mut buffers = vec![b.uniform.as_entire_buffer_binding()];
        buffers.extend(
            b.store
                .bufs
                .iter()
                .chain(&b.acc.bufs)
                .map(|b| b.as_entire_buffer_binding()),
        );
        let bg = bind(
            ctx,
            &self.pipes.compact.get_bind_group_layout(0),
            "svo.voxels_compact",
            &buffers,
        );
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        let timing = b.prof.compute("compact");
        compute_pass(
            &mut enc,
            "svo.voxels_compact",
            timing,
            &self.pipes.compact,
            &[bg],
            Size::Invocations(k),
        );
        b.prof.resolve(&mut enc);
        ctx.queue.submit([enc.finish()]);
        b.prof.collect(ctx)
    }

    /// Reads the compacted voxels back (unsorted).
    fn read_voxels(&self, b: &mut Built) -> Result<Voxels> {
        let ctx = &*self.ctx;
        let k = b.voxel_count();
        // x, y, z, colour, nx, ny, nz, coverage: k words each, through one staging buffer.
        let part = k as u64 * 4;
        let staging = ctx.buffer("svo.voxels.readback", (part * 8).max(4), U::MAP_READ | U::COPY_DST)?;
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        if part > 0 {
            for (i, buf) in b.acc.bufs.iter().enumerate() {
                enc.copy_buffer_to_buffer(buf, 0, &staging, i as u64 * part, part);
            }
        }
        ctx.queue.submit([enc.finish()]);
        ctx.map_read_with(&staging, |bytes| {
            let word = |a: usize| -> &[u8] { &bytes[a * part as usize..(a + 1) * part as usize] };
            let u = |a: usize| bytemuck::pod_collect_to_vec::<u8, u32>(word(a));
            let f = |a: usize| bytemuck::pod_collect_to_vec::<u8, f32>(word(a));
            let (x, y, z) = (u(0), u(1), u(2));
            let (nx, ny, nz) = (f(4), f(5), f(6));
            Voxels {
                coords: (0..k as usize).map(|i| [x[i], y[i], z[i]]).collect(),
                colors: u(3).into_iter().map(u32::to_le_bytes).collect(),
                normals: (0..k as usize).map(|i| [nx[i], ny[i], nz[i]]).collect(),
                coverage: f(7),
                ..Voxels::default()
            }
        })
    }
}

/// A voxelization left on the GPU: the octree's node pool (with each tile's metadata), the voxel
/// store and the compacted per-voxel values (acc: x, y, z, colour, nx, ny, nz, coverage).
pub(crate) struct Built {
    pub grid: Grid,
    pub params: GridParams,
    pub uniform: wgpu::Buffer,
    counters: wgpu::Buffer,
    args: wgpu::Buffer,
    staging: wgpu::Buffer,
    flagged: Growable,
    pub nodes: NodePool,
    pub store: Growable,
    pub acc: Growable,
    pub prof: Profiler,
    pub last: [u32; 8],
    pub fragments: u64,
    pub wall: Instant,
}

impl Built {
    pub fn voxel_count(&self) -> u32 {
        self.last[C_VOXELS]
    }

    /// Node tiles allocated, including tile 0 (which holds only the root).
    pub fn tile_count(&self) -> u32 {
        self.last[C_NODE_TILES]
    }

    /// GPU milliseconds per stage, then `total` (their sum) and `wall`.
    pub fn timings(&self) -> Vec<(String, f64)> {
        let mut timings = self.prof.totals();
        let total: f64 = timings.iter().map(|t| t.1).sum();
        timings.push(("total".into(), total));
        timings.push(("wall".into(), self.wall.elapsed().as_secs_f64() * 1e3));
        timings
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
