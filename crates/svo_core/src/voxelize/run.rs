//! Drives the voxelizer's passes: batches, chunks, pool growth and compaction.

use super::grid::{Grid, MAX_RESOLUTION};
use super::pipelines::{bind, GridParams, Pipelines, ATTACHMENT_FORMAT, FRAG_BYTES, TRI_BYTES};
use super::split::split_large;
use super::{Mode, VoxelizeOptions, Voxels};
use crate::error::{Result, SvoError};
use crate::gpu::{workgroups, Context, Profiler};
use crate::mesh::Mesh;
use std::sync::Arc;
use std::time::Instant;
use wgpu::BufferUsages as U;

/// Conservative tolerance, in voxels: EPS_ABS + R * EPS_PER_VOXEL (python/svo/reference.py: eps).
const EPS_ABS: f32 = 1e-5;
const EPS_PER_VOXEL: f32 = 1e-6;
/// Triangles set up at once (a multiple of 64, so index-buffer offsets stay 256-byte aligned).
const BATCH: u32 = 1 << 18;
/// Leaf accumulator arrays: r, g, b, a, nx, ny, nz, count|mask.
const ACC: usize = 8;
// Counter indices, as in shaders/common/grid.wgsl.
const C_FRAGS: usize = 0;
const C_NODE_TILES: usize = 1;
const C_LEAF_TILES: usize = 2;
const C_FLAGS: usize = 3;
const C_OUT: usize = 4;
const C_VOXELS: usize = 5;
const FLAG_FRAG_OVERFLOW: u32 = 1;
const FLAG_POOL_OVERFLOW: u32 = 2 | 4;

/// Voxelizes meshes on one GPU context; pipelines are compiled once and reused.
pub struct Voxelizer {
    ctx: Arc<Context>,
    pipes: Pipelines,
    levels: Vec<wgpu::Buffer>,
}

/// Capacity to grow to: at least `need`, at least double, at most `max`.
fn grown(cap: u32, need: u32, max: u32, what: &str) -> Result<u32> {
    if need <= cap {
        return Ok(cap);
    }
    if need > max {
        return Err(SvoError::OutOfMemory(format!(
            "the {what} needs {need} tiles, more than this device binds ({max}): lower the resolution"
        )));
    }
    Ok((cap as u64 * 2).max(need as u64 * 5 / 4).min(max as u64) as u32)
}

/// Replaces `old` by a zeroed buffer of `size` bytes holding old's contents.
fn copy_grow(
    ctx: &Context,
    enc: &mut wgpu::CommandEncoder,
    old: &wgpu::Buffer,
    label: &str,
    size: u64,
) -> Result<wgpu::Buffer> {
    let new = ctx.buffer(label, size, U::STORAGE | U::COPY_SRC | U::COPY_DST)?;
    enc.copy_buffer_to_buffer(old, 0, &new, 0, old.size());
    Ok(new)
}

/// The sparse octree's node pool (2x2x2 tiles of child pointers) and the leaf tiles' origins.
struct Pools {
    node_cap: u32,
    leaf_cap: u32,
    nodes: wgpu::Buffer,
    leaf_origin: wgpu::Buffer,
}

impl Pools {
    fn new(ctx: &Context, node_cap: u32, leaf_cap: u32) -> Result<Pools> {
        let u = U::STORAGE | U::COPY_SRC | U::COPY_DST;
        Ok(Pools {
            node_cap,
            leaf_cap,
            nodes: ctx.buffer("svo.octree.nodes", node_cap as u64 * 32, u)?,
            leaf_origin: ctx.buffer("svo.octree.leaf_origin", leaf_cap as u64 * 8, u)?,
        })
    }

    /// Grows to hold at least the given tile counts, keeping the contents.
    fn grow(&mut self, ctx: &Context, node_need: u32, leaf_need: u32, max_tiles: u32) -> Result<()> {
        let node_cap = grown(self.node_cap, node_need, max_tiles, "octree node pool")?;
        let leaf_cap = grown(self.leaf_cap, leaf_need, max_tiles, "octree leaf pool")?;
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        self.nodes = copy_grow(ctx, &mut enc, &self.nodes, "svo.octree.nodes", node_cap as u64 * 32)?;
        self.leaf_origin = copy_grow(
            ctx,
            &mut enc,
            &self.leaf_origin,
            "svo.octree.leaf_origin",
            leaf_cap as u64 * 8,
        )?;
        ctx.queue.submit([enc.finish()]);
        self.node_cap = node_cap;
        self.leaf_cap = leaf_cap;
        Ok(())
    }
}

/// Per leaf voxel sums (r, g, b, a, nx, ny, nz, count|mask), one array each, sized to the leaf
/// tiles actually allocated.
struct Accumulators {
    tiles: u32,
    bufs: Vec<wgpu::Buffer>,
}

impl Accumulators {
    /// Holds at least `need` tiles; when it must (re)allocate, at least `hint` (the expected total),
    /// so that chunked work grows it once instead of doubling and copying.
    fn ensure(this: &mut Option<Accumulators>, ctx: &Context, need: u32, hint: u32, max_tiles: u32) -> Result<()> {
        let size = |tiles: u32| tiles as u64 * 32;
        let hint = hint.min(max_tiles);
        match this {
            None => {
                let tiles = grown(0, need.max(1), max_tiles, "leaf accumulator")?.max(hint);
                let bufs = (0..ACC)
                    .map(|_| {
                        ctx.buffer(
                            "svo.voxels.accumulators",
                            size(tiles),
                            U::STORAGE | U::COPY_SRC | U::COPY_DST,
                        )
                    })
                    .collect::<Result<_>>()?;
                *this = Some(Accumulators { tiles, bufs });
            }
            Some(acc) if acc.tiles < need => {
                let tiles = grown(acc.tiles, need, max_tiles, "leaf accumulator")?.max(hint);
                let mut enc = ctx.device.create_command_encoder(&Default::default());
                for b in acc.bufs.iter_mut() {
                    *b = copy_grow(ctx, &mut enc, b, "svo.voxels.accumulators", size(tiles))?;
                }
                ctx.queue.submit([enc.finish()]);
                acc.tiles = tiles;
            }
            Some(_) => {}
        }
        Ok(())
    }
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
            frags: ctx.buffer("svo.voxelize.fragments", cap as u64 * FRAG_BYTES, U::STORAGE)?,
            node: ctx.buffer("svo.voxelize.fragment_nodes", cap as u64 * 4, U::STORAGE)?,
        })
    }
}

/// With SVO_TRACE set, prints wall-clock milliseconds since `start` at each named step.
fn trace(start: Instant, what: &str) {
    static ON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    if *ON.get_or_init(|| std::env::var_os("SVO_TRACE").is_some()) {
        eprintln!("svo trace: {:9.2} ms  {what}", start.elapsed().as_secs_f64() * 1e3);
    }
}

fn as_u32s(bytes: &[u8]) -> Vec<u32> {
    bytemuck::pod_collect_to_vec(bytes)
}

impl Voxelizer {
    pub fn new(ctx: Arc<Context>) -> Voxelizer {
        let pipes = Pipelines::new(&ctx);
        let levels = (0..32u32)
            .map(|l| {
                let b = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("svo.octree.level"),
                    size: 16,
                    usage: U::UNIFORM | U::COPY_DST,
                    mapped_at_creation: false,
                });
                ctx.queue.write_buffer(&b, 0, bytemuck::cast_slice(&[l, 0, 0, 0]));
                b
            })
            .collect();
        Voxelizer { ctx, pipes, levels }
    }

    pub fn context(&self) -> &Arc<Context> {
        &self.ctx
    }

    /// Largest resolution this device can rasterize (its largest 2-D texture).
    pub fn max_resolution(&self) -> u32 {
        self.ctx.limits.max_texture_dimension_2d.min(MAX_RESOLUTION)
    }

    /// Fragments one list holds: what one binding holds, or less where `SVO_FRAGMENT_LIMIT` says
    /// (tests use it to exercise chunking and triangle splitting on small meshes).
    fn fragment_limit(&self) -> u32 {
        let device = (self.max_binding() / FRAG_BYTES).min(u32::MAX as u64 / 2) as u32;
        let env = std::env::var("SVO_FRAGMENT_LIMIT")
            .ok()
            .and_then(|v| v.parse::<u32>().ok());
        env.map_or(device, |e| e.clamp(64, device))
    }

    fn max_binding(&self) -> u64 {
        self.ctx
            .limits
            .max_storage_buffer_binding_size
            .min(self.ctx.limits.max_buffer_size)
    }

    /// Voxelizes `mesh`. `progress(stage, fraction)` is called as batches and chunks complete.
    pub fn voxelize(&self, mesh: &Mesh, opts: &VoxelizeOptions, progress: &mut dyn FnMut(&str, f64)) -> Result<Voxels> {
        let wall = Instant::now();
        mesh.validate()?;
        let grid = Grid::resolve(mesh, opts.resolution, opts.origin, opts.size, self.max_resolution())?;
        let ctx = &*self.ctx;
        let max_frags = self.fragment_limit();
        let mesh = split_large(mesh, &grid, max_frags as u64 / 2);
        let mesh = &*mesh;
        let r = grid.resolution;
        let mut params = GridParams {
            origin: grid.origin,
            inv_h: r as f32 / grid.size,
            resolution: r,
            levels: grid.levels(),
            mode: (opts.mode == Mode::Conservative) as u32,
            // Tolerance (voxels) for float32 rounding of positions and products, which grows with R.
            eps: EPS_ABS + r as f32 * EPS_PER_VOXEL,
            has_colors: mesh.colors.is_some() as u32,
            ..Default::default()
        };

        let positions = ctx.storage_with("svo.mesh.positions", bytemuck::cast_slice(&mesh.positions), U::empty())?;
        let indices = ctx.storage_with("svo.mesh.indices", bytemuck::cast_slice(&mesh.triangles), U::empty())?;
        let colors: Vec<u32> = match &mesh.colors {
            Some(c) => c.iter().map(|c| u32::from_le_bytes(*c)).collect(),
            None => vec![0],
        };
        let colors = ctx.storage_with("svo.mesh.colors", bytemuck::cast_slice(&colors), U::empty())?;
        let uniform = ctx.buffer(
            "svo.voxelize.grid",
            std::mem::size_of::<GridParams>() as u64,
            U::UNIFORM | U::COPY_DST,
        )?;
        let counters = ctx.storage_with(
            "svo.voxelize.counters",
            bytemuck::cast_slice(&[0u32, 1, 1, 0, 0, 0, 0, 0]),
            U::COPY_SRC,
        )?;
        let args = ctx.buffer("svo.voxelize.indirect", 16, U::STORAGE | U::INDIRECT)?;
        let staging = ctx.buffer("svo.voxelize.counters.readback", 32, U::MAP_READ | U::COPY_DST)?;
        let ntri = mesh.triangles.len() as u32;
        let batch_len = ntri.min(BATCH);
        let tris = ctx.buffer("svo.voxelize.triangles", batch_len as u64 * TRI_BYTES, U::STORAGE)?;
        let bounds = ctx.buffer("svo.voxelize.bounds", batch_len as u64 * 4, U::STORAGE | U::COPY_SRC)?;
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
        let max_tiles = (self.max_binding() / 32).min(i32::MAX as u64) as u32;

        trace(wall, "uploaded");
        let mut prof = Profiler::new(ctx)?;
        let mut pools: Option<Pools> = None;
        let mut acc: Option<Accumulators> = None;
        let mut frags: Option<Fragments> = None;
        let mut fragments_total = 0u64;
        let mut last = [0u32, 1, 1, 0, 0, 0, 0, 0];

        for b0 in (0..ntri).step_by(BATCH as usize) {
            let n = (ntri - b0).min(BATCH);
            params.tri_count = n;
            ctx.queue.write_buffer(&uniform, 0, bytemuck::bytes_of(&params));
            // Setup: one record and one fragment bound per triangle.
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            {
                let bg = bind(
                    ctx,
                    &self.pipes.setup.get_bind_group_layout(0),
                    "svo.voxelize_setup",
                    &[
                        uniform.as_entire_buffer_binding(),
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
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("svo.voxelize_setup"),
                    timestamp_writes: prof.compute("setup"),
                });
                pass.set_pipeline(&self.pipes.setup);
                pass.set_bind_group(0, &bg, &[]);
                let (x, y) = workgroups(n);
                pass.dispatch_workgroups(x, y, 1);
            }
            prof.resolve(&mut enc);
            ctx.queue.submit([enc.finish()]);
            let tri_bounds = as_u32s(&ctx.read_back(&bounds, 0, n as u64 * 4)?);
            prof.collect(ctx)?;
            trace(wall, "setup read back");

            // Chunks of consecutive triangles whose fragment bounds fit one fragment list.
            let mut chunks: Vec<(u32, u32, u64)> = Vec::new();
            let (mut start, mut sum) = (0u32, 0u64);
            for (t, &b) in tri_bounds.iter().enumerate() {
                let b = b as u64;
                if b > max_frags as u64 {
                    return Err(SvoError::OutOfMemory(format!(
                        "one triangle may emit {b} fragments, more than one fragment list holds ({max_frags}): lower the resolution"
                    )));
                }
                if sum + b > max_frags as u64 {
                    chunks.push((start, t as u32, sum));
                    start = t as u32;
                    sum = 0;
                }
                sum += b;
            }
            chunks.push((start, n, sum));
            let mut bound_done = 0u64;
            for &(c0, c1, bound) in &chunks {
                let need = (bound.max(1) as u32).min(max_frags);
                if frags.as_ref().is_none_or(|f| f.cap < need) {
                    frags = Some(Fragments::new(ctx, need)?);
                }
                // Raster: the fragment count sizes the pools before the first insertion.
                loop {
                    let fl = frags.as_ref().expect("fragments");
                    params.frag_capacity = fl.cap;
                    ctx.queue.write_buffer(&uniform, 0, bytemuck::bytes_of(&params));
                    ctx.queue
                        .write_buffer(&counters, (C_FRAGS * 4) as u64, bytemuck::bytes_of(&0u32));
                    ctx.queue
                        .write_buffer(&counters, (C_FLAGS * 4) as u64, bytemuck::bytes_of(&0u32));
                    let mut enc = ctx.device.create_command_encoder(&Default::default());
                    self.record_raster(
                        &mut enc,
                        &mut prof,
                        raster,
                        &view,
                        &uniform,
                        &tris,
                        fl,
                        &counters,
                        &args,
                        c0..c1,
                    );
                    last = self.submit_and_read(enc, &mut prof, &counters, &staging)?;
                    trace(wall, "raster done");
                    if last[C_FLAGS] & FLAG_FRAG_OVERFLOW == 0 {
                        break;
                    }
                    // The bound was exceeded (it should not be): a larger list, and raster again.
                    let cap = (last[C_FRAGS] as u64).max(fl.cap as u64 * 2);
                    if cap > max_frags as u64 {
                        return Err(SvoError::OutOfMemory(format!(
                            "a chunk emitted {} fragments, more than one fragment list holds ({max_frags})",
                            last[C_FRAGS]
                        )));
                    }
                    frags = Some(Fragments::new(ctx, cap as u32)?);
                }
                let fl = frags.as_ref().expect("fragments");
                let nfrag = last[C_FRAGS];
                if pools.is_none() {
                    // Surfaces give about 1/4 leaf tile and 1/12 node tile per fragment.
                    let node = (nfrag as u64 / 6).clamp(1024, max_tiles as u64) as u32;
                    let leaf = (nfrag as u64 / 2).clamp(1024, max_tiles as u64) as u32;
                    pools = Some(Pools::new(ctx, node, leaf)?);
                }
                // Insert, growing the pools until nothing overflows (insertion is idempotent).
                loop {
                    let pool = pools.as_ref().expect("pools");
                    params.node_capacity = pool.node_cap;
                    params.leaf_capacity = pool.leaf_cap;
                    ctx.queue.write_buffer(&uniform, 0, bytemuck::bytes_of(&params));
                    ctx.queue
                        .write_buffer(&counters, (C_FLAGS * 4) as u64, bytemuck::bytes_of(&0u32));
                    let mut enc = ctx.device.create_command_encoder(&Default::default());
                    self.record_insert(&mut enc, &mut prof, &uniform, fl, pool, &counters, &args, params.levels);
                    last = self.submit_and_read(enc, &mut prof, &counters, &staging)?;
                    trace(wall, "insert done");
                    if last[C_FLAGS] & FLAG_POOL_OVERFLOW == 0 {
                        break;
                    }
                    pools
                        .as_mut()
                        .expect("pools")
                        .grow(ctx, last[C_NODE_TILES], last[C_LEAF_TILES], max_tiles)?;
                }
                fragments_total += nfrag as u64;
                // Leaf tiles expected in all, from the share of the fragment bound done so far.
                bound_done += bound;
                let batch_share = bound_done as f64 / chunks.iter().map(|c| c.2).sum::<u64>().max(1) as f64;
                let share = ((b0 as f64 + batch_share * n as f64) / ntri as f64).clamp(1e-3, 1.0);
                let hint =
                    (last[C_LEAF_TILES] as f64 / share * 1.1).min(pools.as_ref().expect("pools").leaf_cap as f64);
                Accumulators::ensure(&mut acc, ctx, last[C_LEAF_TILES], hint as u32, max_tiles)?;
                trace(wall, "accumulators allocated");
                let mut enc = ctx.device.create_command_encoder(&Default::default());
                let (pool, accs) = (pools.as_ref().expect("pools"), acc.as_ref().expect("accumulators"));
                self.record_merge(&mut enc, &mut prof, &uniform, fl, pool, accs, &counters, &args);
                last = self.submit_and_read(enc, &mut prof, &counters, &staging)?;
                trace(wall, "merge done");
                let done = b0 as f64 + c1 as f64;
                progress("voxelize", done / ntri as f64);
            }
        }
        drop(frags);

        let (pools, acc) = (pools.expect("at least one chunk"), acc.expect("at least one chunk"));
        let leaf_tiles = last[C_LEAF_TILES].min(pools.leaf_cap);
        let voxels = self.compact(
            &mut prof,
            &mut params,
            &uniform,
            &counters,
            &pools,
            &acc,
            leaf_tiles,
            last[C_VOXELS],
        )?;
        trace(wall, "compacted and read back");
        progress("voxelize", 1.0);
        let mut out = sort(voxels);
        trace(wall, "sorted");
        out.grid = grid;
        out.fragments = fragments_total;
        let mut timings = prof.totals();
        let total: f64 = timings.iter().map(|t| t.1).sum();
        timings.push(("total".into(), total));
        timings.push(("wall".into(), wall.elapsed().as_secs_f64() * 1e3));
        out.timings = timings;
        Ok(out)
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
        let bg = bind(
            ctx,
            &self.pipes.fragment_args.get_bind_group_layout(0),
            "svo.indirect_args",
            &[
                uniform.as_entire_buffer_binding(),
                counters.as_entire_buffer_binding(),
                args.as_entire_buffer_binding(),
            ],
        );
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("svo.indirect_args"),
            timestamp_writes: None,
        });
        pass.set_pipeline(&self.pipes.fragment_args);
        pass.set_bind_group(0, &bg, &[]);
        pass.dispatch_workgroups(1, 1, 1);
    }

    #[allow(clippy::too_many_arguments)]
    fn record_insert(
        &self,
        enc: &mut wgpu::CommandEncoder,
        prof: &mut Profiler,
        uniform: &wgpu::Buffer,
        fl: &Fragments,
        pool: &Pools,
        counters: &wgpu::Buffer,
        args: &wgpu::Buffer,
        levels: u32,
    ) {
        let ctx = &*self.ctx;
        let layout = self.pipes.insert.get_bind_group_layout(0);
        let groups: Vec<wgpu::BindGroup> = (0..levels)
            .map(|l| {
                bind(
                    ctx,
                    &layout,
                    "svo.octree_insert",
                    &[
                        uniform.as_entire_buffer_binding(),
                        self.levels[l as usize].as_entire_buffer_binding(),
                        fl.frags.as_entire_buffer_binding(),
                        fl.node.as_entire_buffer_binding(),
                        pool.nodes.as_entire_buffer_binding(),
                        pool.leaf_origin.as_entire_buffer_binding(),
                        counters.as_entire_buffer_binding(),
                    ],
                )
            })
            .collect();
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("svo.octree_insert"),
            timestamp_writes: prof.compute("octree"),
        });
        pass.set_pipeline(&self.pipes.insert);
        for bg in &groups {
            pass.set_bind_group(0, bg, &[]);
            pass.dispatch_workgroups_indirect(args, 0);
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
        pool: &Pools,
        acc: &Accumulators,
        counters: &wgpu::Buffer,
        args: &wgpu::Buffer,
    ) {
        let mut buffers = vec![
            uniform.as_entire_buffer_binding(),
            fl.frags.as_entire_buffer_binding(),
            fl.node.as_entire_buffer_binding(),
            pool.nodes.as_entire_buffer_binding(),
            counters.as_entire_buffer_binding(),
        ];
        buffers.extend(acc.bufs.iter().map(|b| b.as_entire_buffer_binding()));
        let bg = bind(
            &self.ctx,
            &self.pipes.merge.get_bind_group_layout(0),
            "svo.voxels_merge",
            &buffers,
        );
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("svo.voxels_merge"),
            timestamp_writes: prof.compute("merge"),
        });
        pass.set_pipeline(&self.pipes.merge);
        pass.set_bind_group(0, &bg, &[]);
        pass.dispatch_workgroups_indirect(args, 0);
    }

    /// One entry per occupied leaf voxel, in ranges of leaf slots whose outputs fit a binding.
    /// `voxels` (counted by the merge) sizes the outputs exactly.
    #[allow(clippy::too_many_arguments)]
    fn compact(
        &self,
        prof: &mut Profiler,
        params: &mut GridParams,
        uniform: &wgpu::Buffer,
        counters: &wgpu::Buffer,
        pools: &Pools,
        acc: &Accumulators,
        leaf_tiles: u32,
        voxels: u32,
    ) -> Result<Voxels> {
        let ctx = &*self.ctx;
        let slots = leaf_tiles as u64 * 8;
        let per_range = (self.max_binding() / 12).min(1 << 26);
        let mut out = Voxels::default();
        let mut s0 = 0u64;
        while s0 < slots {
            let n = (slots - s0).min(per_range) as u32;
            let cap = n.min(voxels.max(1)) as u64;
            params.slot_offset = s0 as u32;
            params.slot_count = n;
            ctx.queue.write_buffer(uniform, 0, bytemuck::bytes_of(params));
            ctx.queue
                .write_buffer(counters, (C_OUT * 4) as u64, bytemuck::bytes_of(&0u32));
            let u = U::STORAGE | U::COPY_SRC;
            // coords, colours, normals, coverage: 12 + 4 + 12 + 4 bytes a voxel.
            let widths = [12u64, 4, 12, 4];
            let outs: Vec<wgpu::Buffer> = widths
                .iter()
                .map(|w| ctx.buffer("svo.voxels.out", cap * w, u))
                .collect::<Result<_>>()?;
            let mut buffers = vec![
                uniform.as_entire_buffer_binding(),
                pools.leaf_origin.as_entire_buffer_binding(),
                counters.as_entire_buffer_binding(),
            ];
            buffers.extend(acc.bufs.iter().map(|b| b.as_entire_buffer_binding()));
            buffers.extend(outs.iter().map(|b| b.as_entire_buffer_binding()));
            let bg = bind(
                ctx,
                &self.pipes.compact.get_bind_group_layout(0),
                "svo.voxels_compact",
                &buffers,
            );
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("svo.voxels_compact"),
                    timestamp_writes: prof.compute("compact"),
                });
                pass.set_pipeline(&self.pipes.compact);
                pass.set_bind_group(0, &bg, &[]);
                let (x, y) = workgroups(n);
                pass.dispatch_workgroups(x, y, 1);
            }
            // All four outputs and the count come back through one staging buffer.
            let total: u64 = widths.iter().map(|w| cap * w).sum::<u64>() + 16;
            let staging = ctx.buffer("svo.voxels.readback", total, U::MAP_READ | U::COPY_DST)?;
            let mut offset = 16;
            enc.copy_buffer_to_buffer(counters, (C_OUT * 4) as u64, &staging, 0, 4);
            for (b, w) in outs.iter().zip(widths) {
                enc.copy_buffer_to_buffer(b, 0, &staging, offset, cap * w);
                offset += cap * w;
            }
            prof.resolve(&mut enc);
            ctx.queue.submit([enc.finish()]);
            let k = ctx.map_read_with(&staging, |bytes| {
                let k = u32::from_le_bytes(bytes[0..4].try_into().expect("4 bytes")) as u64;
                if k > cap {
                    return k;
                }
                // Each part is read straight from the mapped buffer into its typed array.
                let mut at = 16usize;
                let mut part = |w: u64| {
                    let p = &bytes[at..at + (k * w) as usize];
                    at += (cap * w) as usize;
                    p
                };
                out.coords
                    .extend(bytemuck::pod_collect_to_vec::<u8, [u32; 3]>(part(12)));
                out.colors.extend(bytemuck::pod_collect_to_vec::<u8, [u8; 4]>(part(4)));
                out.normals
                    .extend(bytemuck::pod_collect_to_vec::<u8, [f32; 3]>(part(12)));
                out.coverage.extend(bytemuck::pod_collect_to_vec::<u8, f32>(part(4)));
                k
            })?;
            prof.collect(ctx)?;
            if k > cap {
                return Err(SvoError::Gpu(format!(
                    "compaction found {k} voxels where the merge counted {voxels}"
                )));
            }
            s0 += n as u64;
        }
        Ok(out)
    }
}

/// Orders voxels by (x, y, z) so that results are deterministic: an LSD radix sort of the
/// indices by their keys, 16 bits a pass, linear in the voxel count.
fn sort(v: Voxels) -> Voxels {
    let top = v.coords.iter().flatten().copied().max().unwrap_or(0);
    let bits = 32 - top.leading_zeros();
    let keys: Vec<u64> = v
        .coords
        .iter()
        .map(|c| ((c[0] as u64) << (2 * bits)) | ((c[1] as u64) << bits) | c[2] as u64)
        .collect();
    let mut order: Vec<u32> = (0..keys.len() as u32).collect();
    let mut next = vec![0u32; keys.len()];
    let passes = (3 * bits).div_ceil(16).max(1);
    for shift in (0..passes).map(|p| p * 16) {
        let digit = |i: u32| ((keys[i as usize] >> shift) & 0xffff) as usize;
        let mut start = vec![0usize; 1 << 16];
        for &i in &order {
            start[digit(i)] += 1;
        }
        let mut sum = 0;
        for s in start.iter_mut() {
            let n = *s;
            *s = sum;
            sum += n;
        }
        for &i in &order {
            let d = digit(i);
            next[start[d]] = i;
            start[d] += 1;
        }
        std::mem::swap(&mut order, &mut next);
    }
    let pick = |i: &u32| *i as usize;
    Voxels {
        coords: order.iter().map(|i| v.coords[pick(i)]).collect(),
        colors: order.iter().map(|i| v.colors[pick(i)]).collect(),
        normals: order.iter().map(|i| v.normals[pick(i)]).collect(),
        coverage: order.iter().map(|i| v.coverage[pick(i)]).collect(),
        ..Voxels::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sort_orders_by_x_then_y_then_z() {
        let coords = vec![
            [3, 0, 0],
            [0, 65535, 2],
            [0, 65535, 1],
            [1, 0, 0],
            [0, 0, 70000 & 0xffff],
        ];
        let v = Voxels {
            colors: (0..5u8).map(|i| [i; 4]).collect(),
            normals: vec![[0.0; 3]; 5],
            coverage: (0..5).map(|i| i as f32).collect(),
            coords,
            ..Voxels::default()
        };
        let s = sort(v);
        assert_eq!(
            s.coords,
            vec![[0, 0, 4464], [0, 65535, 1], [0, 65535, 2], [1, 0, 0], [3, 0, 0]]
        );
        assert_eq!(s.coverage, vec![4.0, 2.0, 1.0, 3.0, 0.0]);
        assert_eq!(s.colors[0], [4; 4]);
    }
}
