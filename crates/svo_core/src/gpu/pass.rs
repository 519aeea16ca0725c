//! Recording helpers shared by every compute stage.

use super::{workgroups, Context};

/// How a compute dispatch is sized: by invocation count (256-wide workgroups) or by the
/// workgroup counts the GPU wrote into an indirect-args buffer.
pub enum Size<'a> {
    Invocations(u32),
    Indirect(&'a wgpu::Buffer, u64),
}

/// Records one compute pass of `pipeline`: one dispatch per bind group, timed as `timing`.
pub fn compute_pass(
    enc: &mut wgpu::CommandEncoder,
    label: &str,
    timing: Option<wgpu::ComputePassTimestampWrites<'_>>,
    pipeline: &wgpu::ComputePipeline,
    groups: &[wgpu::BindGroup],
    size: Size<'_>,
) {
    let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
        label: Some(label),
        timestamp_writes: timing,
    });
    pass.set_pipeline(pipeline);
    for bg in groups {
        pass.set_bind_group(0, bg, &[]);
        match size {
            Size::Invocations(n) => {
                let (x, y) = workgroups(n);
                pass.dispatch_workgroups(x, y, 1);
            }
            Size::Indirect(args, offset) => pass.dispatch_workgroups_indirect(args, offset),
        }
    }
}

/// A bind group for group 0 of `layout` with the given buffers at bindings 0, 1, 2, ...
pub fn bind(
    ctx: &Context,
    layout: &wgpu::BindGroupLayout,
    label: &str,
    buffers: &[wgpu::BufferBinding<'_>],
) -> wgpu::BindGroup {
    let entries: Vec<wgpu::BindGroupEntry> = buffers
        .iter()
        .enumerate()
        .map(|(i, b)| wgpu::BindGroupEntry {
            binding: i as u32,
            resource: wgpu::BindingResource::Buffer(b.clone()),
        })
        .collect();
    ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(label),
        layout,
        entries: &entries,
    })
}

/// A bind group for group 0 of `pipe` with explicitly numbered resources.
pub fn bind_numbered(
    ctx: &Context,
    pipe: &wgpu::ComputePipeline,
    label: &str,
    entries: Vec<(u32, wgpu::BindingResource<'_>)>,
) -> wgpu::BindGroup {
    let entries: Vec<wgpu::BindGroupEntry> = entries
        .into_iter()
        .map(|(binding, resource)| wgpu::BindGroupEntry { binding, resource })
        .collect();
    ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(label),
        layout: &pipe.get_bind_group_layout(0),
        entries: &entries,
    })
}

/// `(0, a), (1, b), ...` followed by `rest`.
pub fn numbered<'a>(
    seq: impl IntoIterator<Item = wgpu::BindingResource<'a>>,
    rest: Vec<(u32, wgpu::BindingResource<'a>)>,
) -> Vec<(u32, wgpu::BindingResource<'a>)> {
    seq.into_iter()
        .enumerate()
        .map(|(i, r)| (i as u32, r))
        .chain(rest)
        .collect()
}
