//! Voxel cone tracing (Crassin et al. 2011) over the sparse voxel octree: per light change, the
//! light pass (shadow maps, direct light injected into the leaves as radiance) and the filtering
//! pass (radiance MIP-mapped up the tree into rgba16float bricks of the albedo bricks' layout);
//! per frame, the camera pass (G-buffer, direct light with shadows, cones for ambient occlusion,
//! indirect diffuse and indirect specular light). Output is linear radiance.

pub mod cone_set;
mod frame;
mod geometry;
mod light;
mod load;
mod projection;
mod scene;
mod shadow;

pub use frame::{Frame, OUTPUTS};
pub use load::load_scene;
pub use scene::{check_transform, Light, LightKind, Material, Scene};

use crate::build::{Builder, OctreeOptions, Voxelizer};
use crate::camera::Camera;
use crate::error::{Result, SvoError};
use crate::octree::Octree;
use crate::voxelize::Mode;
use std::sync::Arc;

/// The renderer's structs that mirror WGSL ones.
#[cfg(test)]
pub(crate) fn mirrors() -> Vec<crate::shaders::Mirror> {
    [
        frame::mirrors(),
        geometry::mirrors(),
        light::mirrors(),
        cone_set::mirrors(),
    ]
    .into_iter()
    .flatten()
    .collect()
}

/// The renderer's constants that its shaders declare too: the cone layouts, the pools'
/// filter codes.
#[cfg(test)]
pub(crate) fn constants() -> Vec<crate::shaders::SharedConstant> {
    use crate::shaders::{LIGHT_INJECT, RADIANCE_MIPMAP, RENDER_SHADE};
    let mut v: Vec<crate::shaders::SharedConstant> = vec![
        ("LAYOUTS", &RENDER_SHADE, cone_set::LAYOUTS as f64),
        ("MAX_DIFFUSE_CONES", &RENDER_SHADE, cone_set::MAX_DIFFUSE_CONES as f64),
        (
            "ISOTROPIC",
            &RADIANCE_MIPMAP,
            RadianceFilter::Isotropic.pools()[0] as f64,
        ),
        ("LOBE", &RADIANCE_MIPMAP, RadianceFilter::Lobe.pools()[0] as f64),
        ("NODE_PAGES", &LIGHT_INJECT, crate::octree::NODE_PAGES as f64),
    ];
    for (name, filter) in [
        ("FILTER_ISOTROPIC", RadianceFilter::Isotropic),
        ("FILTER_AXES", RadianceFilter::Axes),
        ("FILTER_LOBE", RadianceFilter::Lobe),
    ] {
        v.push((name, &RENDER_SHADE, filter.fetch_constants()[0].1));
    }
    v
}

/// The renderer's settings. Distances are in world units unless named otherwise.
#[derive(Clone, Debug)]
pub struct RenderOptions {
    /// Octree levels: 2^levels voxels a side over the scene's bounding cube.
    pub levels: u32,
    /// Shadow map texels a side (per cube face).
    pub shadow_size: u32,
    /// Diffuse cones: one along the normal and the rest on rings around it (1 to 32; see
    /// [`cone_set::diffuse_cones`]).
    pub diffuse_cones: u32,
    /// Half-angle of each diffuse cone, degrees (None: [`cone_set::default_aperture`], 30 for 6
    /// cones, 18 for 16).
    pub diffuse_aperture: Option<f32>,
    /// Cone step as a fraction of the cone's diameter at that distance.
    pub step: f32,
    /// Added to log2(cone diameter / finest voxel) to choose the level a sample reads: a sample's
    /// filter (brick texels average 2x2x2 voxels, then trilinear) spans about two voxels of its
    /// level, so the level one finer than the cone's width matches it and keeps the surface a cone
    /// leaves out of its samples.
    pub lod_bias: f32,
    /// Longest cone, world units (None: the octree cube's diagonal, i.e. until it leaves the cube).
    pub max_distance: Option<f32>,
    /// Cones start this many finest voxels off the surface, against self-occlusion.
    pub offset: f32,
    /// Ambient occlusion counts what the diffuse cones meet within this distance, weighted by
    /// 1 - distance / ao_distance (None: a quarter of the bounding cube edge).
    pub ao_distance: Option<f32>,
    /// Trace the specular cone.
    pub specular: bool,
    /// The diffuse cones, and the specular cone of rough (>= 0.3) surfaces, run on one pixel in
    /// `indirect_step` x `indirect_step` (1 to 8) and are upsampled with joint-bilateral weights
    /// (normal, plane distance) under a tent two samples wide, which averages the interleaved
    /// cone layouts (at step 1 too); None: [`RenderOptions::indirect_step_for`] the frame's size.
    pub indirect_step: Option<u32>,
    /// Light bounces: 1 (direct light and what the cones gather of it) or 2 (the light pass
    /// also gathers, for every leaf, what the cones see of the first bounce: the paper's two
    /// bounces; costs the leaves' cones at each light change).
    pub bounces: u32,
    /// How the filtering pass pre-integrates radiance for the cones.
    pub filter: RadianceFilter,
}

/// How radiance is pre-integrated into the octree for cones (`shaders/common/radiance_values.wgsl`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RadianceFilter {
    /// One pool: a voxel looks the same from every direction, so a cone leaving a surface also
    /// meets that surface in the coarse voxels around its start (self-occlusion and -lighting).
    Isotropic,
    /// Six directional pools (+x, -x, +y, -y, +z, -z) blended by the cone direction (Crassin et
    /// al.'s anisotropic pre-integration): a surface is seen by its projected area from the front,
    /// not at all edge on or from behind. Six times the isotropic memory and filtering work.
    Axes,
    /// A linear lobe per voxel (four pools): density a + b.d along direction d, which for a
    /// surface is largest face on, still a quarter of that edge on (a wide cone whose axis grazes a
    /// surface sees it) and zero from well behind, so a cone leaving a surface does not meet it.
    /// Four times the isotropic memory and work.
    Lobe,
}

impl RadianceFilter {
    /// Every filter by its name.
    pub const NAMES: [(&'static str, RadianceFilter); 3] = [
        ("lobe", RadianceFilter::Lobe),
        ("axes", RadianceFilter::Axes),
        ("isotropic", RadianceFilter::Isotropic),
    ];

    /// The filter named `name` (see [`RadianceFilter::NAMES`]).
    pub fn from_name(name: &str) -> Result<RadianceFilter> {
        Self::NAMES
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, f)| *f)
            .ok_or_else(|| {
                let names: Vec<_> = Self::NAMES.iter().map(|(n, _)| *n).collect();
                SvoError::InvalidArgument(format!(
                    "radiance_filter must be one of {}, not {name:?}",
                    names.join(", ")
                ))
            })
    }

    /// The pools `common/radiance_values.wgsl` fills (its `value_filter` codes).
    pub(crate) fn pools(self) -> &'static [u32] {
        match self {
            RadianceFilter::Isotropic => &[6],
            RadianceFilter::Axes => &[0, 1, 2, 3, 4, 5],
            RadianceFilter::Lobe => &[7, 8, 9, 10],
        }
    }

    /// How `common/radiance_fetch.wgsl` reads the pools: its `CONE_FILTER` (a `FILTER_*` code),
    /// for the pipelines of the stages that trace cones.
    pub(crate) fn fetch_constants(self) -> [(&'static str, f64); 1] {
        let code = match self {
            RadianceFilter::Isotropic => 0.0,
            RadianceFilter::Axes => 1.0,
            RadianceFilter::Lobe => 2.0,
        };
        [("CONE_FILTER", code)]
    }
}

impl Default for RenderOptions {
    fn default() -> RenderOptions {
        RenderOptions {
            levels: 8,
            shadow_size: 1024,
            diffuse_cones: 12,
            diffuse_aperture: None,
            step: 0.7,
            lod_bias: -1.0,
            max_distance: None,
            offset: 2.0,
            ao_distance: None,
            specular: true,
            indirect_step: None,
            bounces: 1,
            filter: RadianceFilter::Lobe,
        }
    }
}

/// The indirect samples an automatic `indirect_step` puts across the frame's shorter side.
pub const INDIRECT_SAMPLES_ACROSS: u32 = 64;

impl RenderOptions {
    /// The indirect step for a `width` x `height` frame: as set, or about
    /// [`INDIRECT_SAMPLES_ACROSS`] samples across the shorter side (1 to 8 pixels apart: 2 at
    /// 128x128, 8 from 512x512), as indirect diffuse light varies over the scene, not the pixels.
    pub fn indirect_step_for(&self, width: u32, height: u32) -> u32 {
        self.indirect_step.unwrap_or_else(|| {
            let across = width.min(height) as f32 / INDIRECT_SAMPLES_ACROSS as f32;
            (across.round() as u32).clamp(1, 8)
        })
    }

    fn validate(&self) -> Result<()> {
        let bad = |what: &str| Err(SvoError::InvalidArgument(what.to_string()));
        if !(64..=8192).contains(&self.shadow_size) {
            return bad("shadow_size must be between 64 and 8192 texels");
        }
        if !(1..=cone_set::MAX_DIFFUSE_CONES as u32).contains(&self.diffuse_cones) {
            return bad("diffuse_cones must be between 1 and 32");
        }
        if let Some(a) = self.diffuse_aperture {
            if !(a > 1.0 && a < 89.0) {
                return bad("diffuse_aperture must be between 1 and 89 degrees");
            }
        }
        if !(self.step >= 0.05 && self.step <= 4.0) {
            return bad("step must be between 0.05 and 4 cone diameters");
        }
        if ![1, 2].contains(&self.bounces) {
            return bad("bounces must be 1 or 2");
        }
        if self.indirect_step.is_some_and(|s| !(1..=8).contains(&s)) {
            return bad("indirect_step must be between 1 and 8 pixels (or None: from the frame's size)");
        }
        if !(-4.0..=2.0).contains(&self.lod_bias) {
            return bad("lod_bias must be between -4 and 2");
        }
        if !(self.offset.is_finite() && self.offset >= 0.0 && self.offset <= 16.0) {
            return bad("offset must be between 0 and 16 voxels");
        }
        for d in [self.max_distance, self.ao_distance].into_iter().flatten() {
            if !(d.is_finite() && d > 0.0) {
                return bad("max_distance and ao_distance must be positive");
            }
        }
        Ok(())
    }
}

/// A scene's octree kept on the GPU with its lights' radiance, rendering many frames.
pub struct Renderer {
    vox: Arc<Voxelizer>,
    scene: Scene,
    opts: RenderOptions,
    octree: Octree,
    geometry: geometry::Geometry,
    light: light::LightPass,
    camera: frame::CameraPass,
    /// GPU milliseconds of the last light pass and the last frame, by pass.
    light_timings: Vec<(String, f64)>,
    frame_timings: Vec<(String, f64)>,
}

impl Renderer {
    /// Voxelizes `scene` into an octree (conservative), renders its shadow maps and injects and
    /// filters its direct light. `progress(stage, fraction)` reports the build.
    pub fn new(
        builder: &Builder,
        scene: Scene,
        opts: RenderOptions,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<Renderer> {
        opts.validate()?;
        scene.validate()?;
        let octree = builder.build(
            &scene.albedo_mesh(),
            &OctreeOptions {
                levels: opts.levels,
                mode: Mode::Conservative,
                origin: None,
                size: None,
                keep_leaves: true,
            },
            progress,
        )?;
        let vox = builder.voxelizer().clone();
        let ctx = vox.context().clone();
        let geometry = geometry::Geometry::new(&ctx, &scene)?;
        let light = light::LightPass::new(&vox, &octree, &scene, &opts)?;
        let camera = frame::CameraPass::new(&ctx, &octree, &opts);
        let mut r = Renderer {
            vox,
            scene,
            opts,
            octree,
            geometry,
            light,
            camera,
            light_timings: Vec::new(),
            frame_timings: Vec::new(),
        };
        r.relight()?;
        Ok(r)
    }

    pub fn octree(&self) -> &Octree {
        &self.octree
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    pub fn options(&self) -> &RenderOptions {
        &self.opts
    }

    /// Replaces the lights and re-runs the light and filtering passes; the octree is kept.
    pub fn set_lights(&mut self, lights: Vec<Light>) -> Result<()> {
        let lights = lights.into_iter().map(Light::validated).collect::<Result<Vec<_>>>()?;
        let old = std::mem::replace(&mut self.scene.lights, lights);
        if let Err(e) = self.light.set_lights(self.vox.context(), &self.scene, &self.opts) {
            self.scene.lights = old;
            return Err(e);
        }
        self.relight()
    }

    fn relight(&mut self) -> Result<()> {
        self.light_timings = self.light.run(&self.vox, &self.octree, &self.scene, &self.geometry)?;
        Ok(())
    }

    /// Renders a `width` x `height` frame from `camera` (default: the scene's, else a framing one).
    pub fn render(&mut self, width: u32, height: u32, camera: Option<&Camera>) -> Result<Frame> {
        let cam = match camera.or(self.scene.camera.as_ref()) {
            Some(c) => *c,
            None => self.octree.framing_camera()?,
        };
        let on_gpu = frame::SceneOnGpu {
            octree: &self.octree,
            scene: &self.scene,
            geo: &self.geometry,
            light: &self.light,
            opts: &self.opts,
        };
        let (frame, timings) = self.camera.render(self.vox.context(), &on_gpu, width, height, &cam)?;
        self.frame_timings = timings;
        Ok(frame)
    }

    /// GPU milliseconds by pass: the last light pass (`shadow`, `inject`, `filter`, `bounce`) and the last
    /// frame (`gbuffer`, `diffuse`, `shade`), then `light_total` and `frame_total`.
    pub fn timings(&self) -> Vec<(String, f64)> {
        let sum = |t: &[(String, f64)]| t.iter().map(|(_, v)| v).sum::<f64>();
        let mut out: Vec<(String, f64)> = self.light_timings.clone();
        out.extend(self.frame_timings.iter().cloned());
        out.push(("light_total".into(), sum(&self.light_timings)));
        out.push(("frame_total".into(), sum(&self.frame_timings)));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn automatic_indirect_step_puts_about_64_samples_across_the_shorter_side() {
        let auto = RenderOptions::default();
        let steps: Vec<u32> = [(32, 32), (64, 64), (128, 128), (256, 200), (512, 512), (1920, 1080)]
            .iter()
            .map(|&(w, h)| auto.indirect_step_for(w, h))
            .collect();
        assert_eq!(steps, vec![1, 1, 2, 3, 8, 8]);
        let fixed = RenderOptions {
            indirect_step: Some(3),
            ..RenderOptions::default()
        };
        assert_eq!(fixed.indirect_step_for(1920, 1080), 3);
        for bad in [0, 9] {
            let opts = RenderOptions {
                indirect_step: Some(bad),
                ..RenderOptions::default()
            };
            assert!(matches!(opts.validate(), Err(SvoError::InvalidArgument(_))), "{bad}");
        }
    }
}
