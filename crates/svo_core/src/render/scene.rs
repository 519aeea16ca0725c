//! What the renderer draws: world-space triangles with a material each, punctual lights and an
//! optional camera. Built from parts (Python's `svo.Scene`) or loaded from glTF / OBJ files.

use crate::camera::Camera;
use crate::error::{Result, SvoError};
use crate::mesh::Mesh;
use crate::mesh::{Image, Texture, TextureSlot};
use std::path::Path;
use std::sync::Arc;

/// How a material's alpha (base colour factor x vertex colour x texture) covers its surface
/// (glTF's alphaMode).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum AlphaMode {
    /// Alpha is ignored.
    #[default]
    Opaque,
    /// Texels below the cutoff are holes (in the camera, the shadows and the voxels).
    Mask(f32),
    /// Partly transparent: the camera pass keeps a pixel with probability alpha (a stable hash
    /// per pixel; screen-door transparency), shadows and voxels treat it as opaque.
    Blend,
}

impl AlphaMode {
    /// The mode by glTF's name (`OPAQUE`, `MASK`, `BLEND`, any case), MASK with `cutoff`.
    pub fn from_name(name: &str, cutoff: f32) -> Result<AlphaMode> {
        match name.to_ascii_lowercase().as_str() {
            "opaque" => Ok(AlphaMode::Opaque),
            "mask" if cutoff.is_finite() && cutoff >= 0.0 => Ok(AlphaMode::Mask(cutoff)),
            "mask" => Err(SvoError::InvalidArgument(format!(
                "alpha_cutoff must be finite and not negative, not {cutoff}"
            ))),
            "blend" => Ok(AlphaMode::Blend),
            _ => Err(SvoError::InvalidArgument(format!(
                "alpha_mode must be one of opaque, mask, blend, not {name:?}"
            ))),
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            AlphaMode::Opaque => "opaque",
            AlphaMode::Mask(_) => "mask",
            AlphaMode::Blend => "blend",
        }
    }
}

/// glTF's metallic-roughness model; `specular` scales the dielectric reflectance
/// F0 = 0.08 * specular (glTF's 0.04 is 0.5); `emissive` is radiance. `maps` are its textures in
/// [`SLOTS`](crate::mesh::SLOTS)' order (base colour, metallic-roughness, normal,
/// occlusion, emissive), each multiplying its factor as glTF says and sampled per pixel by the
/// camera pass; the voxels take them per voxel fragment too: the base-colour map darkened by the
/// metallic map texel by texel (where both read the same UVs) and the emissive map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    pub base_color: [f32; 3],
    pub metallic: f32,
    pub roughness: f32,
    pub specular: f32,
    pub emissive: [f32; 3],
    /// Seen from both sides (the default); a single-sided surface is invisible to the camera
    /// from behind, as glTF's `doubleSided: false` says (its shadows and voxels stay two-sided).
    pub double_sided: bool,
    pub maps: [Option<TextureSlot>; 5],
    /// The normal map's xy scale (glTF's normalTexture.scale).
    pub normal_scale: f32,
    /// How much the occlusion map darkens indirect light (glTF's occlusionTexture.strength).
    pub occlusion_strength: f32,
    /// The base colour's alpha factor.
    pub alpha: f32,
    pub alpha_mode: AlphaMode,
    /// KHR_materials_unlit: the surface shows its base colour, unlit (and glows with it into the
    /// cones, reflecting nothing).
    pub unlit: bool,
}

impl Material {
    /// Whether it emits light into the cones (an unlit surface glows with its colour).
    pub fn glows(&self) -> bool {
        self.unlit || self.emissive.iter().any(|&v| v > 0.0)
    }

    /// The material checked: colours finite and not negative; metallic, roughness, specular,
    /// alpha and occlusion strength in [0, 1], the normal scale and UV transforms finite.
    pub fn validated(self) -> Result<Material> {
        let colours = self
            .base_color
            .iter()
            .chain(&self.emissive)
            .all(|v| v.is_finite() && *v >= 0.0);
        let unit = [
            self.metallic,
            self.roughness,
            self.specular,
            self.alpha,
            self.occlusion_strength,
        ]
        .iter()
        .all(|v| (0.0..=1.0).contains(v));
        let slots = self
            .maps
            .iter()
            .flatten()
            .all(|m| m.uv_set < 2 && m.transform.iter().flatten().all(|v| v.is_finite()));
        if !self.normal_scale.is_finite() || !slots {
            return Err(SvoError::InvalidArgument(format!(
                "material {self:?}: the normal scale and texture transforms must be finite, UV sets 0 or 1"
            )));
        }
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
            double_sided: true,
            maps: [None; 5],
            normal_scale: 1.0,
            occlusion_strength: 1.0,
            alpha: 1.0,
            alpha_mode: AlphaMode::Opaque,
            unlit: false,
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

/// The light from beyond the scene: the sky's radiance (linear RGB, W/(m^2 sr)) in every
/// direction, `radiance` times the `map` where there is one, else uniform. It is the background,
/// and cones gather it where they leave the octree's cube without meeting a surface (so an open
/// scene is lit by its sky; a closed room is not). The default is black: no sky. `sun` is the
/// map's sun taken out of it ([`Environment::with_sun`]): a directional light with shadows that the
/// renderer adds to the scene's lights, where cones would under-sample a bright, small source.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Environment {
    pub radiance: [f32; 3],
    pub map: Option<Arc<EnvironmentMap>>,
    pub sun: Option<Light>,
}

/// How much brighter than the map's mean the brightest texel must be to be a sun.
const SUN_MIN_CONTRAST: f32 = 16.0;
/// The sun's texels lie within this many degrees of the brightest.
const SUN_RADIUS_DEG: f32 = 10.0;

/// An equirectangular sky image: row 0 looks up (+y), the last row down; column 0 looks along
/// -z, and the columns turn through +x (Mitsuba's convention), the whole turned by `rotation`
/// degrees about +y (right-handed, as Mitsuba's `rotate`).
#[derive(Clone, Debug, PartialEq)]
pub struct EnvironmentMap {
    pub width: u32,
    pub height: u32,
    /// Linear RGB, row-major from the top.
    pub texels: Vec<[f32; 3]>,
    pub rotation: f32,
}

impl Environment {
    /// A uniform sky of `color` times `intensity`: finite and not negative.
    pub fn uniform(color: [f32; 3], intensity: f32) -> Result<Environment> {
        let radiance = color.map(|c| c * intensity);
        if !color.iter().chain([&intensity]).all(|v| v.is_finite() && *v >= 0.0)
            || !radiance.iter().all(|v| v.is_finite())
        {
            return Err(SvoError::InvalidArgument(format!(
                "an environment's color and intensity must be finite and not negative, not {color:?} x {intensity}"
            )));
        }
        Ok(Environment {
            radiance,
            map: None,
            sun: None,
        })
    }

    /// The equirectangular image at `path` (Radiance `.hdr` or OpenEXR `.exr`, linear), times
    /// `color` and `intensity`, turned `rotation` degrees about +y.
    pub fn load(path: &Path, color: [f32; 3], intensity: f32, rotation: f32) -> Result<Environment> {
        let uniform = Environment::uniform(color, intensity)?;
        if !rotation.is_finite() {
            return Err(SvoError::InvalidArgument(format!(
                "an environment's rotation must be finite degrees, not {rotation}"
            )));
        }
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        if !matches!(ext.as_deref(), Some("hdr" | "exr")) {
            return Err(SvoError::InvalidArgument(format!(
                "{}: an environment map must be an equirectangular .hdr or .exr image",
                path.display()
            )));
        }
        Ok(Environment {
            map: Some(EnvironmentMap::load(path, rotation)?),
            ..uniform
        })
    }
}

impl Environment {
    /// The environment with its map's sun taken out as a directional light (`sun`). The sun is
    /// the brightest texel and the texels within `SUN_RADIUS_DEG` (10) of it brighter than the
    /// geometric mean of its radiance and the map's mean: those are clamped to that level (their
    /// hue kept) and what they lose, integrated over their solid angle, is the light's irradiance,
    /// from their mean direction weighted by it. So the sky and the sun together hold the map's
    /// light. Refused for a uniform sky and for a map whose brightest texel is less than
    /// `SUN_MIN_CONTRAST` (16) times its mean (no sun to take).
    pub fn with_sun(self) -> Result<Environment> {
        let Some(map) = &self.map else {
            return Err(SvoError::InvalidArgument(
                "a uniform sky has no sun to take: give an environment map, or leave sun off".into(),
            ));
        };
        let (sky, sun) = map.without_sun()?;
        let mut light = Light::new(LightKind::Directional, 1.0, [1.0; 3])?;
        light.rgb = std::array::from_fn(|c| sun.1[c] * self.radiance[c]);
        light.direction = (-sun.0).to_array();
        Ok(Environment {
            map: Some(sky),
            sun: Some(light.validated()?),
            ..self
        })
    }
}

/// The maps split last ([`EnvironmentMap::without_sun`]), by the map they came from (held, so
/// its address stays its own): checking an environment and rendering it split the map once.
static RECENT_SPLITS: std::sync::Mutex<Vec<(Arc<EnvironmentMap>, Sun)>> = std::sync::Mutex::new(Vec::new());
type Sun = (Arc<EnvironmentMap>, (glam::Vec3, [f32; 3]));

impl EnvironmentMap {
    /// [`EnvironmentMap::split_sun`], or as split last for the same map.
    fn without_sun(self: &Arc<Self>) -> Result<Sun> {
        let mut recent = RECENT_SPLITS.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(s) = recent.iter().find(|(m, _)| Arc::ptr_eq(m, self)) {
            return Ok(s.1.clone());
        }
        let (sky, sun) = self.split_sun()?;
        let split = (Arc::new(sky), sun);
        recent.insert(0, (self.clone(), split.clone()));
        recent.truncate(RECENT_MAP_COUNT);
        Ok(split)
    }

    /// The direction texel (x, y)'s centre looks along, the map turned as the cones read it.
    pub fn direction(&self, x: u32, y: u32) -> glam::Vec3 {
        let theta = std::f32::consts::PI * (y as f32 + 0.5) / self.height as f32;
        let u = (x as f32 + 0.5) / self.width as f32 - self.rotation / 360.0;
        let phi = std::f32::consts::TAU * u;
        glam::Vec3::new(theta.sin() * phi.sin(), theta.cos(), -theta.sin() * phi.cos())
    }

    /// Texel row y's solid angle.
    pub fn solid_angle(&self, y: u32) -> f32 {
        let theta = std::f32::consts::PI * (y as f32 + 0.5) / self.height as f32;
        std::f32::consts::TAU / self.width as f32 * std::f32::consts::PI / self.height as f32 * theta.sin()
    }

    /// The map without its sun and the sun: direction towards it and irradiance (RGB, the map's
    /// units times steradians). See [`Environment::with_sun`].
    fn split_sun(&self) -> Result<(EnvironmentMap, (glam::Vec3, [f32; 3]))> {
        let lum = |t: &[f32; 3]| 0.2126 * t[0] + 0.7152 * t[1] + 0.0722 * t[2];
        let w = self.width;
        let at = |i: usize| ((i as u32) % w, (i as u32) / w);
        let (mut power, mut peak) = (0.0f64, (0usize, 0.0f32));
        for (i, t) in self.texels.iter().enumerate() {
            let l = lum(t);
            power += (l * self.solid_angle(at(i).1)) as f64;
            if l > peak.1 {
                peak = (i, l);
            }
        }
        let mean = (power / (4.0 * std::f64::consts::PI)) as f32;
        if peak.1 <= 0.0 || peak.1 < SUN_MIN_CONTRAST * mean {
            return Err(SvoError::InvalidArgument(format!(
                "the environment map has no sun: its brightest texel is {:.1} times its mean radiance \
                 (a sun needs {SUN_MIN_CONTRAST}): leave sun off",
                if mean > 0.0 { peak.1 / mean } else { 0.0 }
            )));
        }
        let level = (peak.1 * mean).sqrt();
        let towards = {
            let (x, y) = at(peak.0);
            self.direction(x, y)
        };
        let cos_cap = SUN_RADIUS_DEG.to_radians().cos();
        let mut sky = self.clone();
        let (mut irradiance, mut weighted) = ([0.0f64; 3], glam::DVec3::ZERO);
        for (i, t) in sky.texels.iter_mut().enumerate() {
            let l = lum(t);
            if l <= level {
                continue;
            }
            let (x, y) = at(i);
            let d = self.direction(x, y);
            if d.dot(towards) < cos_cap {
                continue;
            }
            let keep = level / l;
            let dw = self.solid_angle(y) as f64;
            for c in 0..3 {
                irradiance[c] += (t[c] * (1.0 - keep)) as f64 * dw;
                t[c] *= keep;
            }
            weighted += d.as_dvec3() * ((l - level) as f64 * dw);
        }
        let direction = weighted.normalize_or(towards.as_dvec3()).as_vec3();
        Ok((sky, (direction, irradiance.map(|v| v as f32))))
    }
}

/// The maps decoded last, by file (path, size, modification time) and rotation: a program that
/// checks an environment and then renders it (Python's `svo.Environment`) decodes it once.
static RECENT_MAPS: std::sync::Mutex<Vec<(MapKey, Arc<EnvironmentMap>)>> = std::sync::Mutex::new(Vec::new());
const RECENT_MAP_COUNT: usize = 2;
type MapKey = (std::path::PathBuf, u64, Option<std::time::SystemTime>, u32);

impl EnvironmentMap {
    /// The map at `path`, decoded, or as decoded last where the file has not changed since.
    fn load(path: &Path, rotation: f32) -> Result<Arc<EnvironmentMap>> {
        let meta = std::fs::metadata(path).map_err(|e| SvoError::io(path, e))?;
        let key: MapKey = (path.to_path_buf(), meta.len(), meta.modified().ok(), rotation.to_bits());
        let mut recent = RECENT_MAPS.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(m) = recent.iter().find(|(k, _)| *k == key && k.2.is_some()) {
            return Ok(m.1.clone());
        }
        let reader = image::ImageReader::open(path).map_err(|e| SvoError::io(path, e))?;
        let not_readable =
            |e: image::ImageError| SvoError::Format(format!("{}: not a readable image: {e}", path.display()));
        let img = reader
            .with_guessed_format()
            .map_err(|e| SvoError::io(path, e))?
            .decode()
            .map_err(not_readable)?
            .into_rgb32f();
        let (width, height) = img.dimensions();
        let texels: Vec<[f32; 3]> = img.pixels().map(|p| p.0).collect();
        if width < 2 || texels.iter().flatten().any(|v| !v.is_finite() || *v < 0.0) {
            return Err(SvoError::Format(format!(
                "{}: an environment map needs at least 2x1 finite, non-negative texels",
                path.display()
            )));
        }
        let map = EnvironmentMap {
            width,
            height,
            texels,
            rotation,
        };
        let map = Arc::new(map);
        recent.insert(0, (key, map.clone()));
        recent.truncate(RECENT_MAP_COUNT);
        Ok(map)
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

/// A moving part's placement checked: finite, an affine map (last row 0 0 0 1) that keeps volume
/// (its 3x3 part invertible), so that the part can be posed again from its own vertices.
pub fn check_pose(transform: &[[f64; 4]; 4]) -> Result<&[[f64; 4]; 4]> {
    let t = check_transform(transform)?;
    let m = linear_part(t);
    let scale = m.to_cols_array().iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if t[3] != [0.0, 0.0, 0.0, 1.0] {
        return Err(SvoError::InvalidArgument(format!(
            "a part's transform must be affine (last row 0 0 0 1), not {:?}",
            t[3]
        )));
    }
    if m.determinant().abs() <= 1e-12 * scale.powi(3) {
        return Err(SvoError::InvalidArgument(format!(
            "a part's transform must be invertible; {t:?} flattens it (determinant {})",
            m.determinant()
        )));
    }
    Ok(t)
}

/// The identity placement.
pub const IDENTITY: [[f64; 4]; 4] = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

/// `positions` placed by `t` (column vectors), in double precision.
fn place(positions: &[[f32; 3]], t: &[[f64; 4]; 4]) -> Vec<[f32; 3]> {
    positions
        .iter()
        .map(|p| {
            std::array::from_fn(|r| {
                let v = t[r][0] * p[0] as f64 + t[r][1] * p[1] as f64 + t[r][2] * p[2] as f64;
                (v + t[r][3]) as f32
            })
        })
        .collect()
}

/// The linear (upper-left 3x3) part of a placement.
fn linear_part(t: &[[f64; 4]; 4]) -> glam::DMat3 {
    glam::DMat3::from_cols_array_2d(&[
        [t[0][0], t[1][0], t[2][0]],
        [t[0][1], t[1][1], t[2][1]],
        [t[0][2], t[1][2], t[2][2]],
    ])
}

/// `normals` turned by the inverse transpose of `t`'s linear part, unit length (zero stays
/// zero: flat).
fn place_normals(normals: &[[f32; 3]], t: &[[f64; 4]; 4]) -> Vec<[f32; 3]> {
    let m = linear_part(t);
    let n = m.inverse().transpose();
    normals
        .iter()
        .map(|v| {
            (n * glam::DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64))
                .normalize_or_zero()
                .as_vec3()
                .to_array()
        })
        .collect()
}

/// `tangents` turned by `t`'s linear part, unit length, their bitangent sign flipped where `t`
/// mirrors (zero stays zero: derived by the renderer).
fn place_tangents(tangents: &[[f32; 4]], t: &[[f64; 4]; 4]) -> Vec<[f32; 4]> {
    let m = linear_part(t);
    let mirror = if m.determinant() < 0.0 { -1.0 } else { 1.0 };
    tangents
        .iter()
        .map(|v| {
            let d = (m * glam::DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64)).normalize_or_zero();
            let d = d.as_vec3();
            [d.x, d.y, d.z, v[3] * mirror]
        })
        .collect()
}

/// One part of a scene as added: its name, whether it moves, its material, where its triangles
/// and vertices lie in the scene's mesh and its placement; a dynamic part keeps its own vertices
/// to be placed again.
#[derive(Clone, Debug)]
pub struct Part {
    pub name: String,
    pub dynamic: bool,
    pub material: u32,
    pub triangles: std::ops::Range<usize>,
    pub vertices: std::ops::Range<usize>,
    pub transform: [[f64; 4]; 4],
    /// A dynamic part's own mesh, before its transform.
    local: Option<Box<Mesh>>,
}

impl Part {
    /// A dynamic part's own mesh (before its transform), None for a static part.
    pub fn local_mesh(&self) -> Option<&Mesh> {
        self.local.as_deref()
    }
}

/// `mesh` placed by `t`: positions, normals and tangents.
fn placed(mesh: &Mesh, t: &[[f64; 4]; 4]) -> Mesh {
    Mesh {
        positions: place(&mesh.positions, t),
        normals: mesh.normals.as_ref().map(|n| place_normals(n, t)),
        tangents: mesh.tangents.as_ref().map(|n| place_tangents(n, t)),
        ..mesh.clone()
    }
}

/// How a call names a part: by its name or its index in [`Scene::parts`].
#[derive(Clone, Copy, Debug)]
pub enum PartKey<'a> {
    Name(&'a str),
    Index(usize),
}

/// Triangles in world space; `mesh.colors` are the vertex colours (white where a part has none),
/// which multiply the material's base colour. The parts say which triangles are whose.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    pub mesh: Mesh,
    pub tri_material: Vec<u32>,
    pub materials: Vec<Material>,
    pub lights: Vec<Light>,
    pub camera: Option<Camera>,
    /// Every camera of the file the scene came from, in its order (the first is `camera` as
    /// loaded; the viewer's C key steps through them).
    pub cameras: Vec<Camera>,
    pub parts: Vec<Part>,
    /// The sky: the background and the light from beyond the scene.
    pub environment: Environment,
    /// What loading the scene's file left out (glTF extensions it does not read).
    pub warnings: Vec<String>,
    /// The glTF animations that pose the parts, lights and camera (`Renderer::set_time`).
    pub animations: super::animation::Animations,
    /// The textures the materials' maps name.
    pub textures: Vec<Texture>,
    /// The diffuse maps baked for the voxels from base-colour and metallic maps, kept for the
    /// next build (a dynamic scene's every update).
    diffuse_maps: DiffuseMaps,
}

/// [`Scene::voxel_maps`]: the textures, and per material its voxel colours' map (with whether
/// it is a baked diffuse map) and its emission's.
#[derive(Default)]
struct VoxelMaps {
    textures: Vec<Texture>,
    albedo: Vec<Option<(TextureSlot, bool)>>,
    emission: Vec<Option<TextureSlot>>,
}

/// Baked diffuse maps ([`Image::diffuse_of`]) by their base and metallic images and factor
/// (the images held, so their addresses stay theirs).
#[derive(Clone, Default)]
struct DiffuseMaps(Arc<std::sync::Mutex<Vec<Baked>>>);

/// A baked diffuse map and what it was made of: base map, metallic image, metallic factor.
type Baked = (Option<Texture>, Arc<Image>, f32, Texture);

impl std::fmt::Debug for DiffuseMaps {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = self.0.lock().map_or(0, |m| m.len());
        write!(f, "DiffuseMaps({n})")
    }
}

impl DiffuseMaps {
    /// The diffuse map of `base` (its sampler; the metallic map's where None) darkened by
    /// `metal`'s blue times `metallic`, baked once.
    fn get(&self, base: Option<&Texture>, metal: &Texture, metallic: f32) -> Texture {
        let mut made = self.0.lock().unwrap_or_else(|p| p.into_inner());
        let same = |b: &Option<Texture>| match (b, base) {
            (Some(a), Some(b)) => Arc::ptr_eq(&a.image, &b.image) && a.sampler == b.sampler,
            (None, None) => true,
            _ => false,
        };
        if let Some(d) = made
            .iter()
            .find(|d| same(&d.0) && Arc::ptr_eq(&d.1, &metal.image) && d.2 == metallic)
        {
            return d.3.clone();
        }
        let texture = Texture {
            image: Arc::new(Image::diffuse_of(base.map(|b| &*b.image), &metal.image, metallic)),
            sampler: base.unwrap_or(metal).sampler,
        };
        made.push((base.cloned(), metal.image.clone(), metallic, texture.clone()));
        texture
    }
}

impl Scene {
    /// Appends a static part: its (world-space) mesh and its material.
    pub fn add(&mut self, mesh: &Mesh, material: Material) -> Result<()> {
        self.add_part(mesh, &IDENTITY, material, false, None).map(|_| ())
    }

    /// Appends a static part placed by `transform` (4x4, column vectors, rows as written: the last
    /// column translates), its vertices transformed in double precision.
    pub fn add_transformed(&mut self, mesh: &Mesh, transform: &[[f64; 4]; 4], material: Material) -> Result<()> {
        self.add_part(mesh, transform, material, false, None).map(|_| ())
    }

    /// Appends a part placed by `transform`; a `dynamic` part may move later
    /// ([`Scene::set_transform`]). `name` (default `part<index>`) must be new. Its index. The
    /// material's maps name [`Scene::textures`]. A mesh's own texture (as the voxelizer reads it:
    /// one texture on every vertex) is the material's base-colour map where the material has
    /// none; other mesh textures are refused. Nothing changes on an error.
    pub fn add_part(
        &mut self,
        mesh: &Mesh,
        transform: &[[f64; 4]; 4],
        mut material: Material,
        dynamic: bool,
        name: Option<&str>,
    ) -> Result<usize> {
        // Alpha is the material's (alpha_mode): a mesh's cutoffs may only say opaque.
        let opaque = mesh.alpha_cutoff.iter().flatten().all(|&c| c == -1.0);
        if mesh.textures.is_empty() && mesh.texture_of.is_none() && mesh.alpha_cutoff.is_none() {
            return self.add_part_checked(mesh, transform, material, dynamic, name);
        }
        let single = mesh.textures.len() == 1 && mesh.texture_of.iter().flatten().all(|&t| t == 0);
        if !opaque {
            return Err(SvoError::InvalidArgument(
                "a scene part's alpha is its material's: give the alpha mode as the material's alpha_mode".into(),
            ));
        }
        if mesh.textures.is_empty() && mesh.texture_of.is_none() {
            let own = Mesh {
                alpha_cutoff: None,
                ..mesh.clone()
            };
            return self.add_part_checked(&own, transform, material, dynamic, name);
        }
        if !single || material.maps[0].is_some() {
            return Err(SvoError::InvalidArgument(
                "a scene part's textures are its material's: give the mesh's texture as the material's \
                 base_color_texture"
                    .into(),
            ));
        }
        let before = self.textures.len();
        material.maps[0] = Some(TextureSlot::new(self.texture_index(&mesh.textures[0])));
        let own = Mesh {
            textures: Vec::new(),
            texture_of: None,
            alpha_cutoff: None,
            ..mesh.clone()
        };
        let added = self.add_part_checked(&own, transform, material, dynamic, name);
        if added.is_err() {
            self.textures.truncate(before);
        }
        added
    }

    fn add_part_checked(
        &mut self,
        mesh: &Mesh,
        transform: &[[f64; 4]; 4],
        material: Material,
        dynamic: bool,
        name: Option<&str>,
    ) -> Result<usize> {
        mesh.validate()?;
        let material = material.validated()?;
        if let Some(m) = material
            .maps
            .iter()
            .flatten()
            .find(|m| m.texture as usize >= self.textures.len())
        {
            return Err(SvoError::InvalidArgument(format!(
                "a material names texture {} but the scene has {}: add the texture first",
                m.texture,
                self.textures.len()
            )));
        }
        let t = match dynamic {
            true => check_pose(transform)?,
            false => check_transform(transform)?,
        };
        let index = self.parts.len();
        let name = name.map_or_else(|| format!("part{index}"), str::to_string);
        if self.parts.iter().any(|p| p.name == name) {
            return Err(SvoError::InvalidArgument(format!(
                "the scene has a part named {name:?} already: give each part its own name"
            )));
        }
        let id = self.materials.len() as u32;
        self.materials.push(material);
        let mut part = placed(mesh, t);
        part.colors.get_or_insert_with(|| vec![[255; 4]; mesh.positions.len()]);
        if self.mesh.colors.is_none() {
            self.mesh.colors = Some(Vec::new());
        }
        let (v0, t0) = (self.mesh.positions.len(), self.mesh.triangles.len());
        self.mesh.append(&part);
        self.tri_material.extend(std::iter::repeat_n(id, mesh.triangles.len()));
        self.parts.push(Part {
            name,
            dynamic,
            material: id,
            triangles: t0..self.mesh.triangles.len(),
            vertices: v0..self.mesh.positions.len(),
            transform: *t,
            local: dynamic.then(|| Box::new(mesh.clone())),
        });
        Ok(index)
    }

    /// [`Scene::add_part`] with a material whose maps name `textures` (0 is `textures[0]`): they
    /// join the scene's textures (once each: a texture the scene holds already is reused, by
    /// image identity and sampler). Nothing changes on an error.
    pub fn add_textured_part(
        &mut self,
        mesh: &Mesh,
        transform: &[[f64; 4]; 4],
        mut material: Material,
        textures: &[Texture],
        dynamic: bool,
        name: Option<&str>,
    ) -> Result<usize> {
        let before = self.textures.len();
        let index: Vec<u32> = textures.iter().map(|t| self.texture_index(t)).collect();
        for slot in material.maps.iter_mut().flatten() {
            match index.get(slot.texture as usize) {
                Some(&k) => slot.texture = k,
                None => {
                    self.textures.truncate(before);
                    return Err(SvoError::InvalidArgument(format!(
                        "a material names texture {} of {}",
                        slot.texture,
                        textures.len()
                    )));
                }
            }
        }
        let added = self.add_part(mesh, transform, material, dynamic, name);
        if added.is_err() {
            self.textures.truncate(before);
        }
        added
    }

    /// The index of `t` among the scene's textures, added where it is new.
    fn texture_index(&mut self, t: &Texture) -> u32 {
        let same = |s: &Texture| Arc::ptr_eq(&s.image, &t.image) && s.sampler == t.sampler;
        match self.textures.iter().position(same) {
            Some(k) => k as u32,
            None => {
                self.textures.push(t.clone());
                self.textures.len() as u32 - 1
            }
        }
    }

    /// The index of the part `key` names.
    pub fn part_index(&self, key: PartKey<'_>) -> Result<usize> {
        let found = match key {
            PartKey::Name(n) => self.parts.iter().position(|p| p.name == n),
            PartKey::Index(i) => (i < self.parts.len()).then_some(i),
        };
        found.ok_or_else(|| {
            let names: Vec<&str> = self.parts.iter().map(|p| p.name.as_str()).collect();
            SvoError::InvalidArgument(format!(
                "no part {key:?} in the scene; its parts are {names:?} (indices 0 to {})",
                self.parts.len() as i64 - 1
            ))
        })
    }

    /// Places the dynamic part `index` by `transform` (as [`Scene::add_part`] did).
    pub fn set_transform(&mut self, index: usize, transform: &[[f64; 4]; 4]) -> Result<()> {
        let part = self.dynamic_part(index, "move")?;
        let t = *check_pose(transform)?;
        let moved = placed(part.local.as_deref().expect("dynamic parts keep their mesh"), &t);
        let range = part.vertices.clone();
        if let (Some(all), Some(n)) = (&mut self.mesh.normals, &moved.normals) {
            all[range.clone()].copy_from_slice(n);
        }
        if let (Some(all), Some(n)) = (&mut self.mesh.tangents, &moved.tangents) {
            all[range.clone()].copy_from_slice(n);
        }
        self.mesh.positions[range].copy_from_slice(&moved.positions);
        self.parts[index].transform = t;
        Ok(())
    }

    /// Removes the dynamic part `index` (its triangles and vertices; later parts keep their
    /// names and move down one index).
    pub fn remove_part(&mut self, index: usize) -> Result<Part> {
        self.dynamic_part(index, "be removed")?;
        let part = self.parts.remove(index);
        let (nv, nt) = (part.vertices.len(), part.triangles.len());
        self.mesh.positions.drain(part.vertices.clone());
        self.mesh.drain_attributes(part.vertices.clone());
        self.mesh.triangles.drain(part.triangles.clone());
        self.tri_material.drain(part.triangles.clone());
        for tri in &mut self.mesh.triangles[part.triangles.start..] {
            *tri = tri.map(|v| v - nv as u32);
        }
        for p in &mut self.parts[index..] {
            p.vertices = p.vertices.start - nv..p.vertices.end - nv;
            p.triangles = p.triangles.start - nt..p.triangles.end - nt;
        }
        Ok(part)
    }

    /// Part `index`, refused where it is static (it cannot `what`).
    fn dynamic_part(&self, index: usize, what: &str) -> Result<&Part> {
        let part = self
            .parts
            .get(index)
            .ok_or_else(|| SvoError::InvalidArgument(format!("no part {index}")))?;
        match part.dynamic {
            true => Ok(part),
            false => Err(SvoError::InvalidArgument(format!(
                "part {:?} is static, so it cannot {what}: add it with dynamic=True",
                part.name
            ))),
        }
    }

    /// Whether any part may move.
    pub fn has_dynamic_parts(&self) -> bool {
        self.parts.iter().any(|p| p.dynamic)
    }

    /// World-space boxes (min, max) of the dynamic parts' triangles as placed now, one a part.
    pub fn dynamic_bounds(&self) -> Vec<([f32; 3], [f32; 3])> {
        self.parts
            .iter()
            .filter(|p| p.dynamic && !p.triangles.is_empty())
            .map(|p| self.mesh.bounds_of(p.triangles.clone()))
            .collect()
    }

    /// The parts in world space with their materials (vertex colours white where a part had none).
    pub fn part_meshes(&self) -> Vec<(Mesh, Material)> {
        self.parts
            .iter()
            .map(|p| {
                (
                    self.submesh(&self.mesh, |q| std::ptr::eq(q, p)),
                    self.materials[p.material as usize],
                )
            })
            .collect()
    }

    /// The triangles of the parts `keep` selects, from `mesh` (the scene's, or one with the same
    /// vertices and triangles such as [`Scene::albedo_mesh`]), with only the vertices they use.
    fn submesh(&self, mesh: &Mesh, keep: impl Fn(&Part) -> bool) -> Mesh {
        let mut out = mesh.empty_like();
        for p in self.parts.iter().filter(|p| keep(p)) {
            let base = (out.positions.len() - p.vertices.start) as i64;
            out.positions.extend_from_slice(&mesh.positions[p.vertices.clone()]);
            mesh.copy_attributes(p.vertices.clone(), &mut out);
            let shift = |v: u32| (v as i64 + base) as u32;
            out.triangles
                .extend(mesh.triangles[p.triangles.clone()].iter().map(|t| t.map(shift)));
        }
        out
    }

    /// [`Scene::albedo_mesh`] of the static parts, or of the dynamic ones (only their vertices
    /// are coloured: an update of a small part does not recolour the whole scene).
    pub fn albedo_mesh_of(&self, dynamic: bool) -> Mesh {
        let keep = |p: &Part| p.dynamic == dynamic;
        let mut mesh = self.submesh(&self.mesh, keep);
        let vertices: Vec<(usize, Option<u32>)> = self
            .parts
            .iter()
            .filter(|p| keep(p))
            .flat_map(|p| p.vertices.clone().map(move |v| (v, Some(p.material))))
            .collect();
        self.colour_for_voxels(&mut mesh, &vertices);
        mesh
    }

    /// The maps the voxelizer reads, one list for the albedo and the emission meshes (so they
    /// share an atlas), and where each material's voxel colours and emission read it.
    fn voxel_maps(&self) -> VoxelMaps {
        let mut maps = VoxelMaps::default();
        let mut add = |t: Texture| match maps
            .textures
            .iter()
            .position(|s| Arc::ptr_eq(&s.image, &t.image) && s.sampler == t.sampler)
        {
            Some(k) => k as u32,
            None => {
                maps.textures.push(t);
                maps.textures.len() as u32 - 1
            }
        };
        let mut albedo = Vec::new();
        let mut emission = Vec::new();
        for m in &self.materials {
            let [base, metal] = [0, 1].map(|k| m.maps[k].filter(|_| !m.unlit));
            let shared_uvs = |b: &TextureSlot, mr: &TextureSlot| b.uv_set == mr.uv_set && b.transform == mr.transform;
            let slot = match (base, metal) {
                // Metal darkens the diffuse albedo texel by texel, where both maps read the same UVs.
                (b, Some(mr)) if m.metallic > 0.0 && b.is_none_or(|b| shared_uvs(&b, &mr)) => {
                    let b = b.map(|b| &self.textures[b.texture as usize]);
                    let texture = self
                        .diffuse_maps
                        .get(b, &self.textures[mr.texture as usize], m.metallic);
                    let at = base.unwrap_or(mr);
                    Some((
                        TextureSlot {
                            texture: add(texture),
                            ..at
                        },
                        true,
                    ))
                }
                (Some(b), _) => Some((
                    TextureSlot {
                        texture: add(self.textures[b.texture as usize].clone()),
                        ..b
                    },
                    false,
                )),
                _ => None,
            };
            albedo.push(slot);
            let glow = if m.unlit { m.maps[0] } else { m.maps[4] };
            emission.push(glow.map(|g| TextureSlot {
                texture: add(self.textures[g.texture as usize].clone()),
                ..g
            }));
        }
        maps.albedo = albedo;
        maps.emission = emission;
        maps
    }

    /// Gives `mesh` (whose vertex i is the scene's `vertices[i].0`, of material `vertices[i].1`,
    /// the default where None) what the voxelizer reads: the diffuse albedo per vertex and the map
    /// it samples per voxel fragment (the base-colour map, or the diffuse map the metallic map
    /// darkens), its UVs mapped into the texture, its alpha cutoff.
    fn colour_for_voxels(&self, mesh: &mut Mesh, vertices: &[(usize, Option<u32>)]) {
        let maps = self.voxel_maps();
        let default = Material::default();
        let material = |k: Option<u32>| k.map_or(&default, |k| &self.materials[k as usize]);
        let slot = |k: Option<u32>| k.and_then(|k| maps.albedo[k as usize]);
        mesh.colors = Some(
            vertices
                .iter()
                .map(|&(v, k)| self.vertex_albedo(v, material(k), slot(k).is_some_and(|s| s.1)))
                .collect(),
        );
        mesh.tangents = None;
        mesh.normals = None;
        if !vertices
            .iter()
            .any(|&(_, k)| slot(k).is_some() || matches!(material(k).alpha_mode, AlphaMode::Mask(_)))
        {
            mesh.uvs = [None, None];
            return;
        }
        let slots: Vec<Option<TextureSlot>> = vertices.iter().map(|&(_, k)| slot(k).map(|s| s.0)).collect();
        self.map_for_voxels(mesh, vertices.iter().map(|v| v.0).zip(slots), maps.textures);
        mesh.alpha_cutoff = Some(
            vertices
                .iter()
                .map(|&(_, k)| match material(k).alpha_mode {
                    AlphaMode::Mask(c) => c.clamp(1e-6, 1.0),
                    AlphaMode::Blend => 0.0,
                    AlphaMode::Opaque => -1.0,
                })
                .collect(),
        );
    }

    /// Gives `mesh` the map its vertices read, vertex i the scene's `vertex` through `slot`: its
    /// UVs mapped into the texture, the texture.
    fn map_for_voxels(
        &self,
        mesh: &mut Mesh,
        slots: impl Iterator<Item = (usize, Option<TextureSlot>)>,
        textures: Vec<Texture>,
    ) {
        let uv_of = |v: usize, set: u32| {
            self.mesh.uvs[set as usize]
                .as_ref()
                .and_then(|u| u.get(v))
                .copied()
                .unwrap_or([0.0; 2])
        };
        let (uvs, of): (Vec<[f32; 2]>, Vec<u32>) = slots
            .map(|(v, s)| match s {
                Some(s) => (s.map(uv_of(v, s.uv_set)), s.texture),
                None => ([0.0; 2], crate::mesh::NO_TEXTURE),
            })
            .unzip();
        mesh.uvs = [Some(uvs), None];
        mesh.texture_of = Some(of);
        mesh.textures = textures;
    }

    /// A map of material `m` at vertex `v` of the scene's mesh (the nearest texel at its UV; linear
    /// RGBA, white where the material has no such map).
    fn map_at(&self, m: &Material, slot: usize, v: usize) -> glam::Vec4 {
        let Some(map) = m.maps[slot] else {
            return glam::Vec4::ONE;
        };
        let uv = self.mesh.uvs[map.uv_set as usize]
            .as_ref()
            .and_then(|u| u.get(v))
            .map_or([0.0; 2], |&uv| map.map(uv));
        let tex = self.textures[map.texture as usize].image.view();
        match crate::mesh::SRGB_SLOTS[slot] {
            true => tex.sample(uv),
            false => tex.sample_data(uv),
        }
    }

    /// Vertex `v`'s colour (linear RGBA8) times its material's diffuse albedo, base colour x
    /// (1 - metallic), with the metallic map at its UV unless `metal_mapped` (the voxelizer then
    /// reads it per fragment, in the diffuse map, as it does the base-colour map); alpha times the
    /// material's (BLEND's coverage of the voxels, MASK's test), 1 where the material is opaque;
    /// black for an unlit material (it glows instead: [`Scene::emission_mesh`]).
    fn vertex_albedo(&self, v: usize, m: &Material, metal_mapped: bool) -> [u8; 4] {
        let src = self.mesh.colors.as_ref().map_or([255; 4], |c| c[v]);
        let diffuse = match metal_mapped {
            true => 1.0,
            false => 1.0 - (m.metallic * self.map_at(m, 1, v).z).clamp(0.0, 1.0),
        };
        let lit = if m.unlit { 0.0 } else { 1.0 };
        let mut c = src;
        for a in 0..3 {
            c[a] = (src[a] as f32 * m.base_color[a].min(1.0) * diffuse * lit).round() as u8;
        }
        c[3] = match m.alpha_mode {
            AlphaMode::Opaque => 255,
            _ => (src[3] as f32 * m.alpha).round() as u8,
        };
        c
    }

    /// Vertex `v`'s emitted radiance, without its map (the voxelizer multiplies that in per
    /// fragment): the emissive factor, or an unlit material's colour.
    fn vertex_emission(&self, v: usize, m: &Material) -> [f32; 3] {
        if m.unlit {
            let src = self.mesh.colors.as_ref().map_or([255; 4], |c| c[v]);
            return [0, 1, 2].map(|a| m.base_color[a] * src[a] as f32 / 255.0);
        }
        m.emissive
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
        let mut vertices: Vec<(usize, Option<u32>)> = (0..self.mesh.positions.len()).map(|v| (v, None)).collect();
        for (t, tri) in self.mesh.triangles.iter().enumerate() {
            for &v in tri {
                vertices[v as usize].1 = Some(self.tri_material[t]);
            }
        }
        self.colour_for_voxels(&mut mesh, &vertices);
        mesh
    }

    /// The emissive triangles (and unlit ones) with their emission as vertex colours, as a
    /// fraction of the returned scale (the largest emission), and the emissive map (an unlit
    /// material's base-colour map) the voxelizer multiplies in per fragment; None when nothing
    /// glows.
    pub fn emission_mesh(&self) -> Option<(Mesh, f32)> {
        if !self.materials.iter().any(Material::glows) {
            return None;
        }
        let maps = self.voxel_maps();
        let mut tris = Vec::new();
        for (t, tri) in self.mesh.triangles.iter().enumerate() {
            let k = self.tri_material[t];
            let m = &self.materials[k as usize];
            if m.glows() {
                tris.push((*tri, tri.map(|v| self.vertex_emission(v as usize, m)), k));
            }
        }
        let scale = tris.iter().flat_map(|t| t.1).flatten().fold(0.0f32, f32::max);
        if scale <= 0.0 {
            return None;
        }
        let mut mesh = Mesh::default();
        let mut colors = Vec::new();
        let mut slots = Vec::new();
        for (tri, e, k) in tris {
            let base = mesh.positions.len() as u32;
            mesh.positions
                .extend(tri.iter().map(|&v| self.mesh.positions[v as usize]));
            mesh.triangles.push([base, base + 1, base + 2]);
            colors.extend(e.map(|c| {
                let q = c.map(|v| (v / scale * 255.0).round() as u8);
                [q[0], q[1], q[2], 255]
            }));
            slots.extend(tri.map(|v| (v as usize, maps.emission[k as usize])));
        }
        mesh.colors = Some(colors);
        if slots.iter().any(|s| s.1.is_some()) {
            let n = slots.len();
            self.map_for_voxels(&mut mesh, slots.into_iter(), maps.textures);
            mesh.alpha_cutoff = Some(vec![-1.0; n]); // an emissive map's alpha is not coverage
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

    #[test]
    fn the_sun_taken_out_keeps_the_maps_light() {
        let (w, h) = (64u32, 32u32);
        let mut texels = vec![[0.4f32, 0.5, 0.7]; (w * h) as usize];
        let (sx, sy) = (40u32, 9u32);
        texels[(sy * w + sx) as usize] = [3000.0, 2500.0, 2000.0];
        texels[(sy * w + sx + 1) as usize] = [1000.0, 800.0, 700.0];
        for rotation in [0.0f32, 90.0] {
            let map = EnvironmentMap {
                width: w,
                height: h,
                texels: texels.clone(),
                rotation,
            };
            let radiance = [2.0, 1.0, 0.5];
            let env = Environment {
                radiance,
                map: Some(Arc::new(map.clone())),
                sun: None,
            };
            let lit = env.with_sun().unwrap();
            let sky = lit.map.as_deref().unwrap();
            let sun = lit.sun.unwrap();
            // Sky and sun hold the map's light, channel by channel.
            let total = |m: &EnvironmentMap, c: usize| -> f64 {
                m.texels
                    .iter()
                    .enumerate()
                    .map(|(i, t)| (t[c] * m.solid_angle(i as u32 / w)) as f64)
                    .sum()
            };
            for (c, &r) in radiance.iter().enumerate() {
                let sum = total(sky, c) * r as f64 + sun.rgb[c] as f64;
                let want = total(&map, c) * r as f64;
                assert!((sum / want - 1.0).abs() < 1e-4, "channel {c}: {sum} against {want}");
            }
            // From between the two bright texels (weighted to the brighter), turned with the map.
            let d = -glam::Vec3::from(sun.direction);
            let (a, b) = (map.direction(sx, sy), map.direction(sx + 1, sy));
            assert!(d.dot(a) > d.dot(b) && d.dot(a) > (a.dot(b) + 1.0) / 2.0, "{d} {a} {b}");
            assert!(d.dot((3.0 * a + b).normalize()) > 0.9999);
            // The map turned right-handed about +y turns its texels' directions so.
            let unturned = EnvironmentMap {
                rotation: 0.0,
                ..map.clone()
            }
            .direction(sx, sy);
            assert!((a - glam::Quat::from_rotation_y(rotation.to_radians()) * unturned).length() < 1e-5);
            assert!(sky.texels.iter().all(|t| t.iter().all(|v| *v < 100.0)));
        }
        // The same map split again: the split kept.
        let map = Arc::new(EnvironmentMap {
            width: w,
            height: h,
            texels: texels.clone(),
            rotation: 0.0,
        });
        let env = Environment {
            radiance: [1.0; 3],
            map: Some(map),
            sun: None,
        };
        let (a, b) = (env.clone().with_sun().unwrap(), env.with_sun().unwrap());
        assert!(Arc::ptr_eq(a.map.as_ref().unwrap(), b.map.as_ref().unwrap()));
        // No sun in a uniform sky or a map without contrast.
        let flat = EnvironmentMap {
            width: w,
            height: h,
            texels: vec![[1.0; 3]; (w * h) as usize],
            rotation: 0.0,
        };
        assert!(Environment::uniform([1.0; 3], 1.0).unwrap().with_sun().is_err());
        let overcast = Environment {
            radiance: [1.0; 3],
            map: Some(Arc::new(flat)),
            sun: None,
        };
        assert!(overcast.with_sun().is_err());
    }

    #[test]
    fn an_unchanged_map_is_decoded_once() {
        let dir = std::env::temp_dir().join(format!("svo-env-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("sky.exr");
        let write = |w: u32, v: f32| {
            image::Rgb32FImage::from_pixel(w, 2, image::Rgb([v, v, v]))
                .save(&path)
                .unwrap()
        };
        write(4, 0.5);
        let a = Environment::load(&path, [1.0; 3], 1.0, 0.0).unwrap().map.unwrap();
        let b = Environment::load(&path, [1.0; 3], 2.0, 0.0).unwrap().map.unwrap();
        assert!(Arc::ptr_eq(&a, &b));
        let turned = Environment::load(&path, [1.0; 3], 1.0, 90.0).unwrap().map.unwrap();
        assert_eq!((turned.rotation, turned.texels.clone()), (90.0, a.texels.clone()));
        write(8, 0.25); // another size: decoded again
        let c = Environment::load(&path, [1.0; 3], 1.0, 0.0).unwrap().map.unwrap();
        assert_eq!((c.width, c.texels[0]), (8, [0.25; 3]));
        std::fs::remove_dir_all(&dir).unwrap();
    }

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
        let parts = scene.part_meshes();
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

    fn moved(x: f64) -> [[f64; 4]; 4] {
        let mut t = IDENTITY;
        t[0][3] = x;
        t[1][0] = 0.5; // a shear: placement is a general affine map
        t
    }

    #[test]
    fn dynamic_parts_move_and_go_as_if_added_there() {
        let mut scene = Scene::default();
        scene.add(&triangle(0.0), Material::default()).unwrap();
        scene
            .add_part(&triangle(1.0), &moved(1.0), Material::default(), true, Some("ball"))
            .unwrap();
        scene.add(&triangle(2.0), Material::default()).unwrap();
        let i = scene.part_index(PartKey::Name("ball")).unwrap();
        assert_eq!(i, 1);
        scene.set_transform(i, &moved(-3.0)).unwrap();
        // The same as a scene built with the part there to begin with.
        let mut there = Scene::default();
        there.add(&triangle(0.0), Material::default()).unwrap();
        there
            .add_transformed(&triangle(1.0), &moved(-3.0), Material::default())
            .unwrap();
        there.add(&triangle(2.0), Material::default()).unwrap();
        assert_eq!(scene.mesh.positions, there.mesh.positions);
        assert_eq!(scene.mesh.triangles, there.mesh.triangles);
        assert_eq!(scene.albedo_mesh_of(true).positions, there.part_meshes()[1].0.positions);
        assert_eq!(scene.albedo_mesh_of(false).triangles.len(), 2);
        // Removed: the scene of the others, their names and indices shifted down.
        scene.remove_part(i).unwrap();
        let mut without = Scene::default();
        without.add(&triangle(0.0), Material::default()).unwrap();
        without.add(&triangle(2.0), Material::default()).unwrap();
        assert_eq!(scene.mesh.positions, without.mesh.positions);
        assert_eq!(scene.mesh.triangles, without.mesh.triangles);
        assert_eq!(scene.tri_material.len(), 2);
        assert_eq!(scene.parts[1].name, "part2");
        assert_eq!(scene.parts[1].triangles, 1..2);
        assert!(!scene.has_dynamic_parts());
    }

    #[test]
    fn bad_moves_are_refused_and_change_nothing() {
        let mut scene = Scene::default();
        scene.add(&triangle(0.0), Material::default()).unwrap();
        scene
            .add_part(&triangle(1.0), &IDENTITY, Material::default(), true, Some("ball"))
            .unwrap();
        let before = scene.mesh.positions.clone();
        let mut flat = IDENTITY;
        flat[2][2] = 0.0;
        let mut projective = IDENTITY;
        projective[3][0] = 1.0;
        let mut nan = IDENTITY;
        nan[0][3] = f64::NAN;
        for t in [flat, projective, nan] {
            assert!(
                matches!(scene.set_transform(1, &t), Err(SvoError::InvalidArgument(_))),
                "{t:?}"
            );
        }
        let static_move = scene.set_transform(0, &moved(1.0)).unwrap_err().to_string();
        assert!(static_move.contains("dynamic=True"), "{static_move}");
        assert!(scene.remove_part(0).is_err());
        assert!(scene.part_index(PartKey::Name("nope")).is_err());
        assert!(scene.part_index(PartKey::Index(2)).is_err());
        let twice = scene.add_part(&triangle(3.0), &IDENTITY, Material::default(), true, Some("ball"));
        assert!(twice.is_err());
        assert_eq!(scene.mesh.positions, before);
        assert_eq!((scene.parts.len(), scene.materials.len()), (2, 2));
    }

    #[test]
    fn intensity_and_colour_split_the_light_back() {
        let l = Light::new(LightKind::Point, 4.0, [0.5, 1.0, 0.25]).unwrap();
        assert_eq!(l.rgb, [2.0, 4.0, 1.0]);
        assert_eq!(l.intensity_and_color(), (4.0, [0.5, 1.0, 0.25]));
    }
}
