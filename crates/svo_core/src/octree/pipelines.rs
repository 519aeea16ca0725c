//! The pipelines of the stages that work on a finished tree, made once per builder.

use crate::error::Result;
use crate::gpu::Context;
use crate::shaders;
use wgpu::BufferUsages as U;

/// The value passes (tile lists by level, MIP-map, bricks, leaf normals) and the readers of a
/// finished octree (sample, ray cast), with the bricks' trilinear sampler.
pub(crate) struct OctreePipelines {
    pub count: wgpu::ComputePipeline,
    pub offsets: wgpu::ComputePipeline,
    pub scatter: wgpu::ComputePipeline,
    pub mipmap: wgpu::ComputePipeline,
    pub bricks: wgpu::ComputePipeline,
    pub sample: wgpu::ComputePipeline,
    pub raycast: wgpu::ComputePipeline,
    pub leaf_normals: wgpu::ComputePipeline,
    pub sampler: wgpu::Sampler,
    /// Small storage buffers bound where a binding is left unused: a level info and a tile list
    /// for the plain tile lists' dirty-list bindings (`octree_levels.wgsl`, never written then),
    /// the second also for unused node pages.
    pub unused: [wgpu::Buffer; 2],
    /// The MIP-map and brick pass of a tree whose leaves carry MIP values (`LEAF_VALUES`), made
    /// when first needed.
    leaf_valued: std::sync::OnceLock<[wgpu::ComputePipeline; 2]>,
    /// A tiled build's interior normals (`octree_normals`), made when first needed.
    normals: std::sync::OnceLock<wgpu::ComputePipeline>,
    /// An update in place's: the lists of the tiles it redoes (`count_dirty`, `scatter_dirty`),
    /// their bricks (`update_bricks`) and node words (`stage_words`, `apply_words`), made when
    /// first needed.
    updates: std::sync::OnceLock<[wgpu::ComputePipeline; 5]>,
}

impl OctreePipelines {
    pub fn new(ctx: &Context) -> OctreePipelines {
        OctreePipelines {
            count: shaders::OCTREE_LEVELS.compute_pipeline(ctx, "count"),
            offsets: shaders::OCTREE_LEVELS.compute_pipeline(ctx, "offsets"),
            scatter: shaders::OCTREE_LEVELS.compute_pipeline(ctx, "scatter"),
            mipmap: shaders::OCTREE_MIPMAP.compute_pipeline(ctx, "mipmap"),
            bricks: shaders::BRICKS_WRITE.compute_pipeline(ctx, "write_bricks"),
            sample: shaders::OCTREE_SAMPLE.compute_pipeline(ctx, "sample"),
            raycast: shaders::OCTREE_RAYCAST.compute_pipeline(ctx, "raycast"),
            leaf_normals: shaders::OCTREE_LEAF_NORMALS.compute_pipeline(ctx, "leaf_normals"),
            sampler: ctx.device.create_sampler(&wgpu::SamplerDescriptor {
                label: Some("svo.bricks.trilinear"),
                mag_filter: wgpu::FilterMode::Linear,
                min_filter: wgpu::FilterMode::Linear,
                ..Default::default()
            }),
            unused: [super::values::LEVEL_INFO_BYTES, 16].map(|size| {
                ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("svo.octree.unused"),
                    size,
                    usage: U::STORAGE,
                    mapped_at_creation: false,
                })
            }),
            leaf_valued: std::sync::OnceLock::new(),
            normals: std::sync::OnceLock::new(),
            updates: std::sync::OnceLock::new(),
        }
    }

    /// The MIP-map of a tree's normals (`normal_values.wgsl`), for the tiled files.
    pub fn normals(&self, ctx: &Context) -> &wgpu::ComputePipeline {
        self.normals
            .get_or_init(|| shaders::OCTREE_NORMALS.compute_pipeline(ctx, "mipmap"))
    }

    /// An update in place's pipelines: count and scatter of the tiles it redoes, their bricks,
    /// their words staged and applied.
    pub fn update_pipelines(&self, ctx: &Context) -> &[wgpu::ComputePipeline; 5] {
        self.updates.get_or_init(|| {
            [
                shaders::OCTREE_LEVELS.compute_pipeline(ctx, "count_dirty"),
                shaders::OCTREE_LEVELS.compute_pipeline(ctx, "scatter_dirty"),
                shaders::BRICKS_UPDATE.compute_pipeline(ctx, "update_bricks"),
                shaders::OCTREE_LEAF_NORMALS.compute_pipeline(ctx, "stage_words"),
                shaders::OCTREE_LEAF_NORMALS.compute_pipeline(ctx, "apply_words"),
            ]
        })
    }

    /// The MIP-map and brick pipelines for leaves valued as `leaf_values` says.
    pub fn value_pipelines(&self, ctx: &Context, leaf_values: bool) -> [&wgpu::ComputePipeline; 2] {
        if !leaf_values {
            return [&self.mipmap, &self.bricks];
        }
        let [m, b] = self.leaf_valued.get_or_init(|| {
            let c = [("LEAF_VALUES", 1.0)];
            [
                shaders::OCTREE_MIPMAP.specialized_pipeline(ctx, "mipmap", &c),
                shaders::BRICKS_WRITE.specialized_pipeline(ctx, "write_bricks", &c),
            ]
        });
        [m, b]
    }
}

/// Exactly sized node pages for `tiles` tiles (pages of the device's page size).
pub(crate) fn node_pages(ctx: &Context, tiles: u32) -> Result<Vec<wgpu::Buffer>> {
    let page = ctx.node_page_tiles();
    (0..tiles.div_ceil(page))
        .map(|p| {
            let n = (tiles - p * page).min(page) as u64;
            ctx.buffer("svo.octree.nodes", n * 32, U::STORAGE | U::COPY_SRC | U::COPY_DST)
        })
        .collect()
}
