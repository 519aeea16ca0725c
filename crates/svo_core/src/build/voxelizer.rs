//! The voxelizer: per batch of triangles the rasterizer's setup, then per chunk that fits one
//! fragment list the raster pass, the octree insertion (the sparse structure that finds each
//! fragment's voxel, never a dense grid) and the merge into the voxels' sums; at the end the sums
//! become values. Either read back as sorted voxels ([`Voxelizer::voxelize`]) or handed to the
//! octree build as a [`Built`].

use crate::error::{Result, SvoError};
use crate::gpu::{Context, Growable, Profiler};
use crate::mesh::Mesh;
use crate::octree::{node_pages, Insert, InsertPools};
use crate::voxelize::{
    plan_chunks, sort, split_large, Chunk, FragmentList, Grid, GridBuffers, GridParams, Merge, Mode, Raster,
    RasterInput, VoxelValues, VoxelizeOptions, Voxels, BATCH, C_FLAGS, C_FRAGS, C_NODE_TILES, C_VOXELS,
    FLAG_FRAG_OVERFLOW, FRAG_BYTES, MAX_RESOLUTION,
};
use std::sync::{Arc, Mutex};
use std::time::Instant;
use wgpu::BufferUsages as U;

/// Triangles one batch of [`Voxelizer::voxelize_many`] takes, about (its last mesh may pass it).
const BATCH_TRIANGLES: usize = 1 << 20;

/// Voxelizes meshes on one GPU context; pipelines are compiled once and reused.
pub struct Voxelizer {
    ctx: Arc<Context>,
    raster: Raster,
    insert: Insert,
    merge: Merge,
    /// The last build's pools, kept for the next one (see `release_scratch`).
    pools: Mutex<Option<(InsertPools, VoxelValues)>>,
}

/// A copy of a [`Built`] taken before its sums become values (a static scene's, in a dynamic
/// renderer): the used node tiles, their metadata, the voxel store and the sums, the counters.
pub(crate) struct Snapshot {
    pub grid: Grid,
    params: GridParams,
    last: [u32; 8],
    fragments: u64,
    nodes: Vec<wgpu::Buffer>,
    meta: wgpu::Buffer,
    store: Vec<wgpu::Buffer>,
    sums: Vec<wgpu::Buffer>,
}

impl Snapshot {
    /// Node tiles the build had allocated.
    pub fn tiles(&self) -> u32 {
        self.last[C_NODE_TILES]
    }
}

/// A voxelization left on the GPU: the octree's node pool (with each tile's metadata), the voxel
/// store and the voxels' values, handed from the voxelizer to the octree build.
pub(crate) struct Built {
    pub grid: Grid,
    pub gpu: GridBuffers,
    pub pools: InsertPools,
    pub values: VoxelValues,
    /// Where given, the colour and normal of each voxel the fragments touch, written as they
    /// are merged (an update in place's: see `Merge::merge`).
    pub touched: Option<Growable>,
    pub prof: Profiler,
    pub fragments: u64,
    pub wall: Instant,
}

impl Built {
    pub fn voxel_count(&self) -> u32 {
        self.gpu.last[C_VOXELS]
    }

    /// Node tiles allocated, including tile 0 (which holds only the root).
    pub fn tile_count(&self) -> u32 {
        self.gpu.last[C_NODE_TILES]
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

impl Voxelizer {
    pub fn new(ctx: Arc<Context>) -> Voxelizer {
        Voxelizer {
            raster: Raster::new(&ctx),
            insert: Insert::new(&ctx),
            merge: Merge::new(&ctx),
            ctx,
            pools: Mutex::new(None),
        }
    }

    pub fn context(&self) -> &Arc<Context> {
        &self.ctx
    }

    /// A buffer holding `[l, 0, 0, 0]`: the level of a per-level dispatch.
    pub(crate) fn level_buffer(&self, l: u32) -> &wgpu::Buffer {
        self.insert.level(l)
    }

    /// Largest resolution this device can rasterize (its largest 2-D texture).
    pub fn max_resolution(&self) -> u32 {
        self.ctx.info.max_texture_2d.min(MAX_RESOLUTION)
    }

    /// Fragments one list holds: what one binding holds, or less where
    /// [`crate::gpu::Settings::fragment_limit`] says (at least 64).
    pub(crate) fn fragment_limit(&self) -> u32 {
        let device = (self.ctx.max_binding() / FRAG_BYTES).min(u32::MAX as u64 / 2) as u32;
        self.ctx
            .settings()
            .fragment_limit
            .map_or(device, |e| e.clamp(64, device))
    }

    /// Voxelizes `mesh`. `progress(stage, fraction)` is called as batches and chunks complete.
    pub fn voxelize(&self, mesh: &Mesh, opts: &VoxelizeOptions, progress: &mut dyn FnMut(&str, f64)) -> Result<Voxels> {
        let b = self.build(mesh, opts, progress)?;
        let voxels = self.read_voxels(&b)?;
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

    /// Voxelizes each of `meshes` on its own grid (its bounding cube at `resolution`, as
    /// [`Voxelizer::voxelize`] without origin or size gives), in order, in as few builds as fit:
    /// each build places its meshes' grids side by side, in slots of one octree, so a batch of
    /// small meshes costs about one build. Each mesh's voxels, colours, normals, coverage and
    /// fragment count are what it gives alone; its timings are its build's. A mesh that fails
    /// gets its error in its place (a build that fails is retried mesh by mesh, so each error
    /// is its own mesh's).
    pub fn voxelize_many(
        &self,
        meshes: &[Mesh],
        resolution: u32,
        mode: Mode,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Vec<Result<Voxels>> {
        let mut out: Vec<Option<Result<Voxels>>> = (0..meshes.len()).map(|_| None).collect();
        let mut ready = Vec::new();
        for (i, m) in meshes.iter().enumerate() {
            match m
                .validate()
                .and_then(|_| Grid::resolve(m, resolution, None, None, self.max_resolution()))
            {
                Ok(g) => ready.push((i, g)),
                Err(e) => out[i] = Some(Err(e)),
            }
        }
        // Slots of 2^k voxels a side, at most 2^15 voxels a side in all (16-bit coordinates).
        let side = resolution.next_power_of_two();
        let most = ((1u64 << 15) / side as u64).pow(3).clamp(1, 1 << 24) as usize;
        let mut done = 0usize;
        let mut start = 0;
        while start < ready.len() {
            let mut end = start;
            let mut triangles = 0usize;
            while end < ready.len() && end - start < most && (end == start || triangles < BATCH_TRIANGLES) {
                triangles += meshes[ready[end].0].triangles.len();
                end += 1;
            }
            let group = &ready[start..end];
            let items: Vec<(&Mesh, Grid)> = group.iter().map(|&(i, g)| (&meshes[i], g)).collect();
            // The build's own progress takes the first half of its share, its meshes the rest.
            let (n, share) = (ready.len() as f64, group.len() as f64);
            let mut inner = |stage: &str, f: f64| progress(stage, (done as f64 + 0.5 * f * share) / n);
            match self.voxelize_batch(&items, mode, &mut inner) {
                Ok(voxels) => {
                    for (&(i, _), v) in group.iter().zip(voxels) {
                        out[i] = Some(Ok(v));
                    }
                }
                Err(_) => {
                    for &(i, g) in group {
                        let opts = VoxelizeOptions {
                            resolution,
                            mode,
                            origin: Some(g.origin),
                            size: Some(g.size),
                        };
                        out[i] = Some(self.voxelize(&meshes[i], &opts, &mut |_, _| {}));
                    }
                }
            }
            for k in 0..group.len() {
                progress("voxelize", (done as f64 + 0.5 * share + 0.5 * (k + 1) as f64) / n);
            }
            done += group.len();
            start = end;
        }
        out.into_iter().map(|v| v.expect("every mesh has its result")).collect()
    }

    /// One build of a batch: each mesh with its grid (all of one resolution) in slot k of the
    /// build's grid, then the voxels split by slot.
    fn voxelize_batch(
        &self,
        meshes: &[(&Mesh, Grid)],
        mode: Mode,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<Vec<Voxels>> {
        let ctx = &*self.ctx;
        let first = meshes[0].1;
        let side = first.resolution.next_power_of_two();
        let slot_bits = (0..).find(|b| 1u64 << (3 * b) >= meshes.len() as u64).unwrap_or(0);
        let mut params = GridParams::new(&first, mode);
        params.levels = (side.trailing_zeros() + slot_bits).max(first.levels());
        params.batched = 1;
        params.slot_bits = slot_bits;
        params.slot_scale = side.trailing_zeros();
        let mut b = self.start(first, params, Instant::now())?;
        b.gpu.slot_frags = ctx.storage_with(
            "svo.voxelize.slot_fragments",
            bytemuck::cast_slice(&vec![0u32; meshes.len()]),
            U::COPY_SRC,
        )?;
        // The meshes appended, each split as it is alone; each vertex's slot; each slot's grid.
        let mut all = Mesh::default();
        let (mut vertex_mesh, mut grids) = (Vec::new(), Vec::new());
        for (k, (mesh, grid)) in meshes.iter().enumerate() {
            let mut mesh = split_large(mesh, grid, self.fragment_limit() as u64 / 2);
            if mesh.uvs[0].is_none() && mesh.texture_of.is_some() {
                // Untextured alone (no coordinates to read them at): so in the batch too, where
                // another mesh's coordinates would give it zeros.
                mesh.to_mut().texture_of = None;
            }
            vertex_mesh.extend(std::iter::repeat_n(k as u32, mesh.positions.len()));
            let [x, y, z] = grid.origin;
            grids.push([x, y, z, grid.resolution as f32 / grid.size]);
            all.append(&mesh);
        }
        self.add_input(&mut b, &all, Some((&vertex_mesh, &grids)), progress)?;
        self.compact(&mut b)?;
        let voxels = sort(self.read_voxels(&b)?);
        let part = [(&b.gpu.slot_frags, meshes.len() as u64 * 4)];
        let fragments = ctx
            .read_back::<u32>("svo.voxelize.slot_fragments.readback", &part)?
            .concat();
        let timings = b.timings();
        self.recycle(b);
        // Split by slot: sorted by (x, y, z) in the whole grid, each slot's voxels stay sorted by
        // their own coordinates.
        let mut out: Vec<Voxels> = meshes
            .iter()
            .zip(&fragments)
            .map(|((_, grid), &f)| Voxels {
                grid: *grid,
                fragments: f as u64,
                timings: timings.clone(),
                ..Voxels::default()
            })
            .collect();
        let (mask, shift) = ((1u32 << slot_bits) - 1, side.trailing_zeros());
        for i in 0..voxels.len() {
            let c = voxels.coords[i];
            let q = c.map(|v| v >> shift);
            let slot = (q[0] | (q[1] << slot_bits) | (q[2] << (2 * slot_bits))) as usize;
            let v = &mut out[slot];
            v.coords.push(c.map(|v| v & (side - 1)));
            v.colors.push(voxels.colors[i]);
            v.normals.push(voxels.normals[i]);
            v.coverage.push(voxels.coverage[i]);
            debug_assert!(q.iter().all(|&s| s <= mask));
        }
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
        mesh.validate()?;
        let grid = Grid::resolve(mesh, opts.resolution, opts.origin, opts.size, self.max_resolution())?;
        let mut b = self.begin(grid, opts.mode)?;
        self.add_mesh(&mut b, mesh, progress)?;
        self.compact(&mut b)?;
        self.ctx.trace(b.wall, "compacted");
        Ok(b)
    }

    /// An empty build on `grid`.
    pub(crate) fn begin(&self, grid: Grid, mode: Mode) -> Result<Built> {
        self.start(grid, GridParams::new(&grid, mode), Instant::now())
    }

    /// An empty build on `grid` that keeps only the voxels `lo <= c < hi` of the fragments (a
    /// tile of a tiled build: the whole grid's fragments, clipped).
    pub(crate) fn begin_clipped(&self, grid: Grid, mode: Mode, lo: [u32; 3], hi: [u32; 3]) -> Result<Built> {
        let mut params = GridParams::new(&grid, mode);
        params.clip_lo = lo;
        params.clip_hi = hi.map(|h| h.min(grid.resolution));
        self.start(grid, params, Instant::now())
    }

    /// Rasterizes `mesh` on the build's grid and adds its fragments: inserted into the octree
    /// and merged into the voxels' sums (they stay sums until [`Voxelizer::compact`]).
    pub(crate) fn add_mesh(&self, b: &mut Built, mesh: &Mesh, progress: &mut dyn FnMut(&str, f64)) -> Result<()> {
        if mesh.triangles.is_empty() {
            return Ok(());
        }
        let mesh = split_large(mesh, &b.grid, self.fragment_limit() as u64 / 2);
        self.add_input(b, &mesh, None, progress)
    }

    /// [`Voxelizer::add_mesh`] of a mesh whose triangles fit a fragment list each; a batch's
    /// (many meshes appended) with each vertex's mesh and each mesh's grid.
    fn add_input(
        &self,
        b: &mut Built,
        mesh: &Mesh,
        batch: Option<(&[u32], &[[f32; 4]])>,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<()> {
        let ctx = &*self.ctx;
        let wall = b.wall;
        let max_frags = self.fragment_limit();
        b.gpu.params.has_colors = mesh.colors.is_some() as u32;
        let atlas = self.raster.atlas_for(mesh)?;
        let input = RasterInput::new(ctx, mesh, b.grid.resolution, atlas, batch)?;
        b.gpu.params.has_surface = input.textured() as u32;
        ctx.trace(wall, "uploaded");
        let ntri = input.triangles;
        let mut frags: Option<FragmentList> = None;
        for b0 in (0..ntri).step_by(BATCH as usize) {
            let n = (ntri - b0).min(BATCH);
            let bounds = self.raster.setup(&mut b.gpu, &mut b.prof, &input, b0, n)?;
            ctx.trace(wall, "setup read back");
            let chunks = plan_chunks(&bounds, max_frags)?;
            let all: u64 = chunks.iter().map(|c| c.bound).sum::<u64>().max(1);
            let mut bound_done = 0u64;
            for &Chunk { start, end, bound } in &chunks {
                let need = (bound.max(1) as u32).min(max_frags);
                if frags.as_ref().is_none_or(|f| f.cap < need) {
                    frags = Some(FragmentList::new(ctx, need)?);
                }
                // Raster: the fragment count sizes the pools before the first insertion.
                loop {
                    let fl = frags.as_ref().expect("fragments");
                    self.raster.rasterize(&mut b.gpu, &mut b.prof, &input, fl, start..end)?;
                    ctx.trace(wall, "raster done");
                    let last = b.gpu.last;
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
                    frags = Some(FragmentList::new(ctx, cap as u32)?);
                }
                // Share of all the work done after this chunk (it sizes the value buffers once).
                bound_done += bound;
                let share = ((b0 as f64 + bound_done as f64 / all as f64 * n as f64) / ntri as f64).clamp(1e-3, 1.0);
                self.insert_and_merge(b, frags.as_ref().expect("fragments"), share)?;
                progress("voxelize", (b0 + end) as f64 / ntri as f64);
            }
        }
        Ok(())
    }

    /// A copy of a build whose fragments are all added (its sums not yet values), to resume
    /// from with [`Voxelizer::resume`].
    pub(crate) fn snapshot(&self, b: &Built) -> Result<Snapshot> {
        let ctx = &*self.ctx;
        let (tiles, voxels) = (b.tile_count(), b.voxel_count());
        let copy = |label: &str, from: &wgpu::Buffer, bytes: u64, enc: &mut wgpu::CommandEncoder| {
            let to = ctx.buffer(label, bytes.max(4), U::COPY_SRC | U::COPY_DST)?;
            enc.copy_buffer_to_buffer(from, 0, &to, 0, bytes);
            Ok::<_, SvoError>(to)
        };
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        // The used tiles, in exactly sized pages as a finished octree keeps them.
        let nodes = node_pages(ctx, tiles)?;
        for (from, to) in b.pools.nodes.pages.iter().zip(&nodes) {
            enc.copy_buffer_to_buffer(from, 0, to, 0, to.size());
        }
        let meta = copy(
            "svo.dynamic.static_meta",
            &b.pools.nodes.meta.bufs[0],
            tiles as u64 * 8,
            &mut enc,
        )?;
        let words = voxels as u64 * 4;
        let store = b
            .pools
            .store
            .bufs
            .iter()
            .map(|s| copy("svo.dynamic.static_store", s, words, &mut enc));
        let store = store.collect::<Result<Vec<_>>>()?;
        let sums = b
            .values
            .buffers()
            .iter()
            .map(|s| copy("svo.dynamic.static_sums", s, words, &mut enc));
        let sums = sums.collect::<Result<Vec<_>>>()?;
        ctx.queue.submit([enc.finish()]);
        ctx.check()?;
        Ok(Snapshot {
            grid: b.grid,
            params: b.gpu.params,
            last: b.gpu.last,
            fragments: b.fragments,
            nodes,
            meta,
            store,
            sums,
        })
    }

    /// A build in the state `s` was taken in, in this voxelizer's pools: more fragments may be
    /// added to it as to the original.
    pub(crate) fn resume(&self, s: &Snapshot) -> Result<Built> {
        let ctx = &*self.ctx;
        let mut b = self.start(s.grid, s.params, Instant::now())?;
        let (tiles, voxels) = (s.last[C_NODE_TILES], s.last[C_VOXELS]);
        b.pools.nodes.ensure(ctx, tiles, 1024)?;
        b.pools.store.ensure(ctx, voxels.max(1), 0)?;
        b.values.ensure(ctx, voxels.max(1), 0)?;
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        for (from, to) in s.nodes.iter().zip(&b.pools.nodes.pages) {
            enc.copy_buffer_to_buffer(from, 0, to, 0, from.size());
        }
        let words = voxels as u64 * 4;
        let pairs = std::iter::once((&s.meta, &b.pools.nodes.meta.bufs[0], tiles as u64 * 8))
            .chain(s.store.iter().zip(&b.pools.store.bufs).map(|(f, t)| (f, t, words)))
            .chain(s.sums.iter().zip(b.values.buffers()).map(|(f, t)| (f, t, words)));
        for (from, to, bytes) in pairs {
            enc.copy_buffer_to_buffer(from, 0, to, 0, bytes);
        }
        // `start` cleared every sum; the voxels added from here on start from zero.
        ctx.queue.submit([enc.finish()]);
        b.gpu.set_counters(ctx, 0, &s.last);
        b.gpu.last = s.last;
        b.fragments = s.fragments;
        Ok(b)
    }

    /// Frees the pools kept from the last build (GPU scratch memory, the size of that build's).
    pub fn release_scratch(&self) {
        *self.pools.lock().unwrap_or_else(|p| p.into_inner()) = None;
    }

    /// Keeps a finished build's pools for the next build.
    pub(crate) fn recycle(&self, b: Built) {
        *self.pools.lock().unwrap_or_else(|p| p.into_inner()) = Some((b.pools, b.values));
    }

    /// The build state before any fragment: empty pools (the last build's, cleared, where kept)
    /// and counters (tile 0 holds the root).
    fn start(&self, grid: Grid, params: GridParams, wall: Instant) -> Result<Built> {
        let ctx = &*self.ctx;
        let kept = self.pools.lock().unwrap_or_else(|p| p.into_inner()).take();
        let (pools, values) = match kept {
            Some((pools, values)) => {
                // New tiles are cleared by the init step and voxel records written before they
                // are read; the root and the sums must start at zero.
                let mut enc = ctx.device.create_command_encoder(&Default::default());
                if let Some(page) = pools.nodes.pages.first() {
                    enc.clear_buffer(page, 0, Some(32));
                }
                values.clear(&mut enc);
                ctx.queue.submit([enc.finish()]);
                (pools, values)
            }
            None => (InsertPools::new(ctx)?, VoxelValues::new()),
        };
        Ok(Built {
            grid,
            gpu: GridBuffers::new(ctx, params)?,
            pools,
            values,
            touched: None,
            prof: Profiler::new(ctx)?,
            fragments: 0,
            wall,
        })
    }

    /// Inserts the fragment list `fl` (its count in the counters) into the octree and merges it
    /// into the voxels; `share` is the part of all the work done after it (for sizing).
    fn insert_and_merge(&self, b: &mut Built, fl: &FragmentList, share: f64) -> Result<()> {
        let nfrag = b.gpu.last[C_FRAGS];
        self.insert.insert(&mut b.gpu, &mut b.prof, fl, &mut b.pools, nfrag)?;
        self.ctx.trace(b.wall, "insert done");
        b.fragments += nfrag as u64;
        // Voxels expected in all, from the share of the work done: chunked work then allocates
        // the value buffers once.
        let voxels = b.voxel_count();
        let hint = (voxels as f64 / share * 1.1).min(b.pools.store.cap as f64);
        b.values.ensure(&self.ctx, voxels, hint as u32)?;
        if let Some(t) = b.touched.as_mut() {
            t.ensure(&self.ctx, voxels, hint as u32)?;
        }
        let nodes = b.pools.nodes.read_group();
        self.merge
            .merge(&mut b.gpu, &mut b.prof, fl, nodes, &b.values, b.touched.as_ref())?;
        self.ctx.trace(b.wall, "merge done");
        Ok(())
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
        let mut b = self.start(grid, GridParams::new(&grid, Mode::Conservative), wall)?;
        let limit = self.fragment_limit() as usize;
        let fl = FragmentList::new(ctx, fragments.len().clamp(1, limit) as u32)?;
        b.gpu.params.frag_capacity = fl.cap;
        let total = fragments.len().max(1) as f64;
        let mut done = 0usize;
        for chunk in fragments.chunks(limit) {
            ctx.queue.write_buffer(&fl.frags, 0, bytemuck::cast_slice(chunk));
            b.gpu.write_params(ctx);
            let n = chunk.len() as u32;
            b.gpu.set_counters(ctx, C_FRAGS, &[n]);
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            self.raster.record_fragment_args(&mut enc, &b.gpu);
            // The count is known here: no read-back; the insertion's submission follows in order.
            ctx.queue.submit([enc.finish()]);
            b.gpu.last[C_FRAGS] = n;
            done += chunk.len();
            self.insert_and_merge(&mut b, &fl, done as f64 / total)?;
            progress("octree", done as f64 / total);
        }
        self.compact(&mut b)?;
        Ok(b)
    }

    /// Turns the sums into voxel values in place.
    pub(crate) fn compact(&self, b: &mut Built) -> Result<()> {
        let count = b.voxel_count();
        self.merge
            .compact(&mut b.gpu, &mut b.prof, count, &b.pools.store.bufs, &b.values)
    }

    /// Reads the compacted voxels back (unsorted).
    fn read_voxels(&self, b: &Built) -> Result<Voxels> {
        let ctx = &*self.ctx;
        let k = b.voxel_count();
        // x, y, z, colour, nx, ny, nz, coverage: k words each, through one staging buffer.
        let parts: Vec<(&wgpu::Buffer, u64)> = b.values.buffers().iter().map(|buf| (buf, k as u64 * 4)).collect();
        let w = ctx.read_back::<u32>("svo.voxels.readback", &parts)?;
        let f = |a: usize| -> Vec<f32> { bytemuck::cast_slice(&w[a]).to_vec() };
        let (nx, ny, nz) = (f(4), f(5), f(6));
        Ok(Voxels {
            coords: (0..k as usize).map(|i| [w[0][i], w[1][i], w[2][i]]).collect(),
            colors: w[3].iter().map(|c| c.to_le_bytes()).collect(),
            normals: (0..k as usize).map(|i| [nx[i], ny[i], nz[i]]).collect(),
            coverage: f(7),
            ..Voxels::default()
        })
    }
}
