//! The octree build proper, top-down (Crassin & Green): for each level 0 ..= L a flag step
//! (`shaders/octree_flag.wgsl`: each fragment descends one level and marks its node; the first
//! to mark it lists it), a create step (`shaders/octree_create.wgsl`: each listed node gets a
//! 2x2x2 child tile from an atomic allocator, at the finest level its voxel's index) and an init
//! step (`shaders/octree_init.wgsl`: new tiles cleared), each sized by indirect arguments the GPU
//! writes from its counters (`shaders/indirect_args.wgsl`): no read-back between levels.

use super::nodes::NodePool;
use crate::error::Result;
use crate::gpu::{bind, compute_pass, Context, Growable, Profiler, Size};
use crate::shaders;
use crate::voxelize::{
    FragmentList, GridBuffers, C_FLAGS, C_NODE_TILES, C_VOXELS, FLAG_NODE_OVERFLOW, FLAG_VOXEL_OVERFLOW,
};
use std::sync::Arc;
use wgpu::BufferUsages as U;

/// What insertion grows: the node pool, the voxel store (packed x | y << 16 and z of each
/// allocated voxel) and the create list of one level ((node, fragment) of each newly flagged
/// node, at most one per fragment).
pub(crate) struct InsertPools {
    pub nodes: NodePool,
    pub store: Growable,
    pub flagged: Growable,
}

impl InsertPools {
    pub fn new(ctx: &Context) -> Result<InsertPools> {
        Ok(InsertPools {
            nodes: NodePool::new(ctx)?,
            store: Growable::new("voxel store", &[4, 4]),
            flagged: Growable::new("octree create list", &[8]),
        })
    }
}

/// The insertion's pipelines and a parameter buffer per level.
pub(crate) struct Insert {
    ctx: Arc<Context>,
    flag: wgpu::ComputePipeline,
    create: wgpu::ComputePipeline,
    init: wgpu::ComputePipeline,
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
        loop {
            grid.params.node_capacity = pools.nodes.cap;
            grid.params.voxel_capacity = pools.store.cap;
            grid.params.list_capacity = pools.flagged.cap;
            grid.write_params(ctx);
            grid.set_counters(ctx, C_FLAGS, &[0, 0]);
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
        for l in 0..=grid.params.levels {
            let level = self.level(l).as_entire_binding();
            let mut entries = grid.entries(5, None);
            entries.extend([
                (1, level.clone()),
                (2, fl.frags.as_entire_binding()),
                (3, fl.node.as_entire_binding()),
                (6, flagged.bufs[0].as_entire_binding()),
            ]);
            let flag = bind(ctx, &self.flag, "svo.octree_flag", &entries);
            let mut entries = grid.entries(4, None);
            entries.extend([
                (1, level),
                (2, fl.frags.as_entire_binding()),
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
                Size::Indirect(&grid.args, 0),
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
