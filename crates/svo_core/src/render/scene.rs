//! What the renderer draws: world-space triangles with a material each, punctual lights and an
//! optional camera. Built from parts (Python's `svo.Scene`) or loaded from glTF / OBJ files.

use crate::camera::Camera;
use crate::error::{Result, SvoError};
use crate::mesh::Mesh;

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

impl Material {
    /// The material checked: colours finite and not negative; metallic, roughness and specular
    /// in [0, 1].
    pub fn validated(self) -> Result<Material> {
        let colours = self
            .base_color
            .iter()
            .chain(&self.emissive)
            .all(|v| v.is_finite() && *v >= 0.0);
        let unit = [self.metallic, self.roughness, self.specular]
            .iter()
            .all(|v| (0.0..=1.0).contains(v));
        if !colours || !unit {
            return Err(SvoError::InvalidArgument(format!(
                "material {self:?}: colours must be finite and not negative, metallic, roughness and \
                 specular in [0, 1]"
            )));
        }
        Ok(self)
    }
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

impl LightKind {
    /// Every kind by its name (glTF KHR_lights_punctual's).
    pub const NAMES: [(&'static str, LightKind); 3] = [
        ("point", LightKind::Point),
        ("spot", LightKind::Spot),
        ("directional", LightKind::Directional),
    ];

    pub fn name(self) -> &'static str {
        Self::NAMES.iter().find(|(_, k)| *k == self).map_or("point", |(n, _)| n)
    }
}

impl std::str::FromStr for LightKind {
    type Err = SvoError;
    fn from_str(s: &str) -> Result<LightKind> {
        Self::NAMES
            .iter()
            .find(|(n, _)| *n == s)
            .map(|(_, k)| *k)
            .ok_or_else(|| {
                let names: Vec<_> = Self::NAMES.iter().map(|(n, _)| *n).collect();
                SvoError::InvalidArgument(format!("light kind must be one of {}, not {s:?}", names.join(", ")))
            })
    }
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
    /// A light of `intensity` (W/sr, or W/m^2 for a directional light) times `color`, at the origin
    /// pointing down; refused where the intensity is negative or not finite.
    pub fn new(kind: LightKind, intensity: f32, color: [f32; 3]) -> Result<Light> {
        if !(intensity.is_finite() && intensity >= 0.0) {
            return Err(SvoError::InvalidArgument(format!(
                "light intensity must be finite and not negative, not {intensity}"
            )));
        }
        Ok(Light {
            kind,
            rgb: color.map(|c| c * intensity),
            position: [0.0; 3],
            direction: [0.0, -1.0, 0.0],
            inner_cone: 0.0,
            outer_cone: std::f32::consts::FRAC_PI_4,
            range: 0.0,
        })
    }

    /// Intensity and colour: the largest component of `rgb` and `rgb` divided by it (white for a
    /// black light).
    pub fn intensity_and_color(&self) -> (f32, [f32; 3]) {
        let peak = self.rgb.iter().copied().fold(0.0f32, f32::max);
        match peak > 0.0 {
            true => (peak, self.rgb.map(|c| c / peak)),
            false => (0.0, [1.0; 3]),
        }
    }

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

/// A part's placement checked: every entry finite.
pub fn check_transform(transform: &[[f64; 4]; 4]) -> Result<&[[f64; 4]; 4]> {
    if transform.iter().flatten().any(|v| !v.is_finite()) {
        return Err(SvoError::InvalidArgument(format!(
            "transform must be a finite 4x4 matrix, not {transform:?}"
        )));
    }
    Ok(transform)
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
        let material = material.validated()?;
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

    /// Appends a part placed by `transform` (4x4, column vectors, rows as written: the last
    /// column translates), its vertices transformed in double precision.
    pub fn add_transformed(&mut self, mesh: &Mesh, transform: &[[f64; 4]; 4], material: Material) -> Result<()> {
        let t = check_transform(transform)?;
        let placed = Mesh {
            positions: mesh
                .positions
                .iter()
                .map(|p| {
                    std::array::from_fn(|r| {
                        let v = t[r][0] * p[0] as f64 + t[r][1] * p[1] as f64 + t[r][2] * p[2] as f64;
                        (v + t[r][3]) as f32
                    })
                })
                .collect(),
            ..mesh.clone()
        };
        self.add(&placed, material)
    }

    /// The parts as [`Scene::add`] appended them: each material's triangles with the vertices
    /// they use (vertex colours white where a part had none).
    pub fn parts(&self) -> Vec<(Mesh, Material)> {
        let mut parts = Vec::new();
        let mut t0 = 0usize;
        while t0 < self.tri_material.len() {
            let id = self.tri_material[t0];
            let t1 = t0 + self.tri_material[t0..].iter().take_while(|&&m| m == id).count();
            let tris = &self.mesh.triangles[t0..t1];
            // `add` appends a part's vertices and triangles contiguously.
            let lo = tris.iter().flatten().min().copied().unwrap_or(0) as usize;
            let hi = tris.iter().flatten().max().copied().unwrap_or(0) as usize + 1;
            let mesh = Mesh {
                positions: self.mesh.positions[lo..hi].to_vec(),
                triangles: tris.iter().map(|t| t.map(|i| i - lo as u32)).collect(),
                colors: self.mesh.colors.as_ref().map(|c| c[lo..hi].to_vec()),
            };
            parts.push((mesh, self.materials[id as usize]));
            t0 = t1;
        }
        parts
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

    /// The bounding sphere of the scene's triangles: centre and radius (at least 1e-6).
    pub fn bounding_sphere(&self) -> (glam::Vec3, f32) {
        let (lo, hi) = self.mesh.bounds();
        let (lo, hi) = (glam::Vec3::from(lo), glam::Vec3::from(hi));
        ((lo + hi) * 0.5, ((hi - lo).length() * 0.5).max(1e-6))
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

#[cfg(test)]
mod tests {
    use super::*;

    fn triangle(z: f32) -> Mesh {
        Mesh::new(vec![[0.0, 0.0, z], [1.0, 0.0, z], [0.0, 1.0, z]], vec![[0, 1, 2]], None).unwrap()
    }

    #[test]
    fn parts_come_back_as_they_were_added() {
        let mut scene = Scene::default();
        let red = Material {
            base_color: [0.9, 0.1, 0.1],
            ..Material::default()
        };
        let t = [
            [2.0, 0.0, 0.0, 1.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, -3.0],
            [0.0, 0.0, 0.0, 1.0],
        ];
        scene.add(&triangle(0.0), Material::default()).unwrap();
        scene.add_transformed(&triangle(1.0), &t, red).unwrap();
        let parts = scene.parts();
        assert_eq!(parts.len(), 2);
        assert_eq!(parts[0].0.positions, triangle(0.0).positions);
        assert_eq!(
            parts[1].0.positions,
            vec![[1.0, 0.0, -2.0], [3.0, 0.0, -2.0], [1.0, 1.0, -2.0]]
        );
        assert_eq!(parts[1].0.triangles, vec![[0, 1, 2]]);
        assert_eq!((parts[0].1, parts[1].1), (Material::default(), red));
    }

    #[test]
    fn bad_parts_and_lights_are_refused_and_leave_the_scene_unchanged() {
        let mut scene = Scene::default();
        let bad = Material {
            roughness: 1.5,
            ..Material::default()
        };
        assert!(scene.add(&triangle(0.0), bad).is_err());
        let mut t = [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ];
        t[1][3] = f64::NAN;
        assert!(scene.add_transformed(&triangle(0.0), &t, Material::default()).is_err());
        assert!(Light::new(LightKind::Point, -1.0, [1.0; 3]).is_err());
        let flipped = Light {
            inner_cone: 1.0,
            outer_cone: 0.5,
            ..Light::new(LightKind::Spot, 1.0, [1.0; 3]).unwrap()
        };
        assert!(scene.add_light(flipped).is_err());
        assert!(scene.mesh.triangles.is_empty() && scene.materials.is_empty() && scene.lights.is_empty());
        assert!("torch".parse::<LightKind>().is_err());
        for (name, kind) in LightKind::NAMES {
            assert_eq!(name.parse::<LightKind>().unwrap(), kind);
            assert_eq!(kind.name(), name);
        }
    }

    #[test]
    fn intensity_and_colour_split_the_light_back() {
        let l = Light::new(LightKind::Point, 4.0, [0.5, 1.0, 0.25]).unwrap();
        assert_eq!(l.rgb, [2.0, 4.0, 1.0]);
        assert_eq!(l.intensity_and_color(), (4.0, [0.5, 1.0, 0.25]));
    }
}
