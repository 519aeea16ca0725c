//! View and projection matrices (right-handed, depth 0..1 as wgpu's clip space wants).

use glam::{Mat4, Vec3, Vec4};

/// World to view: the eye at the origin looking down -z, `up` towards +y.
pub fn look_at(eye: Vec3, target: Vec3, up: Vec3) -> Mat4 {
    let f = (target - eye).normalize();
    let s = f.cross(up).normalize();
    let u = s.cross(f);
    Mat4::from_cols(
        Vec4::new(s.x, u.x, -f.x, 0.0),
        Vec4::new(s.y, u.y, -f.y, 0.0),
        Vec4::new(s.z, u.z, -f.z, 0.0),
        Vec4::new(-s.dot(eye), -u.dot(eye), f.dot(eye), 1.0),
    )
}

/// Perspective with vertical field of view `fov_y` (radians); depth 0 at `near`, 1 at `far`.
pub fn perspective(fov_y: f32, aspect: f32, near: f32, far: f32) -> Mat4 {
    let h = 1.0 / (0.5 * fov_y).tan();
    let r = far / (near - far);
    Mat4::from_cols(
        Vec4::new(h / aspect, 0.0, 0.0, 0.0),
        Vec4::new(0.0, h, 0.0, 0.0),
        Vec4::new(0.0, 0.0, r, -1.0),
        Vec4::new(0.0, 0.0, r * near, 0.0),
    )
}

/// Orthographic box [l, r] x [b, t] x [-near, -far] of view space to clip space.
pub fn orthographic(l: f32, r: f32, b: f32, t: f32, near: f32, far: f32) -> Mat4 {
    let d = 1.0 / (near - far);
    Mat4::from_cols(
        Vec4::new(2.0 / (r - l), 0.0, 0.0, 0.0),
        Vec4::new(0.0, 2.0 / (t - b), 0.0, 0.0),
        Vec4::new(0.0, 0.0, d, 0.0),
        Vec4::new(-(r + l) / (r - l), -(t + b) / (t - b), d * near, 1.0),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clip(m: Mat4, p: Vec3) -> Vec3 {
        let c = m * p.extend(1.0);
        c.truncate() / c.w
    }

    #[test]
    fn perspective_maps_near_and_far_to_0_and_1() {
        let v = look_at(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, Vec3::Y);
        let p = perspective(90f32.to_radians(), 2.0, 1.0, 10.0) * v;
        assert!((clip(p, Vec3::new(0.0, 0.0, 4.0)).z).abs() < 1e-6);
        assert!((clip(p, Vec3::new(0.0, 0.0, -5.0)).z - 1.0).abs() < 1e-6);
        // 45 degrees up at distance 5 is the top edge; right is +x.
        assert!((clip(p, Vec3::new(0.0, 5.0, 0.0)).y - 1.0).abs() < 1e-5);
        assert!((clip(p, Vec3::new(10.0, 0.0, 0.0)).x - 1.0).abs() < 1e-5);
    }

    #[test]
    fn orthographic_maps_the_box_to_clip_space() {
        let v = look_at(Vec3::new(0.0, 10.0, 0.0), Vec3::ZERO, Vec3::Z);
        let p = orthographic(-2.0, 2.0, -2.0, 2.0, 0.0, 20.0) * v;
        let c = clip(p, Vec3::new(2.0, 0.0, 0.0));
        assert!((c.z - 0.5).abs() < 1e-6 && (c.x.abs() - 1.0).abs() < 1e-6, "{c}");
    }
}
