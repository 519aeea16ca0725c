//! Shader modules and pipelines of the voxelizer, created once per `Voxelizer`.

pub use crate::gpu::bind;
use crate::gpu::Context;
use crate::shaders;

/// Mirrors `GridParams` in `shaders/common/grid.wgsl` (64 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GridParams {
    pub origin: [f32; 3],
    pub inv_h: f32,
    pub resolution: u32,
    pub levels: u32,
    pub mode: u32,
    pub tri_count: u32,
    pub frag_capacity: u32,
    pub node_capacity: u32,
    pub voxel_capacity: u32,
    pub eps: f32,
    pub has_colors: u32,
    pub voxel_count: u32,
    pub list_capacity: u32,
    pub _pad1: u32,
}

#[cfg(test)]
pub(crate) fn mirror() -> crate::shaders::Mirror {
    crate::shaders::mirror!(GridParams => "GridParams" in shaders::VOXELIZE_SETUP;
        origin, inv_h, resolution, levels, mode, tri_count, frag_capacity, node_capacity,
        voxel_capacity, eps, has_colors, voxel_count, list_capacity)
}

/// Bytes of one `Tri` record (shaders/common/triangle.wgsl).
pub const TRI_BYTES: u64 = 144;
/// Bytes of one voxel fragment.
pub const FRAG_BYTES: u64 = 16;

pub struct Pipelines {
    pub setup: wgpu::ComputePipeline,
    pub raster: wgpu::RenderPipeline,
    pub fragment_args: wgpu::ComputePipeline,
    pub create_args: wgpu::ComputePipeline,
    pub init_args: wgpu::ComputePipeline,
    pub flag: wgpu::ComputePipeline,
    pub create: wgpu::ComputePipeline,
    pub init: wgpu::ComputePipeline,
    pub merge: wgpu::ComputePipeline,
    pub compact: wgpu::ComputePipeline,
}

fn raster(ctx: &Context, m: &wgpu::ShaderModule) -> wgpu::RenderPipeline {
    ctx.device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(&shaders::VOXELIZE_RASTER.label()),
        layout: None,
        vertex: wgpu::VertexState {
            module: m,
            entry_point: Some("vs"),
            compilation_options: Default::default(),
            buffers: &[],
        },
        primitive: wgpu::PrimitiveState {
            cull_mode: None,
            ..Default::default()
        },
        depth_stencil: None,
        multisample: wgpu::MultisampleState::default(),
        fragment: Some(wgpu::FragmentState {
            module: m,
            entry_point: Some("fs_voxelize"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: ATTACHMENT_FORMAT,
                blend: None,
                write_mask: wgpu::ColorWrites::empty(),
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// The raster pass needs a colour target of the viewport's size; nothing is written to it.
pub const ATTACHMENT_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R8Unorm;

impl Pipelines {
    pub fn new(ctx: &Context) -> Pipelines {
        let raster_module = shaders::VOXELIZE_RASTER.module(ctx);
        // One pipeline for both modes: the fragment shader reads the mode from the grid.
        Pipelines {
            setup: shaders::VOXELIZE_SETUP.compute_pipeline(ctx, "setup"),
            raster: raster(ctx, &raster_module),
            fragment_args: shaders::INDIRECT_ARGS.compute_pipeline(ctx, "fragment_args"),
            create_args: shaders::INDIRECT_ARGS.compute_pipeline(ctx, "create_args"),
            init_args: shaders::INDIRECT_ARGS.compute_pipeline(ctx, "init_args"),
            flag: shaders::OCTREE_FLAG.compute_pipeline(ctx, "flag"),
            create: shaders::OCTREE_CREATE.compute_pipeline(ctx, "create"),
            init: shaders::OCTREE_INIT.compute_pipeline(ctx, "init"),
            merge: shaders::VOXELS_MERGE.compute_pipeline(ctx, "merge"),
            compact: shaders::VOXELS_COMPACT.compute_pipeline(ctx, "compact"),
        }
    }
}
