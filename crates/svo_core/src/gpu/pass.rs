//! Recording helpers shared by every compute stage.

use super::{workgroups, Context};

/// How a compute dispatch is sized: by invocation count (256-wide workgroups) or by the
/// workgroup counts the GPU wrote into an indirect-args buffer.
#[derive(Clone, Copy)]
pub enum Size<'a> {
    Invocations(u32),
    Indirect(&'a wgpu::Buffer, u64),
}

/// Records one compute pass of `pipeline`: one dispatch with `groups` bound at their indices,
/// timed as `timing`.
pub fn compute_pass(
    enc: &mut wgpu::CommandEncoder,
    label: &str,
    timing: Option<wgpu::ComputePassTimestampWrites<'_>>,
    pipeline: &wgpu::ComputePipeline,
    groups: &[(u32, &wgpu::BindGroup)],
    size: Size<'_>,
) {
    let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
        label: Some(label),
        timestamp_writes: timing,
    });
    pass.set_pipeline(pipeline);
    for (index, bg) in groups {
        pass.set_bind_group(*index, *bg, &[]);
    }
    match size {
        Size::Invocations(n) => {
            let (x, y) = workgroups(n);
            pass.dispatch_workgroups(x, y, 1);
        }
        Size::Indirect(args, offset) => pass.dispatch_workgroups_indirect(args, offset),
    }
}

/// A stage's own bind group (group 0 of `pipe`) with `entries` at their bindings.
pub fn bind(
    ctx: &Context,
    pipe: &wgpu::ComputePipeline,
    label: &str,
    entries: &[(u32, wgpu::BindingResource<'_>)],
) -> wgpu::BindGroup {
    ctx.bind_group(&pipe.get_bind_group_layout(0), label, entries)
}
