//! PyO3 bindings of svo_core. Inputs are copied into owned Rust values first, GPU work runs with
//! the GIL released, and each `SvoError` variant becomes one class of `svo.errors`.

mod render;
mod tiles;

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::{Arc, Mutex};
use svo_core::mesh::NO_TEXTURE;
use svo_core::{
    Builder, Context, Grid, Mesh, Mode, Octree, OctreeOptions, SvoError, VoxelizeOptions, Voxelizer, Voxels,
};

/// The Python class of an error: defined in `svo/errors.py`, because several need two bases
/// (`SvoError` and `ValueError` / `MemoryError` / `OSError`), which PyO3's exception macro lacks.
pub(crate) fn py_err(py: Python<'_>, e: SvoError) -> PyErr {
    let class = match &e {
        SvoError::InvalidMesh(_) => "MeshError",
        SvoError::InvalidArgument(_) => "ArgumentError",
        SvoError::Device(_) => "DeviceError",
        SvoError::OutOfMemory(_) => "OutOfMemoryError",
        SvoError::Gpu(_) => "GpuError",
        SvoError::Io { .. } => "FileError",
        SvoError::Format(_) => "FormatError",
    };
    match py
        .import("svo.errors")
        .and_then(|m| m.getattr(class))
        .and_then(|c| c.call1((e.to_string(),)))
    {
        Ok(obj) => PyErr::from_value(obj),
        Err(err) => err,
    }
}

/// Extracts an argument; a wrong type is an `ArgumentError` that names the argument.
pub(crate) fn extract_arg<'a, 'py, T: FromPyObject<'a, 'py>>(
    obj: &'a Bound<'py, PyAny>,
    what: &str,
) -> Result<T, SvoError> {
    obj.extract::<T>()
        .map_err(|e| SvoError::InvalidArgument(format!("{what}: {}", Into::<PyErr>::into(e))))
}

fn panic_message(p: &Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_default()
}

/// The process's octree builder (and its voxelizer), created on first use.
pub(crate) fn builder() -> Result<Arc<Builder>, SvoError> {
    static SHARED: Mutex<Option<Arc<Builder>>> = Mutex::new(None);
    let mut slot = SHARED.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(b) = slot.as_ref() {
        return Ok(b.clone());
    }
    let b = Arc::new(Builder::new(Arc::new(Voxelizer::new(Context::shared()?))));
    *slot = Some(b.clone());
    Ok(b)
}

fn voxelizer() -> Result<Arc<Voxelizer>, SvoError> {
    Ok(builder()?.voxelizer().clone())
}

/// Runs GPU work with the GIL released, reporting progress to the optional Python callback. A
/// bug must not surface as PyO3's PanicException (a BaseException): it becomes GpuError.
pub(crate) fn run_detached<T: Send>(
    py: Python<'_>,
    progress: Option<Py<PyAny>>,
    work: impl FnOnce(&mut dyn FnMut(&str, f64)) -> Result<T, SvoError> + Send,
) -> PyResult<T> {
    let result = py.detach(|| {
        let mut report = |stage: &str, fraction: f64| {
            if let Some(cb) = &progress {
                Python::attach(|py| {
                    if let Err(e) = cb.call1(py, (stage, fraction)) {
                        e.print(py);
                    }
                });
            }
        };
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| work(&mut report)))
            .unwrap_or_else(|p| Err(SvoError::Gpu(format!("internal error in svo: {}", panic_message(&p)))))
    });
    result.map_err(|e| py_err(py, e))
}

pub(crate) fn mesh_from(
    vertices: &PyReadonlyArray2<'_, f32>,
    faces: &PyReadonlyArray2<'_, u32>,
    colors: &Option<PyReadonlyArray2<'_, u8>>,
) -> Result<Mesh, SvoError> {
    fn mesh_rows(what: &'static str) -> impl Fn(String) -> SvoError {
        move |e| SvoError::InvalidMesh(format!("{what} {e}"))
    }
    let colors = colors
        .as_ref()
        .map(|c| rows::<u8, 4>(c).map_err(mesh_rows("colors")))
        .transpose()?;
    Mesh::new(
        rows::<f32, 3>(vertices).map_err(mesh_rows("vertices"))?,
        rows::<u32, 3>(faces).map_err(mesh_rows("faces"))?,
        colors,
    )
}

fn timings_dict<'py>(py: Python<'py>, timings: &[(String, f64)]) -> PyResult<Bound<'py, PyDict>> {
    let t = PyDict::new(py);
    for (stage, ms) in timings {
        t.set_item(stage, ms)?;
    }
    Ok(t)
}

/// The adapter svo runs on, as a dict.
#[pyfunction]
fn device_info(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let v = py.detach(voxelizer).map_err(|e| py_err(py, e))?;
    let i = &v.context().info;
    let d = PyDict::new(py);
    d.set_item("name", &i.name)?;
    d.set_item("backend", &i.backend)?;
    d.set_item("driver", &i.driver)?;
    d.set_item("driver_info", &i.driver_info)?;
    d.set_item("device_type", &i.device_type)?;
    d.set_item("timestamps", i.timestamps)?;
    d.set_item("max_storage_binding", i.max_storage_binding)?;
    d.set_item("max_buffer_size", i.max_buffer_size)?;
    d.set_item("max_resolution", v.max_resolution())?;
    Ok(d)
}

/// The conservative mode's tolerance in voxels at a resolution (`svo_core::conservative_eps`).
#[pyfunction]
fn conservative_eps(resolution: u32) -> f32 {
    svo_core::conservative_eps(resolution)
}

/// The exact CPU reference of conservative voxelization (`svo_core::reference`): sorted unique
/// (K, 3) int64 coordinates of the voxels whose box, grown by `grow`, meets a triangle of
/// `tris` ((M, 3, 3) float64, voxel units).
#[pyfunction]
fn reference_voxels<'py>(
    py: Python<'py>,
    tris: PyReadonlyArray3<'py, f64>,
    resolution: u32,
    grow: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let shape = tris.shape().to_vec();
    let flat = match (shape[1..] == [3, 3], tris.as_slice()) {
        (true, Ok(flat)) => flat.to_vec(),
        _ => {
            let e = SvoError::InvalidArgument(format!("tris must be a contiguous (m, 3, 3) array, not {shape:?}"));
            return Err(py_err(py, e));
        }
    };
    let tris: Vec<svo_core::reference::Triangle> = flat
        .chunks_exact(9)
        .map(|c| std::array::from_fn(|v| std::array::from_fn(|a| c[3 * v + a])))
        .collect();
    let voxels = py.detach(|| svo_core::reference::conservative_voxels(&tris, resolution, grow));
    let k = voxels.len();
    let flat: Vec<i64> = voxels.iter().flatten().map(|&c| c as i64).collect();
    Ok(PyArray1::from_vec(py, flat).reshape([k, 3])?.into_any())
}

/// The wgpu objects alive, by kind (a leak check for long runs).
#[pyfunction]
fn gpu_objects(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let v = py.detach(voxelizer).map_err(|e| py_err(py, e))?;
    let d = PyDict::new(py);
    for (kind, n) in v.context().live_objects() {
        d.set_item(kind, n)?;
    }
    Ok(d)
}

/// The GPU context's development and test settings (`svo_core::gpu::Settings`), as a dict.
#[pyfunction]
fn settings(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let s = py.detach(voxelizer).map_err(|e| py_err(py, e))?.context().settings();
    let d = PyDict::new(py);
    d.set_item("fragment_limit", s.fragment_limit)?;
    d.set_item("small_triangle_pixels", s.small_triangle_pixels)?;
    d.set_item("node_page_tiles", s.node_page_tiles)?;
    d.set_item("brick_staging_bytes", s.brick_staging_bytes)?;
    d.set_item("shader_patch", s.shader_patch.as_deref())?;
    d.set_item("trace", s.trace)?;
    Ok(d)
}

/// Replaces the settings (every one: see `settings()`); work started afterwards follows them.
#[pyfunction]
#[pyo3(signature = (*, fragment_limit, small_triangle_pixels, node_page_tiles, brick_staging_bytes, shader_patch, trace))]
#[allow(clippy::too_many_arguments)]
fn set_settings(
    py: Python<'_>,
    fragment_limit: Option<u32>,
    small_triangle_pixels: Option<u32>,
    node_page_tiles: Option<u32>,
    brick_staging_bytes: Option<u64>,
    shader_patch: Option<String>,
    trace: bool,
) -> PyResult<()> {
    let s = svo_core::gpu::Settings {
        fragment_limit,
        small_triangle_pixels,
        node_page_tiles,
        brick_staging_bytes,
        shader_patch: shader_patch.map(|p| p.as_str().into()),
        trace,
    };
    run_detached(py, None, |_| voxelizer()?.context().set_settings(s))
}

/// The rows of an (n, N) array, or what is wrong with its shape ("must have shape ...") for the
/// caller to turn into the error its argument calls for.
fn rows<T: numpy::Element + Copy, const N: usize>(a: &PyReadonlyArray2<'_, T>) -> Result<Vec<[T; N]>, String> {
    let shape = a.shape();
    if shape[1] != N {
        return Err(format!("must have shape (n, {N}), not {shape:?}"));
    }
    let flat = a.as_slice().map_err(|_| "must be a contiguous array".to_string())?;
    Ok(flat.chunks_exact(N).map(|c| std::array::from_fn(|i| c[i])).collect())
}

/// `rows` of an argument that is not a mesh: a shape error is an `InvalidArgument`.
pub(crate) fn arg_rows<T: numpy::Element + Copy, const N: usize>(
    a: &PyReadonlyArray2<'_, T>,
    what: &str,
) -> Result<Vec<[T; N]>, SvoError> {
    rows(a).map_err(|e| SvoError::InvalidArgument(format!("{what} {e}")))
}

/// `svo.Mesh`, read by attribute: float32 vertices, uint32 faces, RGBA8 colours or None.
#[derive(FromPyObject)]
pub(crate) struct PyMesh<'py> {
    #[pyo3(attribute)]
    vertices: PyReadonlyArray2<'py, f32>,
    #[pyo3(attribute)]
    faces: PyReadonlyArray2<'py, u32>,
    #[pyo3(attribute)]
    colors: Option<PyReadonlyArray2<'py, u8>>,
    #[pyo3(attribute)]
    normals: Option<PyReadonlyArray2<'py, f32>>,
    #[pyo3(attribute)]
    uvs: Option<PyReadonlyArray2<'py, f32>>,
    #[pyo3(attribute)]
    uvs1: Option<PyReadonlyArray2<'py, f32>>,
    #[pyo3(attribute)]
    tangents: Option<PyReadonlyArray2<'py, f32>>,
    #[pyo3(attribute)]
    textures: Vec<render::PyTexture<'py>>,
    #[pyo3(attribute)]
    texture_index: Option<PyReadonlyArray1<'py, i32>>,
    #[pyo3(attribute)]
    alpha_cutoff: Option<PyReadonlyArray1<'py, f32>>,
}

/// An optional per-vertex attribute's rows.
fn attribute<const N: usize>(
    a: &Option<PyReadonlyArray2<'_, f32>>,
    what: &str,
) -> Result<Option<Vec<[f32; N]>>, SvoError> {
    a.as_ref()
        .map(|a| rows::<f32, N>(a).map_err(|e| SvoError::InvalidMesh(format!("{what} {e}"))))
        .transpose()
}

impl PyMesh<'_> {
    /// The core mesh, checked.
    pub(crate) fn core(&self) -> Result<Mesh, SvoError> {
        let mut mesh = mesh_from(&self.vertices, &self.faces, &self.colors)?;
        mesh.normals = attribute::<3>(&self.normals, "normals")?;
        mesh.uvs = [attribute::<2>(&self.uvs, "uvs")?, attribute::<2>(&self.uvs1, "uvs1")?];
        mesh.tangents = attribute::<4>(&self.tangents, "tangents")?;
        let mut cache = render::ImageCache::new();
        for t in &self.textures {
            mesh.textures.push(t.core(&mut cache)?.0);
        }
        if let Some(k) = &self.texture_index {
            let k = k
                .as_slice()
                .map_err(|_| SvoError::InvalidMesh("texture_index must be a contiguous array".into()))?;
            mesh.texture_of = Some(k.iter().map(|&i| if i < 0 { NO_TEXTURE } else { i as u32 }).collect());
        }
        if let Some(c) = &self.alpha_cutoff {
            let c = c
                .as_slice()
                .map_err(|_| SvoError::InvalidMesh("alpha_cutoff must be a contiguous array".into()))?;
            mesh.alpha_cutoff = Some(c.to_vec());
        }
        mesh.validate()?;
        Ok(mesh)
    }
}

/// `svo.Voxels`, read by attribute.
#[derive(FromPyObject)]
struct PyVoxels<'py> {
    #[pyo3(attribute)]
    coords: PyReadonlyArray2<'py, u32>,
    #[pyo3(attribute)]
    colors: PyReadonlyArray2<'py, u8>,
    #[pyo3(attribute)]
    normals: PyReadonlyArray2<'py, f32>,
    #[pyo3(attribute)]
    coverage: PyReadonlyArray1<'py, f32>,
    #[pyo3(attribute)]
    resolution: u32,
    #[pyo3(attribute)]
    origin: [f32; 3],
    #[pyo3(attribute)]
    size: f32,
}

/// Voxelizes a mesh (`svo.Mesh`); returns a dict of numpy arrays and metadata.
#[pyfunction]
#[pyo3(signature = (mesh, resolution, mode, origin=None, size=None, progress=None))]
fn voxelize<'py>(
    py: Python<'py>,
    mesh: Bound<'py, PyAny>,
    resolution: i64,
    mode: &str,
    origin: Option<[f32; 3]>,
    size: Option<f32>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let prepared = (|| -> Result<(Mesh, VoxelizeOptions), SvoError> {
        let mode: Mode = mode.parse()?;
        let resolution = u32::try_from(resolution).map_err(|_| {
            SvoError::InvalidArgument(format!("resolution must be a positive integer, not {resolution}"))
        })?;
        let opts = VoxelizeOptions {
            resolution,
            mode,
            origin,
            size,
        };
        Ok((extract_arg::<PyMesh>(&mesh, "mesh")?.core()?, opts))
    })();
    let (mesh, opts) = prepared.map_err(|e| py_err(py, e))?;
    let vox = run_detached(py, progress, |report| voxelizer()?.voxelize(&mesh, &opts, report))?;
    voxels_dict(py, vox)
}

/// `voxelize` of each mesh on its own grid, batched (`Voxelizer::voxelize_many`): per mesh its
/// voxels' dict, or its error (an `svo.SvoError`) in its place.
#[pyfunction]
#[pyo3(signature = (meshes, resolution, mode, progress=None))]
fn voxelize_many<'py>(
    py: Python<'py>,
    meshes: Vec<Bound<'py, PyAny>>,
    resolution: i64,
    mode: &str,
    progress: Option<Py<PyAny>>,
) -> PyResult<Vec<Bound<'py, PyAny>>> {
    let prepared = (|| -> Result<(u32, Mode), SvoError> {
        let mode: Mode = mode.parse()?;
        let resolution = u32::try_from(resolution).map_err(|_| {
            SvoError::InvalidArgument(format!("resolution must be a positive integer, not {resolution}"))
        })?;
        Ok((resolution, mode))
    })();
    let (resolution, mode) = prepared.map_err(|e| py_err(py, e))?;
    // A mesh that does not convert gets its error in its place; the rest are voxelized together.
    let mut results: Vec<Option<Result<svo_core::Voxels, SvoError>>> = Vec::new();
    let mut valid = Vec::new();
    for (i, m) in meshes.iter().enumerate() {
        match extract_arg::<PyMesh>(m, &format!("meshes[{i}]")).and_then(|m| m.core()) {
            Ok(mesh) => {
                valid.push(mesh);
                results.push(None);
            }
            Err(e) => results.push(Some(Err(e))),
        }
    }
    let done = run_detached(py, progress, |report| {
        Ok(voxelizer()?.voxelize_many(&valid, resolution, mode, report))
    })?;
    let mut done = done.into_iter();
    results
        .into_iter()
        .map(
            |r| match r.unwrap_or_else(|| done.next().expect("one result per valid mesh")) {
                Ok(v) => Ok(voxels_dict(py, v)?.into_any()),
                Err(e) => Ok(py_err(py, e).into_value(py).into_bound(py).into_any()),
            },
        )
        .collect()
}

/// A `Voxels`' arrays and grid as the dict `svo.Voxels` is made from.
fn voxels_dict(py: Python<'_>, vox: svo_core::Voxels) -> PyResult<Bound<'_, PyDict>> {
    let k = vox.len();
    let d = PyDict::new(py);
    // Rows become flat vectors without copying (same alignment), then numpy arrays that own them.
    d.set_item(
        "coords",
        PyArray1::from_vec(py, bytemuck::cast_vec::<[u32; 3], u32>(vox.coords)).reshape([k, 3])?,
    )?;
    d.set_item(
        "colors",
        PyArray1::from_vec(py, bytemuck::cast_vec::<[u8; 4], u8>(vox.colors)).reshape([k, 4])?,
    )?;
    d.set_item(
        "normals",
        PyArray1::from_vec(py, bytemuck::cast_vec::<[f32; 3], f32>(vox.normals)).reshape([k, 3])?,
    )?;
    d.set_item("coverage", PyArray1::from_vec(py, vox.coverage))?;
    d.set_item("resolution", vox.grid.resolution)?;
    d.set_item("origin", vox.grid.origin)?;
    d.set_item("size", vox.grid.size)?;
    d.set_item("fragments", vox.fragments)?;
    d.set_item("timings", timings_dict(py, &vox.timings)?)?;
    Ok(d)
}

/// (eye, target, up, vertical fov in degrees): the octree's default camera.
type CameraTuple = ([f32; 3], [f32; 3], [f32; 3], f32);

/// An octree held on the GPU (see `svo.Octree`).
#[pyclass(name = "Octree", module = "svo._svo", frozen)]
pub(crate) struct PyOctree {
    pub(crate) inner: Octree,
}

fn coords_array(py: Python<'_>, c: Vec<[u32; 3]>) -> PyResult<Bound<'_, PyAny>> {
    let k = c.len();
    Ok(PyArray1::from_vec(py, bytemuck::cast_vec::<[u32; 3], u32>(c))
        .reshape([k, 3])?
        .into_any())
}

#[pymethods]
impl PyOctree {
    #[getter]
    fn levels(&self) -> u32 {
        self.inner.levels
    }
    #[getter]
    fn origin(&self) -> [f32; 3] {
        self.inner.grid.origin
    }
    #[getter]
    fn size(&self) -> f32 {
        self.inner.grid.size
    }
    #[getter]
    fn level_nodes(&self) -> Vec<u64> {
        self.inner.level_nodes.clone()
    }
    #[getter]
    fn tile_count(&self) -> u32 {
        self.inner.tile_count()
    }
    #[getter]
    fn brick_count(&self) -> u64 {
        self.inner.brick_count()
    }
    #[getter]
    fn memory_bytes(&self) -> u64 {
        self.inner.memory_bytes()
    }
    #[getter]
    fn fragments(&self) -> u64 {
        self.inner.fragments
    }
    #[getter]
    fn timings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        timings_dict(py, &self.inner.timings)
    }
    /// Occupied node coordinates of every level, as a list of (K, 3) uint32 arrays.
    fn level_coords<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyAny>>> {
        let levels = run_detached(py, None, |_| self.inner.all_level_coords())?;
        levels.into_iter().map(|c| coords_array(py, c)).collect()
    }
    /// (P, 4) float32 premultiplied RGBA at world points.
    fn sample<'py>(
        &self,
        py: Python<'py>,
        points: PyReadonlyArray2<'py, f32>,
        lod: f32,
    ) -> PyResult<Bound<'py, PyAny>> {
        let pts = arg_rows::<f32, 3>(&points, "points").map_err(|e| py_err(py, e))?;
        let v = run_detached(py, None, |_| self.inner.sample(&pts, lod))?;
        let k = v.len();
        Ok(PyArray1::from_vec(py, bytemuck::cast_vec::<[f32; 4], f32>(v))
            .reshape([k, 4])?
            .into_any())
    }
    /// The brick texture as a (D, H, W, 4) uint8 array (z, y, x).
    fn bricks<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = run_detached(py, None, |_| self.inner.read_bricks())?;
        let [w, h, d] = self.inner.layout().extent();
        Ok(PyArray1::from_vec(py, v)
            .reshape([d as usize, h as usize, w as usize, 4])?
            .into_any())
    }
    /// The node pool's words, (tiles, 8) uint32.
    fn nodes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = run_detached(py, None, |_| self.inner.read_nodes())?;
        let k = v.len() / 8;
        Ok(PyArray1::from_vec(py, v).reshape([k, 8])?.into_any())
    }
    /// The default camera: (eye, target, up, fov_y).
    fn default_camera(&self, py: Python<'_>) -> PyResult<CameraTuple> {
        let c = run_detached(py, None, |_| self.inner.framing_camera())?;
        Ok((c.eye, c.target, c.up, c.fov_y))
    }
    /// Ray-casts the octree's nodes of `level` (None: the leaves): (height, width, 4) float32,
    /// linear RGB and hit mask.
    #[pyo3(signature = (width, height, camera, level=None))]
    fn render_voxels<'py>(
        &self,
        py: Python<'py>,
        width: u32,
        height: u32,
        camera: Bound<'py, PyAny>,
        level: Option<u32>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let cam = extract_arg::<render::PyCamera>(&camera, "camera")
            .map_err(|e| py_err(py, e))?
            .core();
        let level = level.unwrap_or(self.inner.levels);
        let v = run_detached(py, None, |_| self.inner.render_level(width, height, &cam, level))?;
        Ok(PyArray1::from_vec(py, bytemuck::cast_vec::<[f32; 4], f32>(v))
            .reshape([height as usize, width as usize, 4])?
            .into_any())
    }
    fn save(&self, py: Python<'_>, path: std::path::PathBuf) -> PyResult<()> {
        run_detached(py, None, |_| self.inner.save(&path))
    }
}

/// Builds an octree of 2^levels voxels a side of a mesh (`svo.Mesh`) on the GPU.
#[pyfunction]
#[pyo3(signature = (mesh, levels, mode, origin=None, size=None, progress=None))]
fn build_octree<'py>(
    py: Python<'py>,
    mesh: Bound<'py, PyAny>,
    levels: i64,
    mode: &str,
    origin: Option<[f32; 3]>,
    size: Option<f32>,
    progress: Option<Py<PyAny>>,
) -> PyResult<PyOctree> {
    let prepared = (|| -> Result<(Mesh, OctreeOptions), SvoError> {
        let mode: Mode = mode.parse()?;
        let levels = u32::try_from(levels)
            .map_err(|_| SvoError::InvalidArgument(format!("levels must be a positive integer, not {levels}")))?;
        let opts = OctreeOptions {
            levels,
            mode,
            origin,
            size,
            keep_leaves: false,
        };
        Ok((extract_arg::<PyMesh>(&mesh, "mesh")?.core()?, opts))
    })();
    let (mesh, opts) = prepared.map_err(|e| py_err(py, e))?;
    let inner = run_detached(py, progress, |report| builder()?.build(&mesh, &opts, report))?;
    Ok(PyOctree { inner })
}

/// Builds an octree from voxels (`svo.Voxels`: one fragment per voxel) of a 2^levels grid.
#[pyfunction]
fn build_octree_from_voxels<'py>(py: Python<'py>, voxels: Bound<'py, PyAny>, levels: i64) -> PyResult<PyOctree> {
    let prepared = (|| -> Result<(Voxels, u32), SvoError> {
        let levels = u32::try_from(levels)
            .map_err(|_| SvoError::InvalidArgument(format!("levels must be a positive integer, not {levels}")))?;
        let v = extract_arg::<PyVoxels>(&voxels, "voxels")?;
        let voxels = Voxels {
            coords: arg_rows::<u32, 3>(&v.coords, "coords")?,
            colors: arg_rows::<u8, 4>(&v.colors, "colors")?,
            normals: arg_rows::<f32, 3>(&v.normals, "normals")?,
            coverage: v
                .coverage
                .as_slice()
                .map_err(|_| SvoError::InvalidArgument("coverage must be a contiguous array".into()))?
                .to_vec(),
            grid: Grid {
                origin: v.origin,
                size: v.size,
                resolution: v.resolution,
            },
            ..Voxels::default()
        };
        Ok((voxels, levels))
    })();
    let (voxels, levels) = prepared.map_err(|e| py_err(py, e))?;
    let inner = run_detached(py, None, |_| builder()?.build_from_voxels(&voxels, levels))?;
    Ok(PyOctree { inner })
}

/// Frees the GPU scratch pools kept from the last build for the next one.
#[pyfunction]
fn release_scratch(py: Python<'_>) -> PyResult<()> {
    run_detached(py, None, |_| {
        voxelizer()?.release_scratch();
        Ok(())
    })
}

/// Numpy images already made, by the image they copy (textures sharing one image share one).
pub(crate) type NumpyImages<'py> = std::collections::HashMap<*const svo_core::render::Image, Bound<'py, PyAny>>;

/// The keywords of `svo.Texture` for `t` read at `uv_set` through `transform`.
pub(crate) fn texture_keywords<'py>(
    py: Python<'py>,
    t: &svo_core::render::Texture,
    uv_set: u32,
    transform: [[f32; 3]; 2],
    images: &mut NumpyImages<'py>,
) -> PyResult<Bound<'py, PyDict>> {
    let image = match images.get(&Arc::as_ptr(&t.image)) {
        Some(i) => i.clone(),
        None => {
            let (w, h) = (t.image.width as usize, t.image.height as usize);
            let a = PyArray1::from_vec(py, t.image.pixels.clone())
                .reshape([h, w, 4])?
                .into_any();
            images.insert(Arc::as_ptr(&t.image), a.clone());
            a
        }
    };
    let (wrap, mag, min, mips) = t.sampler.names();
    let d = PyDict::new(py);
    d.set_item("image", image)?;
    d.set_item("wrap", (wrap[0], wrap[1]))?;
    d.set_item("mag_filter", mag)?;
    d.set_item("min_filter", min)?;
    d.set_item("mipmaps", mips)?;
    d.set_item("uv_set", uv_set)?;
    if transform != svo_core::render::TextureSlot::IDENTITY {
        let rows: Vec<f64> = transform.concat().iter().map(|&v| v as f64).collect();
        d.set_item("transform", PyArray1::from_vec(py, rows).reshape([2, 3])?)?;
    }
    Ok(d)
}

/// The keywords of `svo.Mesh` for `mesh` (numpy arrays; None where it lacks an attribute).
pub(crate) fn mesh_keywords<'py>(
    py: Python<'py>,
    mesh: Mesh,
    images: &mut NumpyImages<'py>,
) -> PyResult<Bound<'py, PyDict>> {
    fn rows<'py, const N: usize, T: numpy::Element + Copy>(
        py: Python<'py>,
        v: Option<Vec<[T; N]>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        Ok(match v {
            Some(v) => {
                let n = v.len();
                PyArray1::from_vec(py, v.concat()).reshape([n, N])?.into_any()
            }
            None => py.None().into_bound(py),
        })
    }
    let d = PyDict::new(py);
    let [uvs, uvs1] = mesh.uvs;
    d.set_item("vertices", rows(py, Some(mesh.positions))?)?;
    d.set_item("faces", rows(py, Some(mesh.triangles))?)?;
    d.set_item("colors", rows(py, mesh.colors)?)?;
    d.set_item("normals", rows(py, mesh.normals)?)?;
    d.set_item("uvs", rows(py, uvs)?)?;
    d.set_item("uvs1", rows(py, uvs1)?)?;
    d.set_item("tangents", rows(py, mesh.tangents)?)?;
    let textures = pyo3::types::PyList::empty(py);
    for t in &mesh.textures {
        textures.append(texture_keywords(
            py,
            t,
            0,
            svo_core::render::TextureSlot::IDENTITY,
            images,
        )?)?;
    }
    d.set_item("textures", textures)?;
    if let Some(k) = mesh.texture_of {
        let k: Vec<i32> = k.iter().map(|&i| if i == NO_TEXTURE { -1 } else { i as i32 }).collect();
        d.set_item("texture_index", PyArray1::from_vec(py, k))?;
    }
    if let Some(c) = mesh.alpha_cutoff {
        d.set_item("alpha_cutoff", PyArray1::from_vec(py, c))?;
    }
    Ok(d)
}

/// Loads a glTF / GLB file with the Rust loader: `svo.Mesh`'s keywords (textures as
/// `svo.Texture`'s).
#[pyfunction]
fn load_gltf<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let mesh = py.detach(|| svo_core::load_gltf(&path)).map_err(|e| py_err(py, e))?;
    mesh_keywords(py, mesh, &mut NumpyImages::new())
}

/// Loads a Wavefront OBJ (+ MTL) file with the Rust loader: `svo.Mesh`'s keywords.
#[pyfunction]
fn load_obj<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let mesh = py.detach(|| svo_core::load_obj(&path)).map_err(|e| py_err(py, e))?;
    mesh_keywords(py, mesh, &mut NumpyImages::new())
}

/// Writes an (H, W, 3|4) uint8 image as PNG.
#[pyfunction]
fn write_png(py: Python<'_>, image: PyReadonlyArray3<'_, u8>, path: std::path::PathBuf) -> PyResult<()> {
    let shape = image.shape().to_vec();
    let color = match shape[2] {
        3 => image::ExtendedColorType::Rgb8,
        4 => image::ExtendedColorType::Rgba8,
        _ => {
            return Err(py_err(
                py,
                SvoError::InvalidArgument(format!("image must be (H, W, 3|4), not {shape:?}")),
            ))
        }
    };
    let data = image
        .as_slice()
        .map_err(|_| py_err(py, SvoError::InvalidArgument("image must be contiguous".into())))?
        .to_vec();
    py.detach(|| image::save_buffer(&path, &data, shape[1] as u32, shape[0] as u32, color))
        .map_err(|e| py_err(py, SvoError::io(&path, e)))
}

#[pymodule]
fn _svo(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(device_info, m)?)?;
    m.add_function(wrap_pyfunction!(gpu_objects, m)?)?;
    m.add_function(wrap_pyfunction!(conservative_eps, m)?)?;
    m.add_function(wrap_pyfunction!(reference_voxels, m)?)?;
    m.add_function(wrap_pyfunction!(settings, m)?)?;
    m.add_function(wrap_pyfunction!(set_settings, m)?)?;
    m.add_function(wrap_pyfunction!(voxelize, m)?)?;
    m.add_function(wrap_pyfunction!(voxelize_many, m)?)?;
    m.add_function(wrap_pyfunction!(load_gltf, m)?)?;
    m.add_function(wrap_pyfunction!(load_obj, m)?)?;
    m.add_function(wrap_pyfunction!(write_png, m)?)?;
    m.add_function(wrap_pyfunction!(build_octree, m)?)?;
    m.add_function(wrap_pyfunction!(tiles::load_octree, m)?)?;
    m.add_function(wrap_pyfunction!(tiles::build_octree_tiled, m)?)?;
    m.add_function(wrap_pyfunction!(tiles::tile_plan, m)?)?;
    m.add_function(wrap_pyfunction!(render::build_scene_tiled, m)?)?;
    m.add_function(wrap_pyfunction!(tiles::tile_levels_for, m)?)?;
    m.add_function(wrap_pyfunction!(tiles::build_tile, m)?)?;
    m.add_function(wrap_pyfunction!(tiles::octree_info, m)?)?;
    m.add_function(wrap_pyfunction!(build_octree_from_voxels, m)?)?;
    m.add_function(wrap_pyfunction!(release_scratch, m)?)?;
    m.add_function(wrap_pyfunction!(render::load_scene, m)?)?;
    m.add_function(wrap_pyfunction!(render::write_exr, m)?)?;
    m.add_function(wrap_pyfunction!(render::check_material, m)?)?;
    m.add_function(wrap_pyfunction!(render::check_light, m)?)?;
    m.add_function(wrap_pyfunction!(render::check_environment, m)?)?;
    m.add_function(wrap_pyfunction!(render::check_camera, m)?)?;
    m.add_function(wrap_pyfunction!(render::check_transform, m)?)?;
    m.add_function(wrap_pyfunction!(render::check_pose, m)?)?;
    m.add("RENDER_DEFAULTS", render::render_defaults(m.py())?)?;
    let kinds: Vec<&str> = svo_core::LightKind::NAMES.iter().map(|(n, _)| *n).collect();
    m.add("LIGHT_KINDS", kinds)?;
    m.add("GLTF_EXTENSIONS", svo_core::GLTF_EXTENSIONS.to_vec())?;
    m.add_class::<PyOctree>()?;
    m.add_class::<tiles::PyTiledWriter>()?;
    m.add_class::<render::PyRenderer>()?;
    m.add_class::<render::PyAnimations>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // The names the renderer takes, from the core, so that Python validates against the same list.
    m.add("OUTPUTS", svo_core::render::OUTPUTS.to_vec())?;
    let filters: Vec<&str> = svo_core::RadianceFilter::NAMES.iter().map(|(n, _)| *n).collect();
    m.add("RADIANCE_FILTERS", filters)?;
    Ok(())
}
