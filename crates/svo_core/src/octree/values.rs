//! The bottom-up value passes over a built tree, shared by the build (albedo and opacity into
//! rgba8unorm bricks) and the renderer (radiance into rgba16float bricks, each light change):
//! the MIP-map, one indirect dispatch per level from the bottom, and the brick pass, a range of
//! texture slabs at a time through a staging buffer one storage binding holds.

use super::{BrickLayout, OctreePipelines};
use crate::error::Result;
use crate::gpu::{bind, compute_pass, Context, Profiler, Size};
use wgpu::BufferUsages as U;

/// The per-level tile lists of a tree (`octree_levels.wgsl`): `info` (tile counts per level at
/// 0..16, offsets into `level_tiles` at 16..32), `args` (one indirect dispatch per level) and the
/// tiles' metadata (node coordinates and level).
#[derive(Clone)]
pub(crate) struct LevelLists {
    pub layout: wgpu::Buffer,
    pub meta: wgpu::Buffer,
    pub info: wgpu::Buffer,
    pub level_tiles: wgpu::Buffer,
    pub args: wgpu::Buffer,
}

/// Bytes of the level lists' `info` (48 words).
pub(crate) const LEVEL_INFO_BYTES: u64 = 48 * 4;

/// Where in a level list's `args` the dispatch over every level's entries lies (after the 16
/// per-level ones; `octree_levels.wgsl`'s `offsets`).
pub(crate) const ALL_LEVELS_ARGS: u64 = 16 * 16;

impl LevelLists {
    /// Empty lists for up to `capacity` tiles over the layout in `layout` (the tiles' metadata
    /// copied into `meta` by whoever keeps it); args: one dispatch per level and, at 16, all.
    pub fn new(ctx: &Context, layout: wgpu::Buffer, capacity: u32) -> Result<LevelLists> {
        Ok(LevelLists {
            layout,
            meta: ctx.buffer("svo.octree.tile_meta", capacity as u64 * 8, U::STORAGE | U::COPY_DST)?,
            info: ctx.storage_with(
                "svo.octree.level_info",
                &[0u8; LEVEL_INFO_BYTES as usize],
                U::COPY_SRC | U::COPY_DST,
            )?,
            level_tiles: ctx.buffer("svo.octree.level_tiles", capacity.max(1) as u64 * 4, U::STORAGE)?,
            args: ctx.buffer("svo.octree.level_args", ALL_LEVELS_ARGS + 16, U::STORAGE | U::INDIRECT)?,
        })
    }
}

/// The value bindings (8 and up) a value stage reads: see `common/node_values.wgsl` and
/// `common/radiance_values.wgsl`.
pub(crate) type Values<'a> = [(u32, wgpu::BindingResource<'a>)];

/// One value pass over a tree: its pipeline, the tree's level lists, the value bindings it
/// reads and writes, the node pool's read-only group, and the name its GPU time is summed under.
pub(crate) struct ValuePass<'a> {
    pub pipe: &'a wgpu::ComputePipeline,
    pub lists: &'a LevelLists,
    pub values: &'a Values<'a>,
    pub nodes: &'a wgpu::BindGroup,
    pub timing: &'static str,
}

impl ValuePass<'_> {
    /// Records one dispatch of the pass: its `own` bindings with the values, and the node pool.
    fn record(
        &self,
        ctx: &Context,
        enc: &mut wgpu::CommandEncoder,
        prof: &mut Profiler,
        label: &str,
        own: Vec<(u32, wgpu::BindingResource<'_>)>,
        size: Size<'_>,
    ) {
        let mut entries = own;
        entries.extend(self.values.iter().cloned());
        let g = bind(ctx, self.pipe, label, &entries);
        let groups = [(0, &g), (1, self.nodes)];
        compute_pass(enc, label, prof.compute(self.timing), self.pipe, &groups, size);
    }
}

/// The brick pools a [`write_bricks`] fills from one descent of the tree: their layout and
/// textures (pool k's values at k in the pass's values), texels of `texel_bytes` (4 or 8), and a
/// staging buffer from [`brick_staging`] for as many pools to reuse (None: one is made).
pub(crate) struct BrickTarget<'a> {
    pub layout: &'a BrickLayout,
    pub textures: &'a [&'a wgpu::Texture],
    pub texel_bytes: u32,
    pub staging: Option<&'a wgpu::Buffer>,
}

/// Records the tile lists by level (`octree_levels.wgsl`) of the tiles `of` holds (their
/// metadata, and how many) into `lists` (its `info` zero). With `dirty` (the update's
/// pipelines, the regions they test, a word per tile to mark them in, and lists of their own),
/// the tiles an update redoes are listed there too, in the same passes.
pub(crate) fn encode_levels(
    ctx: &Context,
    enc: &mut wgpu::CommandEncoder,
    prof: &mut Profiler,
    pipes: &OctreePipelines,
    lists: &LevelLists,
    of: (&wgpu::Buffer, u32),
    dirty: Option<DirtyLists<'_>>,
) {
    let (meta, tiles) = of;
    let res = [
        Some(lists.layout.as_entire_binding()),
        Some(meta.as_entire_binding()),
        Some(lists.info.as_entire_binding()),
        Some(lists.level_tiles.as_entire_binding()),
        Some(lists.args.as_entire_binding()),
        dirty.as_ref().map(|d| d.regions.as_entire_binding()),
        dirty.as_ref().map(|d| d.marks.as_entire_binding()),
        Some(
            dirty
                .as_ref()
                .map_or(&pipes.unused[0], |d| &d.lists.info)
                .as_entire_binding(),
        ),
        Some(
            dirty
                .as_ref()
                .map_or(&pipes.unused[1], |d| &d.lists.level_tiles)
                .as_entire_binding(),
        ),
    ];
    let (count, scatter) = match &dirty {
        Some(d) => (d.count, d.scatter),
        None => (&pipes.count, &pipes.scatter),
    };
    let passes: [(&wgpu::ComputePipeline, &[u32]); 2] =
        [(count, &[0, 1, 2, 5, 6, 7]), (scatter, &[0, 1, 2, 3, 6, 7, 8])];
    for (i, (pipe, used)) in passes.into_iter().enumerate() {
        let entries: Vec<_> = used
            .iter()
            .filter_map(|&b| res[b as usize].clone().map(|r| (b, r)))
            .collect();
        let g = bind(ctx, pipe, "svo.octree_levels", &entries);
        compute_pass(
            enc,
            "svo.octree_levels",
            prof.compute("levels"),
            pipe,
            &[(0, &g)],
            Size::Invocations(tiles),
        );
        if i == 0 {
            // Each list's offsets and dispatches, once counted.
            let own = std::iter::once(lists).chain(dirty.as_ref().map(|d| d.lists));
            for l in own {
                let entries = [(2, l.info.as_entire_binding()), (4, l.args.as_entire_binding())];
                let g = bind(ctx, &pipes.offsets, "svo.octree_levels", &entries);
                compute_pass(
                    enc,
                    "svo.octree_levels",
                    None,
                    &pipes.offsets,
                    &[(0, &g)],
                    Size::Invocations(1),
                );
            }
        }
    }
}

/// What `encode_levels` needs to list an update's tiles too: its count and scatter pipelines,
/// the changed regions, a word per tile, and the lists to fill.
pub(crate) struct DirtyLists<'a> {
    pub count: &'a wgpu::ComputePipeline,
    pub scatter: &'a wgpu::ComputePipeline,
    pub regions: &'a wgpu::Buffer,
    pub marks: &'a wgpu::Buffer,
    pub lists: &'a LevelLists,
}

/// Records the MIP-map of levels `levels - 1` down to 0; `level(l)` is the parameter buffer of level l.
pub(crate) fn encode_mipmap<'a>(
    ctx: &Context,
    enc: &mut wgpu::CommandEncoder,
    prof: &mut Profiler,
    pass: &ValuePass<'_>,
    levels: u32,
    level: &dyn Fn(u32) -> &'a wgpu::Buffer,
) {
    let lists = pass.lists;
    for l in (0..levels).rev() {
        let own = vec![
            (0, lists.layout.as_entire_binding()),
            (1, level(l).as_entire_binding()),
            (4, lists.info.as_entire_binding()),
            (5, lists.level_tiles.as_entire_binding()),
        ];
        let size = Size::Indirect(&lists.args, l as u64 * 16);
        pass.record(ctx, enc, prof, "svo.octree_mipmap", own, size);
    }
}

/// How `write_bricks` stages `pools` brick pools with texels of `texel_bytes`: texels a staging
/// row, bytes a slab (one layer of bricks), slabs in all and slabs a range (what the staging
/// buffer, at most one binding, holds for every pool).
struct StagingPlan {
    row: u32,
    slab_bytes: u64,
    slabs: u32,
    step: u32,
    pools: u32,
}

impl StagingPlan {
    /// Bytes of one pool's range in the staging buffer.
    fn pool_bytes(&self) -> u64 {
        self.step as u64 * self.slab_bytes
    }
}

fn staging_plan(ctx: &Context, layout: &BrickLayout, texel_bytes: u32, pools: u32) -> StagingPlan {
    let [w, h, _] = layout.extent();
    let row = w.next_multiple_of(256 / texel_bytes);
    let slab_bytes = 3 * h as u64 * row as u64 * texel_bytes as u64;
    let slabs = layout.count.div_ceil(layout.cols * layout.rows);
    let max_binding = brick_binding_limit(ctx);
    let step = ((max_binding / (pools as u64 * slab_bytes)).max(1) as u32).min(slabs);
    StagingPlan {
        row,
        slab_bytes,
        slabs,
        step,
        pools,
    }
}

/// The bytes a brick pass binds in one buffer, at most: one binding, or less where
/// `Settings::brick_staging_bytes` says (tests make the ranges and pool groups small).
pub(crate) fn brick_binding_limit(ctx: &Context) -> u64 {
    ctx.settings()
        .brick_staging_bytes
        .map_or(ctx.max_binding(), |e| e.min(ctx.max_binding()))
}

/// A staging buffer for `write_bricks` of `pools` pools of `layout` with texels of
/// `texel_bytes`, for callers that write the same pool layout many times.
pub(crate) fn brick_staging(ctx: &Context, layout: &BrickLayout, texel_bytes: u32, pools: u32) -> Result<wgpu::Buffer> {
    let plan = staging_plan(ctx, layout, texel_bytes, pools);
    ctx.buffer(
        "svo.octree.bricks.staging",
        plan.pools as u64 * plan.pool_bytes(),
        U::STORAGE | U::COPY_SRC,
    )
}

/// Writes every brick of `target`'s pools from the node values, submitting `enc` and reporting
/// `progress` after each range of slabs but the last, which is left recorded in `enc`. The
/// staging buffer is reused between ranges, and may be between calls: the commands run in order.
pub(crate) fn write_bricks(
    ctx: &Context,
    enc: &mut wgpu::CommandEncoder,
    prof: &mut Profiler,
    pass: &ValuePass<'_>,
    target: &BrickTarget<'_>,
    progress: &mut dyn FnMut(&str, f64),
) -> Result<()> {
    let lists = pass.lists;
    let BrickTarget {
        layout,
        textures,
        texel_bytes,
        staging,
    } = *target;
    let tiles = layout.count;
    let [w, h, _] = layout.extent();
    let per_slab = layout.cols * layout.rows;
    let pools = textures.len() as u32;
    let plan = staging_plan(ctx, layout, texel_bytes, pools);
    let StagingPlan { row, slabs, step, .. } = plan;
    let owned;
    let staging = match staging {
        Some(b) => b,
        None => {
            owned = brick_staging(ctx, layout, texel_bytes, pools)?;
            &owned
        }
    };
    let pool_texels = (plan.pool_bytes() / texel_bytes as u64) as u32;
    for s0 in (0..slabs).step_by(step as usize) {
        let n = step.min(slabs - s0);
        let range = [
            s0 * per_slab,
            ((s0 + n) * per_slab).min(tiles),
            row,
            h,
            pools,
            pool_texels,
        ];
        let range_buf = ctx.storage_with("svo.octree.bricks.range", bytemuck::cast_slice(&range), U::empty())?;
        let own = vec![
            (0, lists.layout.as_entire_binding()),
            (2, lists.meta.as_entire_binding()),
            (6, range_buf.as_entire_binding()),
            (7, staging.as_entire_binding()),
        ];
        let size = Size::Invocations(range[1] - range[0]);
        pass.record(ctx, enc, prof, "svo.bricks_write", own, size);
        for (k, texture) in textures.iter().enumerate() {
            enc.copy_buffer_to_texture(
                wgpu::TexelCopyBufferInfo {
                    buffer: staging,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: k as u64 * plan.pool_bytes(),
                        bytes_per_row: Some(row * texel_bytes),
                        rows_per_image: Some(h),
                    },
                },
                wgpu::TexelCopyTextureInfo {
                    texture,
                    mip_level: 0,
                    origin: wgpu::Origin3d { x: 0, y: 0, z: 3 * s0 },
                    aspect: wgpu::TextureAspect::All,
                },
                wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 3 * n,
                },
            );
        }
        // One submission a range of slabs, so that progress can be reported.
        if s0 + n < slabs {
            let e = std::mem::replace(enc, ctx.device.create_command_encoder(&Default::default()));
            ctx.queue.submit([e.finish()]);
            ctx.check()?;
            progress("bricks", (s0 + n) as f64 / slabs as f64);
        }
    }
    Ok(())
}

/// A 3D texture of the brick pool's extent (`storage`: also bound as storage, for updates in place).
pub(crate) fn brick_texture(
    ctx: &Context,
    layout: &BrickLayout,
    format: wgpu::TextureFormat,
    storage: bool,
) -> wgpu::Texture {
    let extra = match storage {
        true => wgpu::TextureUsages::STORAGE_BINDING,
        false => wgpu::TextureUsages::empty(),
    };
    let [w, h, d] = layout.extent();
    ctx.device.create_texture(&wgpu::TextureDescriptor {
        label: Some("svo.octree.bricks"),
        size: wgpu::Extent3d {
            width: w,
            height: h,
            depth_or_array_layers: d,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D3,
        format,
        usage: wgpu::TextureUsages::TEXTURE_BINDING
            | wgpu::TextureUsages::COPY_SRC
            | wgpu::TextureUsages::COPY_DST
            | extra,
        view_formats: &[],
    })
}
