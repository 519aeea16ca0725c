//! Bindings of the renderer: scenes in (world-space parts with materials, lights, a camera),
//! frames out as numpy arrays, and scene loading.

use crate::{py_err, run_detached, timings_dict, CameraTuple};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Mutex;
use svo_core::render::{LightKind, OUTPUTS};
use svo_core::{Camera, Light, Material, Mesh, RadianceFilter, RenderOptions, Renderer, Scene, SvoError};

/// (positions (n, 3) float32, faces (m, 3) uint32, colours (n, 4) uint8 or None, material:
/// base colour rgb, metallic, roughness, specular, emissive rgb).
type PartTuple<'py> = (
    PyReadonlyArray2<'py, f32>,
    PyReadonlyArray2<'py, u32>,
    Option<PyReadonlyArray2<'py, u8>>,
    [f32; 9],
);
/// (kind 0 point / 1 spot / 2 directional, rgb, position, direction, inner, outer, range).
type LightTuple = (u32, [f32; 3], [f32; 3], [f32; 3], f32, f32, f32);

fn light_from(t: LightTuple) -> Result<Light, SvoError> {
    let kind = match t.0 {
        0 => LightKind::Point,
        1 => LightKind::Spot,
        2 => LightKind::Directional,
        k => return Err(SvoError::InvalidArgument(format!("unknown light kind {k}"))),
    };
    Ok(Light {
        kind,
        rgb: t.1,
        position: t.2,
        direction: t.3,
        inner_cone: t.4,
        outer_cone: t.5,
        range: t.6,
    })
}

fn scene_from(
    parts: Vec<PartTuple<'_>>,
    lights: Vec<LightTuple>,
    camera: Option<CameraTuple>,
) -> Result<Scene, SvoError> {
    let mut scene = Scene::default();
    for (v, f, c, m) in &parts {
        let mesh = crate::mesh_from(v, f, c)?;
        let material = Material {
            base_color: [m[0], m[1], m[2]],
            metallic: m[3],
            roughness: m[4],
            specular: m[5],
            emissive: [m[6], m[7], m[8]],
        };
        scene.add(&mesh, material)?;
    }
    for l in lights {
        scene.add_light(light_from(l)?)?;
    }
    scene.camera = camera.map(|(eye, target, up, fov_y)| Camera { eye, target, up, fov_y });
    Ok(scene)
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
    #[pyo3(signature = (parts, lights, camera, levels, shadow_size, diffuse_cones, diffuse_aperture, step, lod_bias,
                        max_distance, offset, ao_distance, specular, indirect_step, bounces, radiance_filter, progress=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        parts: Vec<PartTuple<'_>>,
        lights: Vec<LightTuple>,
        camera: Option<CameraTuple>,
        levels: u32,
        shadow_size: u32,
        diffuse_cones: u32,
        diffuse_aperture: Option<f32>,
        step: f32,
        lod_bias: f32,
        max_distance: Option<f32>,
        offset: f32,
        ao_distance: Option<f32>,
        specular: bool,
        indirect_step: Option<u32>,
        bounces: u32,
        radiance_filter: &str,
        progress: Option<Py<PyAny>>,
    ) -> PyResult<PyRenderer> {
        let scene = scene_from(parts, lights, camera).map_err(|e| py_err(py, e))?;
        let opts = RenderOptions {
            levels,
            shadow_size,
            diffuse_cones,
            diffuse_aperture,
            step,
            lod_bias,
            max_distance,
            offset,
            ao_distance,
            specular,
            indirect_step,
            bounces,
            filter: RadianceFilter::from_name(radiance_filter).map_err(|e| py_err(py, e))?,
        };
        let inner = run_detached(py, progress, |report| {
            Renderer::new(&*crate::builder()?, scene, opts, report)
        })?;
        Ok(PyRenderer {
            inner: Mutex::new(inner),
        })
    }

    /// Renders a frame: a dict of the named outputs (None: every output), (height, width, 3)
    /// float32 linear. Only those asked for are decoded (all seven took ~70 ms of a 512x512 frame).
    #[pyo3(signature = (width, height, camera=None, outputs=None))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        width: u32,
        height: u32,
        camera: Option<CameraTuple>,
        outputs: Option<Vec<String>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let cam = camera.map(|(eye, target, up, fov_y)| Camera { eye, target, up, fov_y });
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

    /// Replaces the lights and re-runs the light pass.
    fn set_lights(&self, py: Python<'_>, lights: Vec<LightTuple>) -> PyResult<()> {
        let lights: Vec<Light> = lights
            .into_iter()
            .map(light_from)
            .collect::<Result<_, _>>()
            .map_err(|e| py_err(py, e))?;
        run_detached(py, None, |_| self.with(|r| r.set_lights(lights)))
    }

    /// GPU milliseconds by pass of the last light pass and frame.
    #[getter]
    fn timings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = self.with(|r| Ok(r.timings())).map_err(|e| py_err(py, e))?;
        timings_dict(py, &t)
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

/// Loads a glTF / GLB or OBJ scene: {"parts": [(v, f, c, material)], "lights": [...], "camera"}.
#[pyfunction]
pub fn load_scene<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let scene = py.detach(|| svo_core::load_scene(&path)).map_err(|e| py_err(py, e))?;
    let parts = pyo3::types::PyList::empty(py);
    // Scene::add appends each part's vertices and triangles contiguously, one material each.
    let mut t0 = 0usize;
    while t0 < scene.tri_material.len() {
        let id = scene.tri_material[t0];
        let t1 = t0 + scene.tri_material[t0..].iter().take_while(|&&m| m == id).count();
        let tris = &scene.mesh.triangles[t0..t1];
        let lo = tris.iter().flatten().min().copied().unwrap_or(0);
        let hi = tris.iter().flatten().max().copied().unwrap_or(0) + 1;
        let mesh = Mesh {
            positions: scene.mesh.positions[lo as usize..hi as usize].to_vec(),
            triangles: tris.iter().map(|t| t.map(|i| i - lo)).collect(),
            colors: scene.mesh.colors.as_ref().map(|c| c[lo as usize..hi as usize].to_vec()),
        };
        let m = scene.materials[id as usize];
        let mat = [
            m.base_color[0],
            m.base_color[1],
            m.base_color[2],
            m.metallic,
            m.roughness,
            m.specular,
            m.emissive[0],
            m.emissive[1],
            m.emissive[2],
        ];
        let (v, f, c) = crate::mesh_tuple(py, mesh)?.extract::<(Bound<PyAny>, Bound<PyAny>, Bound<PyAny>)>()?;
        parts.append((v, f, c, mat))?;
        t0 = t1;
    }
    let lights: Vec<LightTuple> = scene
        .lights
        .iter()
        .map(|l| {
            (
                l.kind as u32,
                l.rgb,
                l.position,
                l.direction,
                l.inner_cone,
                l.outer_cone,
                l.range,
            )
        })
        .collect();
    let d = PyDict::new(py);
    d.set_item("parts", parts)?;
    d.set_item("lights", lights)?;
    d.set_item("camera", scene.camera.map(|c| (c.eye, c.target, c.up, c.fov_y)))?;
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
    let data: Vec<u8> = bytemuck::cast_slice(
        image
            .as_slice()
            .map_err(|_| py_err(py, SvoError::InvalidArgument("image must be contiguous".into())))?,
    )
    .to_vec();
    py.detach(|| {
        image::save_buffer_with_format(
            &path,
            &data,
            shape[1] as u32,
            shape[0] as u32,
            image::ExtendedColorType::Rgb32F,
            image::ImageFormat::OpenExr,
        )
    })
    .map_err(|e| py_err(py, SvoError::io(&path, e)))
}
