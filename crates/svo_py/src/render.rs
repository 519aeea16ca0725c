//! Bindings of the renderer: scenes in (world-space parts with materials, lights, a camera),
//! frames out as numpy arrays, and scene loading.

use crate::{extract_arg, py_err, run_detached, timings_dict};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Arc;
use std::sync::Mutex;
use svo_core::render::OUTPUTS;
use svo_core::render::{AlphaMode, Environment, Image, PartKey, Sampler, Texture, TextureSlot};
use svo_core::{Camera, Light, Material, RadianceFilter, RenderOptions, Renderer, Scene, SvoError};

/// `svo.Texture`, read by attribute.
#[derive(FromPyObject)]
pub(crate) struct PyTexture<'py> {
    #[pyo3(attribute)]
    image: PyReadonlyArray3<'py, u8>,
    #[pyo3(attribute)]
    wrap: (String, String),
    #[pyo3(attribute)]
    mag_filter: String,
    #[pyo3(attribute)]
    min_filter: String,
    #[pyo3(attribute)]
    mipmaps: String,
    #[pyo3(attribute)]
    uv_set: u32,
    #[pyo3(attribute)]
    transform: Option<PyReadonlyArray2<'py, f64>>,
}

/// Images already copied for the scene, by their numpy data's address (materials sharing an
/// image share one copy).
pub(crate) type ImageCache = std::collections::HashMap<usize, Arc<Image>>;

impl PyTexture<'_> {
    /// The core texture (its image from `cache` where copied already) and its slot's UV set and
    /// transform.
    pub(crate) fn core(&self, cache: &mut ImageCache) -> Result<(Texture, u32, [[f32; 3]; 2]), SvoError> {
        let sampler = Sampler::from_names(
            [&self.wrap.0, &self.wrap.1],
            &self.mag_filter,
            &self.min_filter,
            &self.mipmaps,
        )?;
        let shape = self.image.shape();
        if shape[2] != 4 {
            return Err(SvoError::InvalidArgument(format!(
                "a texture image must be (H, W, 4) uint8 RGBA, not {shape:?}"
            )));
        }
        let key = self.image.data() as usize;
        let image = match cache.get(&key) {
            Some(i) => i.clone(),
            None => {
                let px = self
                    .image
                    .as_slice()
                    .map(<[u8]>::to_vec)
                    .unwrap_or_else(|_| self.image.as_array().iter().copied().collect());
                let img = Arc::new(Image::new("texture".into(), shape[1] as u32, shape[0] as u32, px)?);
                cache.insert(key, img.clone());
                img
            }
        };
        let transform = match &self.transform {
            Some(t) => {
                let rows = t.as_array();
                if rows.shape() != [2, 3] || rows.iter().any(|v| !v.is_finite()) {
                    return Err(SvoError::InvalidArgument(format!(
                        "a texture's transform must be a finite (2, 3) matrix, not {:?}",
                        rows.shape()
                    )));
                }
                [0, 1].map(|r| [0, 1, 2].map(|c| rows[[r, c]] as f32))
            }
            None => TextureSlot::IDENTITY,
        };
        if self.uv_set > 1 {
            return Err(SvoError::InvalidArgument(format!(
                "a texture's uv_set must be 0 (the mesh's uvs) or 1 (uvs1), not {}",
                self.uv_set
            )));
        }
        Ok((Texture { image, sampler }, self.uv_set, transform))
    }
}

/// `svo.Material`, read by attribute.
#[derive(FromPyObject)]
pub(crate) struct PyMaterial<'py> {
    #[pyo3(attribute)]
    base_color: [f32; 3],
    #[pyo3(attribute)]
    metallic: f32,
    #[pyo3(attribute)]
    roughness: f32,
    #[pyo3(attribute)]
    specular: f32,
    #[pyo3(attribute)]
    emissive: [f32; 3],
    #[pyo3(attribute)]
    double_sided: bool,
    #[pyo3(attribute)]
    base_color_texture: Option<PyTexture<'py>>,
    #[pyo3(attribute)]
    metallic_roughness_texture: Option<PyTexture<'py>>,
    #[pyo3(attribute)]
    normal_texture: Option<PyTexture<'py>>,
    #[pyo3(attribute)]
    occlusion_texture: Option<PyTexture<'py>>,
    #[pyo3(attribute)]
    emissive_texture: Option<PyTexture<'py>>,
    #[pyo3(attribute)]
    normal_scale: f32,
    #[pyo3(attribute)]
    occlusion_strength: f32,
    #[pyo3(attribute)]
    alpha: f32,
    #[pyo3(attribute)]
    alpha_mode: String,
    #[pyo3(attribute)]
    alpha_cutoff: f32,
    #[pyo3(attribute)]
    unlit: bool,
}

impl PyMaterial<'_> {
    /// The core material and the textures its maps name (0: the first of them).
    fn core(&self, cache: &mut ImageCache) -> Result<(Material, Vec<Texture>), SvoError> {
        let mut textures = Vec::new();
        let mut maps = [None; 5];
        let slots = [
            &self.base_color_texture,
            &self.metallic_roughness_texture,
            &self.normal_texture,
            &self.occlusion_texture,
            &self.emissive_texture,
        ];
        for (map, t) in maps.iter_mut().zip(slots) {
            if let Some(t) = t {
                let (texture, uv_set, transform) = t.core(cache)?;
                textures.push(texture);
                *map = Some(TextureSlot {
                    texture: textures.len() as u32 - 1,
                    uv_set,
                    transform,
                });
            }
        }
        let material = Material {
            base_color: self.base_color,
            metallic: self.metallic,
            roughness: self.roughness,
            specular: self.specular,
            emissive: self.emissive,
            double_sided: self.double_sided,
            maps,
            normal_scale: self.normal_scale,
            occlusion_strength: self.occlusion_strength,
            alpha: self.alpha,
            alpha_mode: AlphaMode::from_name(&self.alpha_mode, self.alpha_cutoff)?,
            unlit: self.unlit,
        };
        Ok((material.validated()?, textures))
    }
}

/// `svo.Light`, read by attribute.
#[derive(FromPyObject)]
pub(crate) struct PyLight {
    #[pyo3(attribute)]
    kind: String,
    #[pyo3(attribute)]
    intensity: f32,
    #[pyo3(attribute)]
    color: [f32; 3],
    #[pyo3(attribute)]
    position: [f32; 3],
    #[pyo3(attribute)]
    direction: [f32; 3],
    #[pyo3(attribute)]
    inner_cone: f32,
    #[pyo3(attribute)]
    outer_cone: f32,
    #[pyo3(attribute)]
    range: f32,
}

impl PyLight {
    /// The core light, checked.
    fn core(&self) -> Result<Light, SvoError> {
        Light {
            position: self.position,
            direction: self.direction,
            inner_cone: self.inner_cone,
            outer_cone: self.outer_cone,
            range: self.range,
            ..Light::new(self.kind.parse()?, self.intensity, self.color)?
        }
        .validated()
    }
}

/// `svo.Camera`, read by attribute.
#[derive(FromPyObject)]
pub(crate) struct PyCamera {
    #[pyo3(attribute)]
    eye: [f32; 3],
    #[pyo3(attribute)]
    target: [f32; 3],
    #[pyo3(attribute)]
    up: [f32; 3],
    #[pyo3(attribute)]
    fov: f32,
}

impl PyCamera {
    pub(crate) fn core(&self) -> Camera {
        Camera {
            eye: self.eye,
            target: self.target,
            up: self.up,
            fov_y: self.fov,
        }
    }
}

/// `svo.Part`: a mesh, its 4x4 transform and its material.
#[derive(FromPyObject)]
struct PyPart<'py> {
    #[pyo3(attribute)]
    mesh: crate::PyMesh<'py>,
    #[pyo3(attribute)]
    transform: PyReadonlyArray2<'py, f64>,
    #[pyo3(attribute)]
    material: PyMaterial<'py>,
    #[pyo3(attribute)]
    dynamic: bool,
    #[pyo3(attribute)]
    name: Option<String>,
}

/// `svo.Environment`: a uniform sky, or an equirectangular map's.
#[derive(FromPyObject)]
struct PyEnvironment {
    #[pyo3(attribute)]
    color: [f32; 3],
    #[pyo3(attribute)]
    intensity: f32,
    #[pyo3(attribute)]
    path: Option<std::path::PathBuf>,
    #[pyo3(attribute)]
    rotation: f32,
    #[pyo3(attribute)]
    sun: bool,
}

impl PyEnvironment {
    fn core(&self) -> Result<Environment, SvoError> {
        let env = match &self.path {
            Some(p) => Environment::load(p, self.color, self.intensity, self.rotation)?,
            None => Environment::uniform(self.color, self.intensity)?,
        };
        match self.sun {
            true => env.with_sun(),
            false => Ok(env),
        }
    }
}

/// `svo.Scene`: parts, lights, camera, sky, and the animations of the file it came from.
#[derive(FromPyObject)]
struct PyScene<'py> {
    #[pyo3(attribute)]
    parts: Vec<PyPart<'py>>,
    #[pyo3(attribute)]
    lights: Vec<PyLight>,
    #[pyo3(attribute)]
    camera: Option<PyCamera>,
    #[pyo3(attribute)]
    cameras: Vec<PyCamera>,
    #[pyo3(attribute)]
    environment: Option<PyEnvironment>,
    #[pyo3(attribute)]
    animation: Option<PyRef<'py, PyAnimations>>,
}

/// A loaded scene's glTF animations, kept opaque by `svo.Scene.animation`.
#[pyclass(name = "Animations", module = "svo._svo", frozen)]
pub struct PyAnimations {
    inner: svo_core::render::animation::Animations,
}

#[pymethods]
impl PyAnimations {
    /// (name, duration in seconds) of each clip.
    #[getter]
    fn clips(&self) -> Vec<(String, f64)> {
        self.inner
            .clips
            .iter()
            .map(|c| (c.name.clone(), c.duration()))
            .collect()
    }
}

impl PyScene<'_> {
    fn core(&self) -> Result<Scene, SvoError> {
        let mut scene = Scene::default();
        let mut images = ImageCache::new();
        for p in &self.parts {
            let (mesh, t) = (p.mesh.core()?, matrix(&p.transform)?);
            let (material, textures) = p.material.core(&mut images)?;
            scene.add_textured_part(&mesh, &t, material, &textures, p.dynamic, p.name.as_deref())?;
        }
        for l in &self.lights {
            scene.add_light(l.core()?)?;
        }
        scene.camera = self.camera.as_ref().map(PyCamera::core);
        scene.cameras = self.cameras.iter().map(PyCamera::core).collect();
        if let Some(e) = &self.environment {
            scene.environment = e.core()?;
        }
        if let Some(a) = &self.animation {
            scene.animations = a.inner.clone();
        }
        Ok(scene)
    }
}

/// `svo.ConeOptions`, read by attribute.
#[derive(FromPyObject)]
struct PyCones {
    #[pyo3(attribute)]
    diffuse_cones: u32,
    #[pyo3(attribute)]
    diffuse_aperture: Option<f32>,
    #[pyo3(attribute)]
    step: f32,
    #[pyo3(attribute)]
    lod_bias: f32,
    #[pyo3(attribute)]
    max_distance: Option<f32>,
    #[pyo3(attribute)]
    offset: f32,
    #[pyo3(attribute)]
    ao_distance: Option<f32>,
    #[pyo3(attribute)]
    specular: bool,
    #[pyo3(attribute)]
    indirect_step: Option<u32>,
}

/// The renderer's settings, read by attribute from any object that has them (`svo.Renderer`).
#[derive(FromPyObject)]
struct PyRenderOptions {
    #[pyo3(attribute)]
    levels: u32,
    #[pyo3(attribute)]
    shadow_size: u32,
    #[pyo3(attribute)]
    radiance_filter: String,
    #[pyo3(attribute)]
    bounces: u32,
    #[pyo3(attribute)]
    cones: PyCones,
    #[pyo3(attribute)]
    origin: Option<[f32; 3]>,
    #[pyo3(attribute)]
    size: Option<f32>,
}

impl PyRenderOptions {
    fn core(&self) -> Result<RenderOptions, SvoError> {
        let c = &self.cones;
        Ok(RenderOptions {
            levels: self.levels,
            shadow_size: self.shadow_size,
            diffuse_cones: c.diffuse_cones,
            diffuse_aperture: c.diffuse_aperture,
            step: c.step,
            lod_bias: c.lod_bias,
            max_distance: c.max_distance,
            offset: c.offset,
            ao_distance: c.ao_distance,
            specular: c.specular,
            indirect_step: c.indirect_step,
            bounces: self.bounces,
            filter: RadianceFilter::from_name(&self.radiance_filter)?,
            origin: self.origin,
            size: self.size,
        })
    }
}

/// A (4, 4) float64 array as rows.
fn matrix(a: &PyReadonlyArray2<'_, f64>) -> Result<[[f64; 4]; 4], SvoError> {
    let rows = crate::arg_rows::<f64, 4>(a, "transform")?;
    rows.try_into()
        .map_err(|t: Vec<[f64; 4]>| SvoError::InvalidArgument(format!("transform must be 4x4, not {}x4", t.len())))
}

/// Checks a part's transform as the renderer will (raises ArgumentError).
#[pyfunction]
pub fn check_transform(py: Python<'_>, transform: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
    matrix(&transform)
        .and_then(|t| svo_core::render::check_transform(&t).map(|_| ()))
        .map_err(|e| py_err(py, e))
}

/// Checks a moving part's transform as the renderer will (raises ArgumentError).
#[pyfunction]
pub fn check_pose(py: Python<'_>, transform: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
    matrix(&transform)
        .and_then(|t| svo_core::render::check_pose(&t).map(|_| ()))
        .map_err(|e| py_err(py, e))
}

/// A part named by a string or an index.
#[derive(FromPyObject)]
enum PyPartKey {
    Name(String),
    Index(usize),
}

impl PyPartKey {
    fn core(&self) -> PartKey<'_> {
        match self {
            PyPartKey::Name(n) => PartKey::Name(n),
            PyPartKey::Index(i) => PartKey::Index(*i),
        }
    }
}

/// Checks a material as the renderer will (raises ArgumentError).
#[pyfunction]
pub fn check_material(py: Python<'_>, material: Bound<'_, PyAny>) -> PyResult<()> {
    extract_arg::<PyMaterial>(&material, "material")
        .and_then(|m| m.core(&mut ImageCache::new()))
        .map(|_| ())
        .map_err(|e| py_err(py, e))
}

/// Checks an environment as the renderer will (raises ArgumentError).
#[pyfunction]
pub fn check_environment(py: Python<'_>, environment: Bound<'_, PyAny>) -> PyResult<()> {
    extract_arg::<PyEnvironment>(&environment, "environment")
        .and_then(|e| e.core())
        .map(|_| ())
        .map_err(|e| py_err(py, e))
}

/// Checks a light as the renderer will (raises ArgumentError).
#[pyfunction]
pub fn check_light(py: Python<'_>, light: Bound<'_, PyAny>) -> PyResult<()> {
    extract_arg::<PyLight>(&light, "light")
        .and_then(|l| l.core())
        .map(|_| ())
        .map_err(|e| py_err(py, e))
}

/// Checks a camera as the renderer will (raises ArgumentError).
#[pyfunction]
pub fn check_camera(py: Python<'_>, camera: Bound<'_, PyAny>) -> PyResult<()> {
    extract_arg::<PyCamera>(&camera, "camera")
        .and_then(|c| c.core().basis())
        .map(|_| ())
        .map_err(|e| py_err(py, e))
}

/// Builds the octree a renderer of `scene` voxelizes (its albedo mesh, conservative) tile by
/// tile into `out`, on the grid a `Renderer` with these `levels`, `origin` and `size` would use;
/// tiles of `tile_levels`, or the largest whose build fits `limit` bytes.
#[pyfunction]
#[pyo3(signature = (scene, levels, origin, size, tile_levels, limit, out, progress=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn build_scene_tiled<'py>(
    py: Python<'py>,
    scene: Bound<'py, PyAny>,
    levels: u32,
    origin: Option<[f32; 3]>,
    size: Option<f32>,
    tile_levels: Option<u32>,
    limit: Option<u64>,
    out: std::path::PathBuf,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let scene = extract_arg::<PyScene>(&scene, "scene")
        .and_then(|s| s.core())
        .map_err(|e| py_err(py, e))?;
    let info = run_detached(py, progress, |report| {
        let builder = crate::builder()?;
        scene.validate()?;
        let max = builder.voxelizer().max_resolution();
        let grid = svo_core::Grid::resolve(&scene.mesh, 1u32.checked_shl(levels).unwrap_or(0), origin, size, max)?;
        let mesh = scene.albedo_mesh();
        let tile_levels = match (tile_levels, limit) {
            (Some(k), None) => k,
            (None, Some(limit)) => builder.tile_levels_for(&mesh, grid, levels, limit)?,
            _ => {
                return Err(SvoError::InvalidArgument(
                    "give tile_levels or memory_limit (one of them)".into(),
                ))
            }
        };
        let t = svo_core::build::Tiling {
            grid,
            mode: svo_core::Mode::Conservative,
            levels,
            tile_levels,
        };
        builder.build_tiled(&mesh, &t, &out, report)
    })?;
    crate::tiles::info_dict(py, &info)
}

/// The renderer's defaults (`RenderOptions::default()`) by keyword, for the Python signatures.
pub fn render_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    options_dict(py, &RenderOptions::default())
}

/// A renderer's settings by the Python keywords' names (the cones' by `ConeOptions`' fields).
fn options_dict<'py>(py: Python<'py>, o: &RenderOptions) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("levels", o.levels)?;
    d.set_item("shadow_size", o.shadow_size)?;
    d.set_item("diffuse_cones", o.diffuse_cones)?;
    d.set_item("diffuse_aperture", o.diffuse_aperture)?;
    d.set_item("step", o.step)?;
    d.set_item("lod_bias", o.lod_bias)?;
    d.set_item("max_distance", o.max_distance)?;
    d.set_item("offset", o.offset)?;
    d.set_item("ao_distance", o.ao_distance)?;
    d.set_item("specular", o.specular)?;
    d.set_item("indirect_step", o.indirect_step)?;
    d.set_item("bounces", o.bounces)?;
    d.set_item("origin", o.origin)?;
    d.set_item("size", o.size)?;
    d.set_item("radiance_filter", o.filter.name())?;
    Ok(d)
}

#[pyclass(name = "Renderer", module = "svo._svo", frozen)]
pub struct PyRenderer {
    inner: Mutex<Renderer>,
}

impl PyRenderer {
    fn with<T>(&self, f: impl FnOnce(&mut Renderer) -> Result<T, SvoError>) -> Result<T, SvoError> {
        f(&mut self.inner.lock().unwrap_or_else(|p| p.into_inner()))
    }
}

#[pymethods]
impl PyRenderer {
    #[new]
    #[pyo3(signature = (scene, options, progress=None, octree=None, max_levels=None))]
    fn new(
        py: Python<'_>,
        scene: Bound<'_, PyAny>,
        options: Bound<'_, PyAny>,
        progress: Option<Py<PyAny>>,
        octree: Option<std::path::PathBuf>,
        max_levels: Option<u32>,
    ) -> PyResult<PyRenderer> {
        let prepared = (|| {
            let scene = extract_arg::<PyScene>(&scene, "scene")?.core()?;
            let opts = extract_arg::<PyRenderOptions>(&options, "renderer options")?.core()?;
            Ok::<_, SvoError>((scene, opts))
        })();
        let (scene, opts) = prepared.map_err(|e| py_err(py, e))?;
        let inner = run_detached(py, progress, |report| {
            let builder = crate::builder()?;
            match &octree {
                // A tiled file of the scene's voxels (`Scene.build_octree`), loaded whole or
                // to `max_levels`.
                Some(path) => {
                    let o = builder.load_tiled(path, max_levels, None, true)?;
                    Renderer::with_octree(&builder, scene, o, opts)
                }
                None => Renderer::new(&builder, scene, opts, report),
            }
        })?;
        Ok(PyRenderer {
            inner: Mutex::new(inner),
        })
    }

    /// Shows the renderer in a window until it closes (or, with `frames`, for that many frames,
    /// then writes `screenshot`), the GIL released.
    #[pyo3(signature = (width, height, camera, frames=None, screenshot=None, output=None, spin=0.0, moving=false, overlay=None, samples=None))]
    #[allow(clippy::too_many_arguments)]
    fn view(
        &self,
        py: Python<'_>,
        width: u32,
        height: u32,
        camera: Bound<'_, PyAny>,
        frames: Option<u32>,
        screenshot: Option<std::path::PathBuf>,
        output: Option<String>,
        spin: f32,
        moving: bool,
        overlay: Option<bool>,
        samples: Option<u32>,
    ) -> PyResult<()> {
        let output = output.unwrap_or_else(|| "color".into());
        let camera = extract_arg::<PyCamera>(&camera, "camera")
            .map_err(|e| py_err(py, e))?
            .core();
        let opts = svo_core::view::ViewOptions {
            width,
            height,
            camera,
            frames,
            screenshot,
            output,
            spin,
            moving,
            overlay,
            samples,
        };
        run_detached(py, None, |_| self.with(|r| svo_core::view::view(r, &opts)))
    }

    /// Renders a frame: a dict of the named outputs (None: every output), (height, width, 3)
    /// float32 linear. Only those asked for are decoded (all seven took ~70 ms of a 512x512 frame).
    #[pyo3(signature = (width, height, camera=None, outputs=None))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        width: u32,
        height: u32,
        camera: Option<Bound<'py, PyAny>>,
        outputs: Option<Vec<String>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let cam = match &camera {
            Some(c) => Some(extract_arg::<PyCamera>(c, "camera").map_err(|e| py_err(py, e))?.core()),
            None => None,
        };
        let names = outputs.unwrap_or_else(|| OUTPUTS.iter().map(|s| s.to_string()).collect());
        let frame = run_detached(py, None, |_| self.with(|r| r.render(width, height, cam.as_ref())))?;
        let out = PyDict::new(py);
        for name in &names {
            let v = frame.output(name).map_err(|e| py_err(py, e))?;
            let a = PyArray1::from_vec(py, v.concat()).reshape([height as usize, width as usize, 3])?;
            out.set_item(name, a)?;
        }
        Ok(out)
    }

    /// Places the dynamic part `part` (name or index) by `transform`; the next frame shows it.
    fn set_transform(
        &self,
        py: Python<'_>,
        part: Bound<'_, PyAny>,
        transform: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<()> {
        let key = extract_arg::<PyPartKey>(&part, "part (a name or an index)").map_err(|e| py_err(py, e))?;
        let t = matrix(&transform).map_err(|e| py_err(py, e))?;
        self.with(|r| r.set_transform(key.core(), &t))
            .map_err(|e| py_err(py, e))
    }

    /// Adds a dynamic part; its index.
    #[pyo3(signature = (mesh, transform, material, name=None))]
    fn add_part(
        &self,
        py: Python<'_>,
        mesh: Bound<'_, PyAny>,
        transform: PyReadonlyArray2<'_, f64>,
        material: Bound<'_, PyAny>,
        name: Option<String>,
    ) -> PyResult<usize> {
        let prepared = (|| {
            let mesh = extract_arg::<crate::PyMesh>(&mesh, "mesh")?.core()?;
            let material = extract_arg::<PyMaterial>(&material, "material")?.core(&mut ImageCache::new())?;
            Ok::<_, SvoError>((mesh, matrix(&transform)?, material))
        })();
        let (mesh, t, (material, textures)) = prepared.map_err(|e| py_err(py, e))?;
        self.with(|r| r.add_textured_part(&mesh, &t, material, &textures, name.as_deref()))
            .map_err(|e| py_err(py, e))
    }

    /// Removes the dynamic part `part` (name or index).
    fn remove_part(&self, py: Python<'_>, part: Bound<'_, PyAny>) -> PyResult<()> {
        let key = extract_arg::<PyPartKey>(&part, "part (a name or an index)").map_err(|e| py_err(py, e))?;
        self.with(|r| r.remove_part(key.core())).map_err(|e| py_err(py, e))
    }

    /// Brings the octree and the light up to the dynamic parts (render does it where needed).
    #[pyo3(signature = (progress=None))]
    fn update(&self, py: Python<'_>, progress: Option<Py<PyAny>>) -> PyResult<()> {
        run_detached(py, progress, |report| self.with(|r| r.update(report)))
    }

    /// Poses the scene at `t` seconds of its glTF animations.
    fn set_time(&self, py: Python<'_>, t: f64) -> PyResult<()> {
        run_detached(py, None, |_| self.with(|r| r.set_time(t)))
    }

    /// The scene as posed now: {"transforms": {part name: 4x4 rows}, "lights": [(position,
    /// direction)], "camera": (eye, target, up, fov) or None}.
    fn pose<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (transforms, lights, camera) = self
            .with(|r| {
                let s = r.scene();
                let t: Vec<(String, [[f64; 4]; 4])> = s.parts.iter().map(|p| (p.name.clone(), p.transform)).collect();
                let l: Vec<([f32; 3], [f32; 3])> = s.lights.iter().map(|l| (l.position, l.direction)).collect();
                Ok((t, l, s.camera.map(|c| (c.eye, c.target, c.up, c.fov_y))))
            })
            .map_err(|e| py_err(py, e))?;
        let d = PyDict::new(py);
        let t = PyDict::new(py);
        for (name, m) in transforms {
            t.set_item(name, m.to_vec())?;
        }
        d.set_item("transforms", t)?;
        d.set_item("lights", lights)?;
        d.set_item("camera", camera)?;
        Ok(d)
    }

    /// Wall milliseconds of the last update's stages.
    #[getter]
    fn update_timings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = self
            .with(|r| Ok(r.update_timings().to_vec()))
            .map_err(|e| py_err(py, e))?;
        timings_dict(py, &t)
    }

    /// The scene's parts as the renderer holds them: (name, dynamic) each.
    #[getter]
    fn parts(&self, py: Python<'_>) -> PyResult<Vec<(String, bool)>> {
        self.with(|r| Ok(r.scene().parts.iter().map(|p| (p.name.clone(), p.dynamic)).collect()))
            .map_err(|e| py_err(py, e))
    }

    /// Takes new settings (the attributes `new` reads): the light and camera passes made again,
    /// the octree built again for a new grid; refused ones leave the renderer as it was.
    #[pyo3(signature = (options, progress=None))]
    fn set_options(&self, py: Python<'_>, options: Bound<'_, PyAny>, progress: Option<Py<PyAny>>) -> PyResult<()> {
        let opts = extract_arg::<PyRenderOptions>(&options, "renderer options")
            .and_then(|o| o.core())
            .map_err(|e| py_err(py, e))?;
        run_detached(py, progress, |report| self.with(|r| r.set_options(opts, report)))
    }

    /// The renderer's settings now (the viewer may have changed them), as `RENDER_DEFAULTS`.
    #[getter]
    fn options<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let o = self.with(|r| Ok(r.options().clone())).map_err(|e| py_err(py, e))?;
        options_dict(py, &o)
    }

    /// Replaces the lights and re-runs the light pass.
    fn set_lights(&self, py: Python<'_>, lights: Bound<'_, PyAny>) -> PyResult<()> {
        let lights: Vec<Light> = extract_arg::<Vec<PyLight>>(&lights, "lights")
            .and_then(|ls| ls.iter().map(PyLight::core).collect())
            .map_err(|e| py_err(py, e))?;
        run_detached(py, None, |_| self.with(|r| r.set_lights(lights)))
    }

    /// GPU milliseconds by pass of the last light pass and frame.
    #[getter]
    fn timings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = self.with(|r| Ok(r.timings())).map_err(|e| py_err(py, e))?;
        timings_dict(py, &t)
    }

    /// Bytes of the textures' atlas on the GPU.
    #[getter]
    fn texture_bytes(&self, py: Python<'_>) -> PyResult<u64> {
        self.with(|r| Ok(r.texture_bytes())).map_err(|e| py_err(py, e))
    }

    /// The octree's build timings, node and memory counts.
    #[getter]
    fn octree_info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        self.with(|r| {
            let o = r.octree();
            Ok((
                o.levels,
                o.grid.origin,
                o.grid.size,
                o.level_nodes.clone(),
                o.memory_bytes(),
                o.timings.clone(),
            ))
        })
        .map_err(|e| py_err(py, e))
        .and_then(|(levels, origin, size, nodes, bytes, timings)| {
            d.set_item("levels", levels)?;
            d.set_item("origin", origin)?;
            d.set_item("size", size)?;
            d.set_item("level_nodes", nodes)?;
            d.set_item("memory_bytes", bytes)?;
            d.set_item("timings", timings_dict(py, &timings)?)?;
            Ok(d)
        })
    }
}

/// Loads a glTF / GLB or OBJ scene: {"parts": [(mesh keywords, material keywords (textures as
/// dicts of `svo.Texture`'s keywords), name, transform, dynamic)], "lights":
/// [light], "camera": camera or None, "cameras": [camera]}, materials, lights and the camera as dicts of the keywords
/// of `svo.Material`, `svo.Light` and `svo.Camera`.
#[pyfunction]
pub fn load_scene<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let scene = py.detach(|| svo_core::load_scene(&path)).map_err(|e| py_err(py, e))?;
    let parts = pyo3::types::PyList::empty(py);
    // One numpy image per scene image, shared by the textures that use it.
    let mut images = crate::NumpyImages::new();
    for ((mut mesh, m), part) in scene.part_meshes().into_iter().zip(&scene.parts) {
        if let Some(local) = part.local_mesh() {
            mesh = local.clone();
        }
        let mat = PyDict::new(py);
        mat.set_item("base_color", m.base_color)?;
        mat.set_item("metallic", m.metallic)?;
        mat.set_item("roughness", m.roughness)?;
        mat.set_item("specular", m.specular)?;
        mat.set_item("emissive", m.emissive)?;
        mat.set_item("double_sided", m.double_sided)?;
        mat.set_item("normal_scale", m.normal_scale)?;
        mat.set_item("occlusion_strength", m.occlusion_strength)?;
        mat.set_item("alpha", m.alpha)?;
        mat.set_item("alpha_mode", m.alpha_mode.name())?;
        if let AlphaMode::Mask(c) = m.alpha_mode {
            mat.set_item("alpha_cutoff", c)?;
        }
        mat.set_item("unlit", m.unlit)?;
        for (slot, map) in svo_core::render::SLOTS.iter().zip(m.maps) {
            let Some(map) = map else { continue };
            let t = &scene.textures[map.texture as usize];
            let d = crate::texture_keywords(py, t, map.uv_set, map.transform, &mut images)?;
            mat.set_item(format!("{slot}_texture"), d)?;
        }
        let mesh_kw = crate::mesh_keywords(py, mesh, &mut images)?;
        let transform = PyArray1::from_vec(py, part.transform.concat()).reshape([4, 4])?;
        parts.append((mesh_kw, mat, &part.name, transform, part.dynamic))?;
    }
    let lights = pyo3::types::PyList::empty(py);
    for l in &scene.lights {
        let (intensity, color) = l.intensity_and_color();
        let d = PyDict::new(py);
        d.set_item("kind", l.kind.name())?;
        d.set_item("intensity", intensity)?;
        d.set_item("color", color)?;
        d.set_item("position", l.position)?;
        d.set_item("direction", l.direction)?;
        d.set_item("inner_cone", l.inner_cone)?;
        d.set_item("outer_cone", l.outer_cone)?;
        d.set_item("range", l.range)?;
        lights.append(d)?;
    }
    let d = PyDict::new(py);
    d.set_item("parts", parts)?;
    d.set_item("warnings", &scene.warnings)?;
    d.set_item("lights", lights)?;
    let camera_keywords = |c: &svo_core::Camera| -> PyResult<Bound<'py, PyDict>> {
        let cam = PyDict::new(py);
        cam.set_item("eye", c.eye)?;
        cam.set_item("target", c.target)?;
        cam.set_item("up", c.up)?;
        cam.set_item("fov", c.fov_y)?;
        Ok(cam)
    };
    let camera = match &scene.camera {
        Some(c) => camera_keywords(c)?.into_any(),
        None => py.None().into_bound(py),
    };
    d.set_item("camera", camera)?;
    let cameras = pyo3::types::PyList::empty(py);
    for c in &scene.cameras {
        cameras.append(camera_keywords(c)?)?;
    }
    d.set_item("cameras", cameras)?;
    let animation = match scene.animations.is_empty() {
        true => py.None().into_bound(py),
        false => Bound::new(
            py,
            PyAnimations {
                inner: scene.animations,
            },
        )?
        .into_any(),
    };
    d.set_item("animation", animation)?;
    Ok(d)
}

/// Writes an (H, W, 3) float32 linear image as OpenEXR.
#[pyfunction]
pub fn write_exr(py: Python<'_>, image: PyReadonlyArray3<'_, f32>, path: std::path::PathBuf) -> PyResult<()> {
    let shape = image.shape().to_vec();
    if shape[2] != 3 {
        return Err(py_err(
            py,
            SvoError::InvalidArgument(format!("an EXR image must be (H, W, 3), not {shape:?}")),
        ));
    }
    let rgb: Vec<[f32; 3]> = bytemuck::cast_slice(
        image
            .as_slice()
            .map_err(|_| py_err(py, SvoError::InvalidArgument("image must be contiguous".into())))?,
    )
    .to_vec();
    py.detach(|| svo_core::render::write_exr(&path, &rgb, shape[1] as u32, shape[0] as u32))
        .map_err(|e| py_err(py, e))
}
