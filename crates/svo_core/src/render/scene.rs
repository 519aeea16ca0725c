//! What the renderer draws: world-space triangles with a material each, punctual lights and an
//! optional camera. Built from parts (Python's `svo.Scene`) or loaded from glTF / OBJ files.

use crate::error::{Result, SvoError};
use crate::mesh::Mesh;
use crate::octree::Camera;

/// glTF's metallic-roughness model (factors only); `specular` scales the dielectric reflectance
/// F0 = 0.08 * specular (glTF's 0.04 is 0.5); `emissive` is radiance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    pub base_color: [f32; 3],
    pub metallic: f32,
    pub roughness: f32,
    pub specular: f32,
    pub emissive: [f32; 3],
}

impl Default for Material {
    fn default() -> Material {
        Material {
            base_color: [0.8; 3],
            metallic: 0.0,
            roughness: 0.5,
            specular: 0.5,
            emissive: [0.0; 3],
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LightKind {
    Point = 0,
    Spot = 1,
    Directional = 2,
}

/// A punctual light. `rgb` is intensity times colour: radiant intensity (W/sr) for point and spot
/// lights, irradiance (W/m^2) for directional ones. `direction` is where the light travels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    pub kind: LightKind,
    pub rgb: [f32; 3],
    pub position: [f32; 3],
    pub direction: [f32; 3],
    /// Spot cone half-angles, radians.
    pub inner_cone: f32,
    pub outer_cone: f32,
    /// 0: no limit.
    pub range: f32,
}

impl Light {
    /// The light checked (finite values, colour not negative, direction not zero, spot cones in
    /// order) with its direction normalised.
    pub fn validated(self) -> Result<Light> {
        let light = self;
        let values = light.rgb.iter().chain(&light.position).chain(&light.direction);
        let finite = values
            .chain([&light.inner_cone, &light.outer_cone, &light.range])
            .all(|v| v.is_finite());
        let dir = glam::Vec3::from(light.direction);
        if !finite || light.rgb.iter().any(|&c| c < 0.0) || dir.length() < 1e-12 || light.range < 0.0 {
            return Err(SvoError::InvalidArgument(format!(
                "light {light:?}: values must be finite, colour not negative, direction not zero"
            )));
        }
        if !(0.0 <= light.inner_cone
            && light.inner_cone <= light.outer_cone
            && light.outer_cone <= std::f32::consts::FRAC_PI_2 + 1e-6)
        {
            return Err(SvoError::InvalidArgument(
                "spot cones need 0 <= inner_cone <= outer_cone <= pi/2 (radians)".into(),
            ));
        }
        Ok(Light {
            direction: dir.normalize().into(),
            ..light
        })
    }
}

/// Triangles in world space; `mesh.colors` are the vertex colours (white where a part has none),
/// which multiply the material's base colour.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    pub mesh: Mesh,
    pub tri_material: Vec<u32>,
    pub materials: Vec<Material>,
    pub lights: Vec<Light>,
    pub camera: Option<Camera>,
}

impl Scene {
    /// Appends a part: its (world-space) mesh and its material.
    pub fn add(&mut self, mesh: &Mesh, material: Material) -> Result<()> {
        mesh.validate()?;
        let finite = material
            .base_color
            .iter()
            .chain(&material.emissive)
            .all(|v| v.is_finite() && *v >= 0.0);
        let unit = [material.metallic, material.roughness, material.specular]
            .iter()
            .all(|v| (0.0..=1.0).contains(v));
        if !finite || !unit {
            return Err(SvoError::InvalidArgument(format!(
                "material {material:?}: colours must be finite and not negative, metallic, roughness and \
                 specular in [0, 1]"
            )));
        }
        let id = self.materials.len() as u32;
        self.materials.push(material);
        let mut part = mesh.clone();
        part.colors.get_or_insert_with(|| vec![[255; 4]; mesh.positions.len()]);
        if self.mesh.colors.is_none() {
            self.mesh.colors = Some(Vec::new());
        }
        self.mesh.append(&part);
        self.tri_material.extend(std::iter::repeat_n(id, mesh.triangles.len()));
        Ok(())
    }

    pub fn add_light(&mut self, light: Light) -> Result<()> {
        self.lights.push(light.validated()?);
        Ok(())
    }

    /// The mesh the octree voxelizes: vertex colours times the diffuse albedo, base colour x
    /// (1 - metallic) (linear RGBA8): the light its voxels reflect into the cones is the diffuse
    /// part (a metal's reflection is all specular, which voxels do not keep).
    pub fn albedo_mesh(&self) -> Mesh {
        let mut mesh = self.mesh.clone();
        let colors = mesh
            .colors
            .get_or_insert_with(|| vec![[255; 4]; self.mesh.positions.len()]);
        for (t, tri) in self.mesh.triangles.iter().enumerate() {
            let m = &self.materials[self.tri_material[t] as usize];
            let diffuse = 1.0 - m.metallic; // validated to 0..=1
            for &v in tri {
                let c = &mut colors[v as usize];
                let src = self.mesh.colors.as_ref().map_or([255; 4], |s| s[v as usize]);
                for a in 0..3 {
                    c[a] = (src[a] as f32 * m.base_color[a].min(1.0) * diffuse).round() as u8;
                }
            }
        }
        mesh
    }

    /// The emissive triangles with their emission as vertex colours, as a fraction of the
    /// returned scale (the largest emission component); None when nothing glows.
    pub fn emission_mesh(&self) -> Option<(Mesh, f32)> {
        let scale = self.materials.iter().flat_map(|m| m.emissive).fold(0.0f32, f32::max);
        if scale <= 0.0 {
            return None;
        }
        let mut mesh = Mesh::default();
        for (t, tri) in self.mesh.triangles.iter().enumerate() {
            let e = self.materials[self.tri_material[t] as usize].emissive;
            if e.iter().all(|&v| v <= 0.0) {
                continue;
            }
            let c = [e[0], e[1], e[2]].map(|v| (v / scale * 255.0).round() as u8);
            let base = mesh.positions.len() as u32;
            mesh.positions
                .extend(tri.iter().map(|&v| self.mesh.positions[v as usize]));
            mesh.triangles.push([base, base + 1, base + 2]);
            mesh.colors
                .get_or_insert_with(Vec::new)
                .extend([[c[0], c[1], c[2], 255]; 3]);
        }
        Some((mesh, scale))
    }

    pub fn validate(&self) -> Result<()> {
        if self.mesh.triangles.is_empty() {
            return Err(SvoError::InvalidArgument(
                "the scene has no triangles: add a mesh".into(),
            ));
        }
        self.mesh.validate()
    }
}
