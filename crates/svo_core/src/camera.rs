//! The pinhole camera the renderer and the octree's ray cast look through.

use crate::error::{Result, SvoError};
use glam::Vec3;

/// A pinhole camera in world units.
#[derive(Clone, Copy, Debug)]
pub struct Camera {
    pub eye: [f32; 3],
    pub target: [f32; 3],
    pub up: [f32; 3],
    /// Vertical field of view, degrees.
    pub fov_y: f32,
}

impl Camera {
    /// Checks the camera (finite values, fov in [1, 179) degrees, eye and target apart, up not
    /// along the view) and returns its unit forward, right and up vectors.
    pub fn basis(&self) -> Result<(Vec3, Vec3, Vec3)> {
        let eye = Vec3::from(self.eye);
        let forward = Vec3::from(self.target) - eye;
        let all = self.eye.iter().chain(&self.target).chain(&self.up).chain([&self.fov_y]);
        if all.into_iter().any(|v| !v.is_finite()) {
            return Err(SvoError::InvalidArgument("camera values must be finite".into()));
        }
        if !(1.0..179.0).contains(&self.fov_y) {
            return Err(SvoError::InvalidArgument(format!(
                "camera fov must be between 1 and 179 degrees, not {}",
                self.fov_y
            )));
        }
        let forward = forward
            .try_normalize()
            .ok_or_else(|| SvoError::InvalidArgument("camera eye and target must differ".into()))?;
        let right = forward
            .cross(Vec3::from(self.up))
            .try_normalize()
            .ok_or_else(|| SvoError::InvalidArgument("camera up must not be parallel to the view direction".into()))?;
        Ok((forward, right, right.cross(forward)))
    }
}
