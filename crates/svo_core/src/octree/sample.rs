//! Sampling the brick pool at points on the GPU, through the hardware trilinear filter.

use super::Octree;
use crate::error::{Result, SvoError};
use crate::gpu::workgroups;
use wgpu::BufferUsages as U;

/// Mirrors `SampleParams` in `shaders/octree_sample.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct SampleParams {
    origin: [f32; 3],
    inv_h: f32,
    count: u32,
    lod: f32,
    _pad: [u32; 2],
}

impl Octree {
    /// Premultiplied RGBA at world `points`, one dispatch. `lod` 0 is the finest level; a
    /// fractional lod blends the two levels around it; it is clamped to 0 ..= levels - 1.
    pub fn sample(&self, points: &[[f32; 3]], lod: f32) -> Result<Vec<[f32; 4]>> {
        if !lod.is_finite() {
            return Err(SvoError::InvalidArgument(format!("lod must be finite, not {lod}")));
        }
        if points.iter().flatten().any(|v| !v.is_finite()) {
            return Err(SvoError::InvalidArgument("points must be finite".into()));
        }
        let ctx = &*self.ctx;
        let n = points.len();
        if n == 0 {
            return Ok(Vec::new());
        }
        let padded: Vec<[f32; 4]> = points.iter().map(|p| [p[0], p[1], p[2], 0.0]).collect();
        let pts = ctx.storage_with("svo.sample.points", bytemuck::cast_slice(&padded), U::empty())?;
        let out = ctx.buffer("svo.sample.values", n as u64 * 16, U::STORAGE | U::COPY_SRC)?;
        let staging = ctx.buffer("svo.sample.readback", n as u64 * 16, U::MAP_READ | U::COPY_DST)?;
        let params = SampleParams {
            origin: self.grid.origin,
            inv_h: self.resolution() as f32 / self.grid.size,
            count: n as u32,
            lod,
            _pad: [0; 2],
        };
        let params = ctx.storage_with("svo.sample.params", bytemuck::bytes_of(&params), U::UNIFORM)?;
        let p = &self.pipes;
        let res = [
            params.as_entire_binding(),
            pts.as_entire_binding(),
            out.as_entire_binding(),
        ];
        let bg = super::build::bind_resources(ctx, &p.sample, "svo.octree_sample", &res);
        let lookup = self.lookup_group(&p.sample);
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        dispatch_with_lookup(&mut enc, "svo.octree_sample", &p.sample, &bg, &lookup, n as u32);
        enc.copy_buffer_to_buffer(&out, 0, &staging, 0, n as u64 * 16);
        ctx.queue.submit([enc.finish()]);
        let v = ctx.map_read_with(&staging, |b| bytemuck::pod_collect_to_vec(&b[..n * 16]))?;
        ctx.check()?;
        Ok(v)
    }
}

impl Octree {
    /// Bind group 1 of the stages that read the octree (`shaders/common/octree_lookup.wgsl`).
    pub(crate) fn lookup_group(&self, pipe: &wgpu::ComputePipeline) -> wgpu::BindGroup {
        let view = self.bricks.create_view(&Default::default());
        self.ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("svo.octree_lookup"),
            layout: &pipe.get_bind_group_layout(1),
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: self.layout_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: self.nodes.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::TextureView(&view),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: wgpu::BindingResource::Sampler(&self.pipes.sampler),
                },
            ],
        })
    }
}

/// One compute pass of `n` invocations with the stage's own group 0 and the octree's group 1.
pub(crate) fn dispatch_with_lookup(
    enc: &mut wgpu::CommandEncoder,
    label: &str,
    pipe: &wgpu::ComputePipeline,
    own: &wgpu::BindGroup,
    lookup: &wgpu::BindGroup,
    n: u32,
) {
    let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
        label: Some(label),
        timestamp_writes: None,
    });
    pass.set_pipeline(pipe);
    pass.set_bind_group(0, own, &[]);
    pass.set_bind_group(1, lookup, &[]);
    let (x, y) = workgroups(n);
    pass.dispatch_workgroups(x, y, 1);
}
