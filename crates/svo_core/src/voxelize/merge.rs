//! Merging the fragments into their voxels with integer atomics (`shaders/voxels_merge.wgsl`:
//! exact sums of colour, normal, count and coverage per voxel, found through the octree's leaves),
//! then turning the sums into values in place (`shaders/voxels_compact.wgsl`).

use super::grid::GridBuffers;
use super::raster::FragmentList;
use crate::error::Result;
use crate::gpu::{bind, compute_pass, Context, Growable, Profiler, Size};
use crate::shaders;
use std::sync::Arc;

/// Per-voxel sums during a build, values after [`Merge::compact`]: x, y, z, colour (RGBA8),
/// nx, ny, nz, coverage; one word per voxel each.
pub(crate) struct VoxelValues(Growable);

impl VoxelValues {
    pub fn new() -> VoxelValues {
        VoxelValues(Growable::new("voxel accumulators", &[4; 8]))
    }

    /// Holds at least `need` voxels (at least `hint` when it grows), contents kept.
    pub fn ensure(&mut self, ctx: &Context, need: u32, hint: u32) -> Result<()> {
        self.0.ensure(ctx, need, hint)
    }

    /// Records the clearing of every sum, for a new build.
    pub fn clear(&self, enc: &mut wgpu::CommandEncoder) {
        for buf in &self.0.bufs {
            enc.clear_buffer(buf, 0, None);
        }
    }

    /// The eight buffers, in order.
    pub fn buffers(&self) -> &[wgpu::Buffer] {
        &self.0.bufs
    }

    /// Each voxel's RGBA8 colour (after compaction).
    pub fn colors(&self) -> &wgpu::Buffer {
        &self.0.bufs[3]
    }

    /// Each voxel's unit normal, one buffer per axis (after compaction).
    pub fn normals(&self) -> [&wgpu::Buffer; 3] {
        [&self.0.bufs[4], &self.0.bufs[5], &self.0.bufs[6]]
    }
}

/// The merge and compaction pipelines.
pub(crate) struct Merge {
    ctx: Arc<Context>,
    merge: wgpu::ComputePipeline,
    compact: wgpu::ComputePipeline,
    /// `compact_touched`, made when an update in place first needs it.
    touched: std::sync::OnceLock<wgpu::ComputePipeline>,
}

/// The colour and normal (x, y, z) of each voxel, apart from the sums: the voxels an update in
/// place touches are written into them as they are merged ([`Merge::merge`]).
pub(crate) fn touched_values() -> Growable {
    Growable::new("touched voxel values", &[4; 4])
}

impl Merge {
    pub fn new(ctx: &Arc<Context>) -> Merge {
        Merge {
            ctx: ctx.clone(),
            merge: shaders::VOXELS_MERGE.compute_pipeline(ctx, "merge"),
            compact: shaders::VOXELS_COMPACT.compute_pipeline(ctx, "compact"),
            touched: std::sync::OnceLock::new(),
        }
    }

    /// Adds the fragments of `fl` (their voxels found through the node pool's read-only group
    /// `nodes`) to the sums in `values`, and where `touched` is given ([`touched_values`]),
    /// writes the values of the voxels they touched there.
    pub fn merge(
        &self,
        grid: &mut GridBuffers,
        prof: &mut Profiler,
        fl: &FragmentList,
        nodes: &wgpu::BindGroup,
        values: &VoxelValues,
        touched: Option<&Growable>,
    ) -> Result<()> {
        let mut entries = vec![
            (0, grid.params_buffer.as_entire_binding()),
            (1, fl.frags.as_entire_binding()),
            (2, fl.node.as_entire_binding()),
            (4, grid.counters.as_entire_binding()),
        ];
        entries.extend(
            values
                .buffers()
                .iter()
                .enumerate()
                .map(|(i, b)| (5 + i as u32, b.as_entire_binding())),
        );
        let mut merge_entries = entries.clone();
        merge_entries.push((17, grid.slot_frags.as_entire_binding()));
        let bg = bind(&self.ctx, &self.merge, "svo.voxels_merge", &merge_entries);
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        let timing = prof.compute("merge");
        compute_pass(
            &mut enc,
            "svo.voxels_merge",
            timing,
            &self.merge,
            &[(0, &bg), (1, nodes)],
            Size::Indirect(&grid.args, 0),
        );
        if let Some(out) = touched {
            let pipe = self
                .touched
                .get_or_init(|| shaders::VOXELS_MERGE.compute_pipeline(&self.ctx, "compact_touched"));
            // All but the fragments themselves: only their voxels.
            entries.retain(|(i, _)| *i != 1);
            entries.extend(
                out.bufs
                    .iter()
                    .enumerate()
                    .map(|(i, b)| (13 + i as u32, b.as_entire_binding())),
            );
            let bg = bind(&self.ctx, pipe, "svo.voxels_merge", &entries);
            let timing = prof.compute("compact");
            compute_pass(
                &mut enc,
                "svo.voxels_merge",
                timing,
                pipe,
                &[(0, &bg), (1, nodes)],
                Size::Indirect(&grid.args, 0),
            );
        }
        grid.submit_and_read(&self.ctx, enc, prof)
    }

    /// Turns the sums of the first `count` voxels (whose coordinates are in the voxel `store`)
    /// into values in place.
    pub fn compact(
        &self,
        grid: &mut GridBuffers,
        prof: &mut Profiler,
        count: u32,
        store: &[wgpu::Buffer],
        values: &VoxelValues,
    ) -> Result<()> {
        let ctx = &*self.ctx;
        grid.params.voxel_count = count;
        grid.write_params(ctx);
        let buffers = std::iter::once(&grid.params_buffer)
            .chain(store)
            .chain(values.buffers());
        let entries: Vec<_> = buffers
            .enumerate()
            .map(|(i, b)| (i as u32, b.as_entire_binding()))
            .collect();
        let bg = bind(ctx, &self.compact, "svo.voxels_compact", &entries);
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        let timing = prof.compute("compact");
        compute_pass(
            &mut enc,
            "svo.voxels_compact",
            timing,
            &self.compact,
            &[(0, &bg)],
            Size::Invocations(count),
        );
        prof.resolve(&mut enc);
        ctx.queue.submit([enc.finish()]);
        prof.collect(ctx)
    }
}
