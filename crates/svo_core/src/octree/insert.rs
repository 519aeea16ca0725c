//! The octree build proper, top-down (Crassin & Green): a chunk's fragments reduced to one per
//! voxel (`shaders/octree_unique.wgsl`), then for each level 0 ..= L a flag step
//! (`shaders/octree_flag.wgsl`: each fragment descends one level and marks its node; the first
//! to mark it lists it), a create step (`shaders/octree_create.wgsl`: each listed node gets a
//! 2x2x2 child tile from an atomic allocator, at the finest level its voxel's index) and an init
//! step (`shaders/octree_init.wgsl`: new tiles cleared), each sized by indirect arguments the GPU
//! writes from its counters (`shaders/indirect_args.wgsl`): no read-back between levels; at the
//! end every fragment is given its voxel's leaf node.

use super::nodes::NodePool;
use crate::error::Result;
use crate::gpu::{bind, compute_pass, Context, Growable, Profiler, Size};
use crate::shaders;
use crate::voxelize::{
    FragmentList, GridBuffers, C_FLAGS, C_NODE_TILES, C_UNIQUE, C_VOXELS, FLAG_NODE_OVERFLOW, FLAG_VOXEL_OVERFLOW,
};
use std::sync::Arc;
use wgpu::BufferUsages as U;

/// What insertion grows: the node pool, the voxel store (packed x | y << 16 and z of each
/// allocated voxel) and the create list of one level ((node, fragment) of each newly flagged
/// node, at most one per fragment); and the chunk's scratch of the unique step: its hash table,
/// each fragment's representative, the unique list and each entry's node.
pub(crate) struct InsertPools {
    pub nodes: NodePool,
    pub store: Growable,
    pub flagged: Growable,
    table: Growable,
    rep: Growable,
    unique: Growable,
}

impl InsertPools {
    pub fn new(ctx: &Context) -> Result<InsertPools> {
        Ok(InsertPools {
            nodes: NodePool::new(ctx)?,
            store: Growable::new("voxel store", &[4, 4]),
            flagged: Growable::new("octree create list", &[8]),
            table: Growable::new("octree voxel hash table", &[4]),
            rep: Growable::new("octree fragment representatives", &[4]),
            unique: Growable::new("octree unique fragment list", &[16, 4]),
        })
    }
}

/// The insertion's pipelines and a parameter buffer per level.
pub(crate) struct Insert {
    ctx: Arc<Context>,
    flag: wgpu::ComputePipeline,
    create: wgpu::ComputePipeline,
    init: wgpu::ComputePipeline,
    unique: wgpu::ComputePipeline,
    resolve: wgpu::ComputePipeline,
    unique_args: wgpu::ComputePipeline,
    create_args: wgpu::ComputePipeline,
    init_args: wgpu::ComputePipeline,
    levels: Vec<wgpu::Buffer>,
}

impl Insert {
    pub fn new(ctx: &Arc<Context>) -> Insert {
        Insert {
            ctx: ctx.clone(),
            flag: shaders::OCTREE_FLAG.compute_pipeline(ctx, "flag"),
            create: shaders::OCTREE_CREATE.compute_pipeline(ctx, "create"),
            init: shaders::OCTREE_INIT.compute_pipeline(ctx, "init"),
            unique: shaders::OCTREE_UNIQUE.compute_pipeline(ctx, "unique"),
            resolve: shaders::OCTREE_UNIQUE.compute_pipeline(ctx, "resolve"),
            unique_args: shaders::INDIRECT_ARGS.compute_pipeline(ctx, "unique_args"),
            create_args: shaders::INDIRECT_ARGS.compute_pipeline(ctx, "create_args"),
            init_args: shaders::INDIRECT_ARGS.compute_pipeline(ctx, "init_args"),
            levels: level_buffers(ctx),
        }
    }

    /// A buffer holding `[l, 0, 0, 0]`: the level of a per-level dispatch.
    pub fn level(&self, l: u32) -> &wgpu::Buffer {
        &self.levels[l as usize]
    }

    /// Inserts the `nfrag` fragments of `fl` into the octree, growing the pools (sized first
    /// from the fragment count, then as the GPU reports overflow: insertion is idempotent) until
    /// nothing overflows. The counters hold the tiles and voxels allocated afterwards.
    pub fn insert(
        &self,
        grid: &mut GridBuffers,
        prof: &mut Profiler,
        fl: &FragmentList,
        pools: &mut InsertPools,
        nfrag: u32,
    ) -> Result<()> {
        let ctx = &*self.ctx;
        // Surfaces need about 1/3 node tile per new fragment; at most one new voxel each.
        // These are bounds, clamped to what the device holds: overflow grows the pools.
        let last = grid.last;
        let tiles = last[C_NODE_TILES]
            .saturating_add(nfrag / 3)
            .min(pools.nodes.max_tiles(ctx));
        pools.nodes.ensure(ctx, tiles.max(last[C_NODE_TILES] + 1), 1024)?;
        let voxels = last[C_VOXELS].saturating_add(nfrag).min(pools.store.max_entries(ctx));
        pools.store.ensure(ctx, voxels.max(last[C_VOXELS] + 1), 0)?;
        // A level flags at most one new node per fragment (and per new voxel).
        pools
            .flagged
            .ensure(ctx, nfrag.clamp(1, pools.flagged.max_entries(ctx)), 0)?;
        // The unique step's scratch: at most one entry per fragment, and a hash table of at
        // least twice as many slots (a power of two), which keeps probe sequences short.
        let slots = (nfrag.max(1) as u64 * 2).next_power_of_two();
        if slots > pools.table.max_entries(ctx) as u64 {
            return Err(crate::error::SvoError::OutOfMemory(format!(
                "a chunk of {nfrag} fragments needs a hash table of {slots} slots, more than this device binds: \
                 lower the fragment limit or the resolution"
            )));
        }
        pools.table.ensure(ctx, slots as u32, 0)?;
        pools.rep.ensure(ctx, nfrag.max(1), 0)?;
        pools.unique.ensure(ctx, nfrag.max(1), 0)?;
        grid.params.hash_mask = slots as u32 - 1;
        loop {
            grid.params.node_capacity = pools.nodes.cap;
            grid.params.voxel_capacity = pools.store.cap;
            grid.params.list_capacity = pools.flagged.cap;
            grid.write_params(ctx);
            grid.set_counters(ctx, C_FLAGS, &[0, 0]);
            grid.set_counters(ctx, C_UNIQUE, &[0]);
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            self.record(&mut enc, prof, grid, fl, pools);
            grid.submit_and_read(ctx, enc, prof)?;
            let (flags, last) = (grid.last[C_FLAGS], grid.last);
            if flags & (FLAG_NODE_OVERFLOW | FLAG_VOXEL_OVERFLOW) == 0 {
                return Ok(());
            }
            if flags & FLAG_NODE_OVERFLOW != 0 {
                pools.nodes.ensure(ctx, last[C_NODE_TILES], 0)?;
            }
            if flags & FLAG_VOXEL_OVERFLOW != 0 {
                // The voxel store or the create list was full.
                if last[C_VOXELS] > pools.store.cap {
                    pools.store.ensure(ctx, last[C_VOXELS], 0)?;
                } else {
                    pools.flagged.ensure(ctx, pools.flagged.cap.saturating_add(1), 0)?;
                }
            }
        }
    }

    /// Records flag, create and init for every level of the grid.
    fn record(
        &self,
        enc: &mut wgpu::CommandEncoder,
        prof: &mut Profiler,
        grid: &GridBuffers,
        fl: &FragmentList,
        pools: &InsertPools,
    ) {
        let ctx = &*self.ctx;
        let (store, flagged) = (&pools.store, &pools.flagged);
        let nodes = pools.nodes.write_group();
        let (create_args, init_args) = (
            grid.args_group(ctx, &self.create_args),
            grid.args_group(ctx, &self.init_args),
        );
        let init = bind(ctx, &self.init, "svo.octree_init", &grid.entries(2, None));
        let (table, rep, unique) = (&pools.table.bufs[0], &pools.rep.bufs[0], &pools.unique.bufs);
        let mut entries = grid.entries(2, None);
        entries.extend([
            (1, fl.frags.as_entire_binding()),
            (3, table.as_entire_binding()),
            (4, rep.as_entire_binding()),
            (5, unique[0].as_entire_binding()),
        ]);
        let unique_group = bind(ctx, &self.unique, "svo.octree_unique", &entries);
        let mut entries = grid.entries(2, None);
        entries.extend([
            (4, rep.as_entire_binding()),
            (6, unique[1].as_entire_binding()),
            (7, fl.node.as_entire_binding()),
        ]);
        let resolve = bind(ctx, &self.resolve, "svo.octree_unique", &entries);
        enc.clear_buffer(table, 0, Some((grid.params.hash_mask as u64 + 1) * 4));
        let t = prof.compute("unique");
        let groups = [(0, &unique_group)];
        compute_pass(
            enc,
            "svo.octree_unique",
            t,
            &self.unique,
            &groups,
            Size::Indirect(&grid.args, 0),
        );
        let args = grid.args_group(ctx, &self.unique_args);
        compute_pass(
            enc,
            "svo.indirect_args",
            None,
            &self.unique_args,
            &[(0, &args)],
            Size::Invocations(1),
        );
        for l in 0..=grid.params.levels {
            let level = self.level(l).as_entire_binding();
            let mut entries = grid.entries(5, None);
            entries.extend([
                (1, level.clone()),
                (2, unique[0].as_entire_binding()),
                (3, unique[1].as_entire_binding()),
                (6, flagged.bufs[0].as_entire_binding()),
            ]);
            let flag = bind(ctx, &self.flag, "svo.octree_flag", &entries);
            let mut entries = grid.entries(4, None);
            entries.extend([
                (1, level),
                (2, unique[0].as_entire_binding()),
                (5, flagged.bufs[0].as_entire_binding()),
                (6, pools.nodes.meta.bufs[0].as_entire_binding()),
                (7, store.bufs[0].as_entire_binding()),
                (8, store.bufs[1].as_entire_binding()),
            ]);
            let create = bind(ctx, &self.create, "svo.octree_create", &entries);
            let t = prof.compute("flag");
            compute_pass(
                enc,
                "svo.octree_flag",
                t,
                &self.flag,
                &[(0, &flag), (1, nodes)],
                Size::Indirect(&grid.args, 48),
            );
            compute_pass(
                enc,
                "svo.indirect_args",
                None,
                &self.create_args,
                &[(0, &create_args)],
                Size::Invocations(1),
            );
            let t = prof.compute("create");
            compute_pass(
                enc,
                "svo.octree_create",
                t,
                &self.create,
                &[(0, &create), (1, nodes)],
                Size::Indirect(&grid.args, 16),
            );
            compute_pass(
                enc,
                "svo.indirect_args",
                None,
                &self.init_args,
                &[(0, &init_args)],
                Size::Invocations(1),
            );
            let t = prof.compute("init");
            compute_pass(
                enc,
                "svo.octree_init",
                t,
                &self.init,
                &[(0, &init), (1, nodes)],
                Size::Indirect(&grid.args, 32),
            );
        }
        let t = prof.compute("resolve");
        let groups = [(0, &resolve)];
        compute_pass(
            enc,
            "svo.octree_unique",
            t,
            &self.resolve,
            &groups,
            Size::Indirect(&grid.args, 0),
        );
    }
}

/// Buffers holding `[l, 0, 0, 0]` for l < 32, one per level of the per-level dispatches.
fn level_buffers(ctx: &Context) -> Vec<wgpu::Buffer> {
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
