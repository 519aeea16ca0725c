//! Sampling the brick pool at points on the GPU, through the hardware trilinear filter.

use super::Octree;
use crate::error::{Result, SvoError};
use crate::gpu::{bind, compute_pass, Size};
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

#[cfg(test)]
pub(super) fn mirror() -> crate::shaders::Mirror {
    crate::shaders::mirror!(SampleParams => "SampleParams" in crate::shaders::OCTREE_SAMPLE; origin, inv_h, count, lod)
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
        let params = SampleParams {
            origin: self.grid.origin,
            inv_h: self.resolution() as f32 / self.grid.size,
            count: n as u32,
            lod,
            _pad: [0; 2],
        };
        let params = ctx.storage_with("svo.sample.params", bytemuck::bytes_of(&params), U::empty())?;
        let p = &self.pipes;
        let own = [
            (0, params.as_entire_binding()),
            (1, pts.as_entire_binding()),
            (2, out.as_entire_binding()),
        ];
        let bg = bind(ctx, &p.sample, "svo.octree_sample", &own);
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        compute_pass(
            &mut enc,
            "svo.octree_sample",
            None,
            &p.sample,
            &self.lookup_groups(&bg),
            Size::Invocations(n as u32),
        );
        let v = ctx
            .read_after(enc, "svo.sample.readback", &[(&out, n as u64 * 16)])?
            .concat();
        Ok(v)
    }
}

impl Octree {
    /// `own` at group 0 with the octree's node pool and albedo lookup (`common/octree_lookup.wgsl`).
    pub(crate) fn lookup_groups<'a>(&'a self, own: &'a wgpu::BindGroup) -> [(u32, &'a wgpu::BindGroup); 3] {
        [(0, own), (1, &self.groups.nodes), (2, &self.groups.albedo)]
    }
}
