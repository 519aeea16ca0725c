//! A quick look at an octree: primary rays through the node pool on the GPU, shaded by the
//! leaves' brick colour and their normals (kept in the leaf node words), with a shadow ray.

use super::Octree;
use crate::camera::Camera;
use crate::error::{Result, SvoError};
use crate::gpu::{bind, compute_pass, Size};
use glam::Vec3;
use wgpu::BufferUsages as U;

/// Mirrors `Camera` in `shaders/octree_raycast.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct GpuCamera {
    eye: [f32; 3],
    tan_half_fov: f32,
    forward: [f32; 3],
    aspect: f32,
    right: [f32; 3],
    width: u32,
    up: [f32; 3],
    height: u32,
    light: [f32; 3],
    level: u32,
}

#[cfg(test)]
pub(super) fn mirror() -> crate::shaders::Mirror {
    crate::shaders::mirror!(GpuCamera => "Camera" in crate::shaders::OCTREE_RAYCAST;
        eye, tan_half_fov, forward, aspect, right, width, up, height, light, level)
}

impl Octree {
    /// A camera looking at the centre of the occupied space from the front-right and above, far
    /// enough to see all of it.
    pub fn framing_camera(&self) -> Result<Camera> {
        let (lo, hi) = self.occupied_bounds()?;
        let (lo, hi) = (Vec3::from(lo), Vec3::from(hi));
        let centre = (lo + hi) * 0.5;
        let dir = Vec3::new(0.55, 0.45, 0.75).normalize();
        let fov_y = 40.0f32;
        let radius = (hi - lo).length() * 0.5;
        let distance = radius / (fov_y.to_radians() * 0.5).sin();
        Ok(Camera {
            eye: (centre + dir * distance).into(),
            target: centre.into(),
            up: [0.0, 1.0, 0.0],
            fov_y,
        })
    }

    /// Renders `width` x `height` linear RGB + coverage (alpha 1 where a voxel was hit), row 0 at the top.
    pub fn render_voxels(&self, width: u32, height: u32, camera: &Camera) -> Result<Vec<[f32; 4]>> {
        self.render_level(width, height, camera, self.levels)
    }

    /// [`Octree::render_voxels`] of the occupied nodes of `level` (1 to the leaves' level), each
    /// drawn as its cube in its MIP-mapped colour: the octree as a coarser grid.
    pub fn render_level(&self, width: u32, height: u32, camera: &Camera, level: u32) -> Result<Vec<[f32; 4]>> {
        let ctx = &*self.ctx;
        if level == 0 || level > self.levels {
            return Err(SvoError::InvalidArgument(format!(
                "level must be from 1 to the octree's {}, not {level}",
                self.levels
            )));
        }
        let max = ctx.limits.max_texture_dimension_2d;
        if width == 0 || height == 0 || width > max || height > max {
            return Err(SvoError::InvalidArgument(format!(
                "image size must be between 1 and {max} pixels a side, not {width}x{height}"
            )));
        }
        let (forward, right, up) = camera.basis()?;
        let inv_h = self.resolution() as f32 / self.grid.size;
        let eye = (Vec3::from(camera.eye) - Vec3::from(self.grid.origin)) * inv_h;
        // The key light comes from above, behind the camera's left shoulder.
        let light = (up * 0.8 - right * 0.45 - forward * 0.4).normalize();
        let gpu = GpuCamera {
            eye: eye.into(),
            tan_half_fov: (camera.fov_y.to_radians() * 0.5).tan(),
            forward: forward.into(),
            aspect: width as f32 / height as f32,
            right: right.into(),
            width,
            up: up.into(),
            height,
            light: light.into(),
            level,
        };
        let n = width as u64 * height as u64;
        let cam = ctx.storage_with("svo.raycast.camera", bytemuck::bytes_of(&gpu), U::empty())?;
        let image = ctx.buffer("svo.raycast.image", n * 16, U::STORAGE | U::COPY_SRC)?;
        let p = &self.pipes;
        let own = [(0, cam.as_entire_binding()), (1, image.as_entire_binding())];
        let bg = bind(ctx, &p.raycast, "svo.octree_raycast", &own);
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        compute_pass(
            &mut enc,
            "svo.octree_raycast",
            None,
            &p.raycast,
            &self.lookup_groups(&bg),
            Size::Invocations(n as u32),
        );
        let out = ctx
            .read_after(enc, "svo.raycast.readback", &[(&image, n * 16)])?
            .concat();
        Ok(out)
    }
}
