//! Voxel cone tracing (Crassin et al. 2011) over the sparse voxel octree: per light change, the
//! light pass (shadow maps, direct light injected into the leaves as radiance) and the filtering
//! pass (radiance MIP-mapped up the tree into rgba16float bricks of the albedo bricks' layout);
//! per frame, the camera pass (G-buffer, direct light with shadows, cones for ambient occlusion,
//! indirect diffuse and indirect specular light). Output is linear radiance.

pub mod animation;
pub mod cone_set;
mod environment;
mod frame;
mod geometry;
mod light;
mod load;
mod projection;
mod scene;
mod shadow;
mod specular;

pub use crate::mesh::{Image, Mipmaps, Sampler, Texture, TextureSlot, Wrap, SLOTS, SRGB_SLOTS};
pub use frame::{write_exr, Frame, OUTPUTS};
pub use load::load_scene;
pub use scene::{
    check_pose, check_transform, AlphaMode, Environment, EnvironmentMap, Light, LightKind, Material, Part, PartKey,
    Scene, IDENTITY,
};

use crate::build::{Builder, OctreeOptions, Region, StaticOctree, Voxelizer};
use crate::camera::Camera;
use crate::error::{Result, SvoError};
use crate::mesh::Mesh;
use crate::octree::Octree;
use crate::voxelize::{Grid, Mode};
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
        ("SPECULAR_TABLE", &RENDER_SHADE, specular::SPECULAR_TABLE as f64),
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

/// What one frame of [`Renderer::render_on_gpu`] does otherwise than the options say.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameTweaks {
    /// Replaces the options' indirect step (1 to 8).
    pub indirect_step: Option<u32>,
    /// Shifts the image by this much of a pixel (right, down; each in [-0.5, 0.5]): frames at
    /// a k x k grid of shifts average to the frame of k x k samples a pixel.
    pub jitter: [f32; 2],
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
    /// The octree's grid cube, fixed for the renderer's life: its corner and edge (None: the
    /// scene's bounding cube with a margin). Dynamic parts are voxelized only inside it, so give
    /// the room they move in.
    pub origin: Option<[f32; 3]>,
    pub size: Option<f32>,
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

    /// The filter's name (see [`RadianceFilter::NAMES`]).
    pub fn name(self) -> &'static str {
        Self::NAMES
            .iter()
            .find(|(_, f)| *f == self)
            .map(|(n, _)| *n)
            .expect("every filter is named")
    }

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
            origin: None,
            size: None,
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

/// The boxes of finest voxels of `grid` the scene's dynamic parts can mark, one a part.
fn dynamic_regions(scene: &Scene, grid: &Grid) -> Vec<Region> {
    let boxes = scene.dynamic_bounds().into_iter();
    boxes.filter_map(|(lo, hi)| Region::around(grid, lo, hi)).collect()
}

/// A scene's octree kept on the GPU with its lights' radiance, rendering many frames. Dynamic
/// parts move, come and go between frames: the static parts' voxelization is kept, and the next
/// frame voxelizes only the dynamic parts into it, updates the octree where they were and are, and
/// re-runs the light pass
/// ([`Renderer::update`]). The grid is fixed when the renderer is made (the scene's bounding
/// cube then): what moves outside it is not voxelized, though it is still drawn.
pub struct Renderer {
    builder: Builder,
    vox: Arc<Voxelizer>,
    scene: Scene,
    opts: RenderOptions,
    octree: Octree,
    geometry: geometry::Geometry,
    light: light::LightPass,
    camera: frame::CameraPass,
    /// The static parts voxelized, where the scene has had dynamic parts.
    statics: Option<StaticOctree>,
    /// The octree was loaded (`Renderer::with_octree`), not built from the scene.
    loaded: bool,
    /// The dynamic parts changed since the octree was built.
    stale: bool,
    /// GPU milliseconds of the last light pass and the last frame, by pass; wall milliseconds
    /// of the last update's stages.
    light_timings: Vec<(String, f64)>,
    frame_timings: Vec<(String, f64)>,
    update_timings: Vec<(String, f64)>,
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
        builder.check_levels(opts.levels)?;
        let vox = builder.voxelizer().clone();
        let grid = Grid::resolve(
            &scene.mesh,
            1 << opts.levels,
            opts.origin,
            opts.size,
            vox.max_resolution(),
        )?;
        let (statics, octree) = match scene.has_dynamic_parts() {
            true => {
                let statics = builder.build_static(&scene.albedo_mesh_of(false), grid, true, progress)?;
                let regions = dynamic_regions(&scene, &grid);
                let octree = builder.build_over(&statics, &scene.albedo_mesh_of(true), &regions, progress)?;
                (Some(statics), octree)
            }
            false => {
                let opts = OctreeOptions {
                    levels: opts.levels,
                    mode: Mode::Conservative,
                    origin: Some(grid.origin),
                    size: Some(grid.size),
                    keep_leaves: true,
                };
                (None, builder.build(&scene.albedo_mesh(), &opts, progress)?)
            }
        };
        Renderer::lit(builder, scene, opts, octree, statics, false)
    }

    /// The renderer of `scene` over `octree` (and the static parts' voxelization), its light
    /// pass run. The environment's sun joins the scene's lights, last.
    fn lit(
        builder: &Builder,
        mut scene: Scene,
        opts: RenderOptions,
        octree: Octree,
        statics: Option<StaticOctree>,
        loaded: bool,
    ) -> Result<Renderer> {
        scene.lights.extend(scene.environment.sun);
        let vox = builder.voxelizer().clone();
        let ctx = vox.context().clone();
        let geometry = geometry::Geometry::new(&ctx, &scene, None)?;
        let light = light::LightPass::new(&vox, &octree, &scene, &opts)?;
        let camera = frame::CameraPass::new(&ctx, &octree, &opts)?;
        let mut r = Renderer {
            builder: builder.clone(),
            vox,
            scene,
            opts,
            octree,
            geometry,
            light,
            camera,
            statics,
            loaded,
            stale: false,
            light_timings: Vec::new(),
            frame_timings: Vec::new(),
            update_timings: Vec::new(),
        };
        r.relight()?;
        Ok(r)
    }

    /// A renderer of `scene` over an octree built beforehand (a tiled file loaded with its
    /// leaves, whole or to fewer levels, see [`Builder::load_tiled`]): its grid and levels
    /// replace `opts`'. The octree
    /// must be the scene's (`Scene::albedo_mesh` voxelized, conservative); a scene with dynamic
    /// parts needs its static voxelization and is refused.
    pub fn with_octree(builder: &Builder, scene: Scene, octree: Octree, mut opts: RenderOptions) -> Result<Renderer> {
        scene.validate()?;
        if scene.has_dynamic_parts() {
            return Err(SvoError::InvalidArgument(
                "a renderer over a loaded octree draws a static scene: this one has dynamic parts (build the \
                 renderer from the scene instead)"
                    .into(),
            ));
        }
        if octree.leaves.is_none() {
            return Err(SvoError::InvalidArgument(
                "the octree was loaded without its leaves' colours: load it for rendering".into(),
            ));
        }
        opts.levels = octree.levels;
        opts.origin = Some(octree.grid.origin);
        opts.size = Some(octree.grid.size);
        opts.validate()?;
        Renderer::lit(builder, scene, opts, octree, None, true)
    }

    /// Places the dynamic part `key` by `transform` (4x4, column vectors); the next frame shows it.
    pub fn set_transform(&mut self, key: PartKey<'_>, transform: &[[f64; 4]; 4]) -> Result<()> {
        let i = self.scene.part_index(key)?;
        self.scene.set_transform(i, transform)?;
        self.stale = true;
        Ok(())
    }

    /// Adds a dynamic part (see [`Scene::add_part`]); its index.
    pub fn add_part(
        &mut self,
        mesh: &Mesh,
        transform: &[[f64; 4]; 4],
        material: Material,
        name: Option<&str>,
    ) -> Result<usize> {
        self.add_textured_part(mesh, transform, material, &[], name)
    }

    /// [`Renderer::add_part`] with a material whose maps name `textures`
    /// ([`Scene::add_textured_part`]).
    pub fn add_textured_part(
        &mut self,
        mesh: &Mesh,
        transform: &[[f64; 4]; 4],
        material: Material,
        textures: &[Texture],
        name: Option<&str>,
    ) -> Result<usize> {
        let i = self
            .scene
            .add_textured_part(mesh, transform, material, textures, true, name)?;
        self.stale = true;
        Ok(i)
    }

    /// Poses the scene at `t` seconds of its glTF animations (every clip playing): animated
    /// parts move (the next frame updates them), animated lights and the camera follow their
    /// nodes. Nothing changes on an error.
    pub fn set_time(&mut self, t: f64) -> Result<()> {
        let scene = self.scene.animations.posed(&self.scene, t)?;
        let moved = scene
            .parts
            .iter()
            .zip(&self.scene.parts)
            .any(|(a, b)| a.transform != b.transform);
        let relit = scene.lights != self.scene.lights;
        if relit {
            self.light.set_lights(self.vox.context(), &scene, &self.opts)?;
        }
        self.scene = scene;
        self.stale |= moved;
        match relit && !self.stale {
            true => self.relight(),
            false => Ok(()),
        }
    }

    /// Removes the dynamic part `key`.
    pub fn remove_part(&mut self, key: PartKey<'_>) -> Result<()> {
        let i = self.scene.part_index(key)?;
        if self.scene.parts.len() == 1 {
            return Err(SvoError::InvalidArgument(format!(
                "part {:?} is the scene's last: a scene needs triangles",
                self.scene.parts[i].name
            )));
        }
        self.scene.remove_part(i)?;
        self.stale = true;
        Ok(())
    }

    /// Brings the octree and the light up to the dynamic parts as they are now (the next
    /// [`Renderer::render`] does it where needed): the dynamic parts voxelized into the static
    /// parts' kept voxelization and the octree updated in place around where they were and are
    /// ([`Builder::update_over`]; rebuilt where it lacks room), the geometry uploaded again, and
    /// the whole light pass re-run, as a moving part changes shadows and bounced light anywhere.
    /// On an error the update is tried again at the next call (a failed update in place leaves
    /// the octree to be rebuilt then); the scene's parts keep their new places.
    pub fn update(&mut self, progress: &mut dyn FnMut(&str, f64)) -> Result<()> {
        if !self.stale {
            return Ok(());
        }
        let ms = |since: std::time::Instant| since.elapsed().as_secs_f64() * 1e3;
        let (start, mut timings) = (std::time::Instant::now(), Vec::new());
        if self.statics.is_none() {
            let grid = self.octree.grid;
            let statics = self
                .builder
                .build_static(&self.scene.albedo_mesh_of(false), grid, true, progress)?;
            self.statics = Some(statics);
            timings.push(("static_octree".to_string(), ms(start)));
        }
        let statics = self.statics.as_ref().expect("made above");
        let t = std::time::Instant::now();
        let (dynamic, regions) = (
            self.scene.albedo_mesh_of(true),
            dynamic_regions(&self.scene, &self.octree.grid),
        );
        // In place where the octree has room (its own values kept: see `build::update`), else
        // a new one.
        let b = &self.builder;
        if !b.update_over(statics, &dynamic, &mut self.octree, &regions, progress)? {
            self.octree = b.build_over(statics, &dynamic, &regions, progress)?;
        }
        timings.push(("octree".to_string(), ms(t)));
        let t = std::time::Instant::now();
        let ctx = self.vox.context().clone();
        let octree = &self.octree;
        let geometry = geometry::Geometry::new(&ctx, &self.scene, Some(&self.geometry))?;
        let light = self.light.for_octree(&self.vox, octree, &self.scene, &self.opts)?;
        let light_timings = light.run(&self.vox, octree, &self.scene, &geometry)?;
        timings.push(("light".to_string(), ms(t)));
        if !self.camera.serves(octree) {
            self.camera = frame::CameraPass::new(&ctx, octree, &self.opts)?;
        }
        (self.geometry, self.light, self.light_timings) = (geometry, light, light_timings);
        self.stale = false;
        timings.push(("update".to_string(), ms(start)));
        self.update_timings = timings;
        Ok(())
    }

    /// The octree as of the last [`Renderer::update`] (or render).
    pub fn octree(&self) -> &Octree {
        &self.octree
    }

    /// The GPU context it renders with.
    pub fn context(&self) -> Arc<crate::gpu::Context> {
        self.vox.context().clone()
    }

    /// Bytes of GPU memory the materials' textures take (their atlas).
    pub fn texture_bytes(&self) -> u64 {
        self.geometry.atlas.bytes
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    pub fn options(&self) -> &RenderOptions {
        &self.opts
    }

    /// The deepest octree this renderer's device builds (the most `levels`).
    pub fn max_levels(&self) -> u32 {
        self.builder.max_levels()
    }

    /// Takes new settings. The cones' and the filter's (every setting but the grid's) make the
    /// light and camera passes again and re-run the light pass over the kept octree; a new grid
    /// (`levels`, `origin`, `size`) builds the octree again, as a new renderer of the scene at its
    /// current pose would (not where the octree was loaded from a file: that is refused). A
    /// refused or failed change leaves the renderer as it was.
    pub fn set_options(&mut self, opts: RenderOptions, progress: &mut dyn FnMut(&str, f64)) -> Result<()> {
        opts.validate()?;
        let grid = (opts.levels, opts.origin, opts.size) != (self.opts.levels, self.opts.origin, self.opts.size);
        if grid {
            if self.loaded {
                return Err(SvoError::InvalidArgument(
                    "a renderer over a loaded octree keeps its grid and levels: load the file again, or build the \
                     renderer from the scene"
                        .into(),
                ));
            }
            let mut scene = self.scene.clone();
            if scene.environment.sun.is_some() {
                scene.lights.pop(); // `lit` adds the sun again
            }
            *self = Renderer::new(&self.builder, scene, opts, progress)?;
            return Ok(());
        }
        self.update(progress)?;
        let ctx = self.vox.context().clone();
        let light = light::LightPass::new(&self.vox, &self.octree, &self.scene, &opts)?;
        let camera = frame::CameraPass::new(&ctx, &self.octree, &opts)?;
        let light_timings = light.run(&self.vox, &self.octree, &self.scene, &self.geometry)?;
        (self.light, self.camera, self.opts, self.light_timings) = (light, camera, opts, light_timings);
        Ok(())
    }

    /// Replaces the lights (the environment's sun stays, last) and re-runs the light and filtering
    /// passes; the octree is kept.
    pub fn set_lights(&mut self, lights: Vec<Light>) -> Result<()> {
        let mut lights = lights.into_iter().map(Light::validated).collect::<Result<Vec<_>>>()?;
        lights.extend(self.scene.environment.sun);
        let old = std::mem::replace(&mut self.scene.lights, lights);
        if let Err(e) = self.light.set_lights(self.vox.context(), &self.scene, &self.opts) {
            self.scene.lights = old;
            return Err(e);
        }
        // A pending update re-runs the light pass anyway.
        match self.stale {
            true => Ok(()),
            false => self.relight(),
        }
    }

    fn relight(&mut self) -> Result<()> {
        self.light_timings = self.light.run(&self.vox, &self.octree, &self.scene, &self.geometry)?;
        Ok(())
    }

    /// Renders a `width` x `height` frame from `camera` (default: the scene's, else a framing one),
    /// after an [`Renderer::update`] where dynamic parts changed.
    pub fn render(&mut self, width: u32, height: u32, camera: Option<&Camera>) -> Result<Frame> {
        let frame = self.render_frame(width, height, camera, true, FrameTweaks::default())?;
        Ok(frame.expect("read back"))
    }

    /// Renders as [`Renderer::render`] does but leaves the frame on the GPU: the packed words of
    /// [`Frame::words`] (eight a pixel, rows from the top) in the returned storage buffer, valid
    /// until the next frame, with `tweaks` to this frame alone (the viewer's frames trace their
    /// indirect light sparser while the view moves, and are jittered to accumulate at rest). The
    /// viewer presents the frame from there without a read-back.
    pub fn render_on_gpu(
        &mut self,
        width: u32,
        height: u32,
        camera: Option<&Camera>,
        tweaks: FrameTweaks,
    ) -> Result<&wgpu::Buffer> {
        self.render_frame(width, height, camera, false, tweaks)?;
        Ok(self.camera.frame_buffer().expect("rendered"))
    }

    fn render_frame(
        &mut self,
        width: u32,
        height: u32,
        camera: Option<&Camera>,
        read_back: bool,
        tweaks: FrameTweaks,
    ) -> Result<Option<Frame>> {
        if !tweaks.jitter.iter().all(|j| (-0.5..=0.5).contains(j)) {
            return Err(SvoError::InvalidArgument(format!(
                "a frame's jitter is at most half a pixel each way, not {:?}",
                tweaks.jitter
            )));
        }
        self.update(&mut |_, _| {})?;
        let stepped;
        let opts = match tweaks.indirect_step {
            None => &self.opts,
            Some(step) => {
                stepped = RenderOptions {
                    indirect_step: Some(step),
                    ..self.opts.clone()
                };
                stepped.validate()?;
                &stepped
            }
        };
        let cam = match camera.or(self.scene.camera.as_ref()) {
            Some(c) => *c,
            None => self.octree.framing_camera()?,
        };
        let on_gpu = frame::SceneOnGpu {
            octree: &self.octree,
            scene: &self.scene,
            geo: &self.geometry,
            light: &self.light,
            opts,
        };
        let ctx = self.vox.context();
        let size = (width, height);
        let (frame, timings) = self.camera.render(ctx, &on_gpu, size, &cam, tweaks.jitter, read_back)?;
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

    /// Wall milliseconds of the last [`Renderer::update`]'s stages (`octree`: the dynamic parts
    /// voxelized into the static octree and its values finished; `light`: the geometry and the
    /// light pass; `static_octree` where the static parts were voxelized first) and `update`.
    pub fn update_timings(&self) -> &[(String, f64)] {
        &self.update_timings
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
