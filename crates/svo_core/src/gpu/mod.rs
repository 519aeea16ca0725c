//! The headless GPU context: adapter choice, device with captured errors, read-back helpers.

mod growable;
mod layouts;
mod pass;
mod profiler;
mod settings;
pub(crate) mod textures;

pub use growable::{grown_capacity, Growable};
pub use layouts::Reflection;
pub use pass::{bind, compute_pass, Size};
pub use profiler::Profiler;
pub use settings::Settings;

use crate::error::{Result, SvoError};
use std::sync::{Arc, Mutex, OnceLock, RwLock};

/// What the adapter is, as reported by wgpu.
#[derive(Clone, Debug)]
pub struct DeviceInfo {
    pub name: String,
    pub backend: String,
    pub driver: String,
    pub driver_info: String,
    pub device_type: String,
    pub timestamps: bool,
    pub max_storage_binding: u64,
    pub max_buffer_size: u64,
    pub max_texture_2d: u32,
}

/// A wgpu device and queue. wgpu reports errors through a callback that would panic by default;
/// here they are collected and turned into `SvoError::Gpu` / `OutOfMemory` by [`Context::check`].
pub struct Context {
    /// The instance and adapter the device came from (windows' surfaces are made with them).
    pub(crate) instance: wgpu::Instance,
    pub(crate) adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: DeviceInfo,
    pub limits: wgpu::Limits,
    downlevel: wgpu::DownlevelFlags,
    settings: RwLock<Settings>,
    /// Node tiles a page of the node pool holds (fixed: pipelines are specialised on it).
    page_tiles: u32,
    errors: Arc<Mutex<Vec<wgpu::Error>>>,
    layouts: layouts::LayoutCache,
}

const INSTALL_HINT: &str = "install a Vulkan driver (on Debian: apt-get install mesa-vulkan-drivers \
     libvulkan1 for the lavapipe software renderer), or choose another adapter with \
     WGPU_BACKEND / WGPU_ADAPTER_NAME";

impl Context {
    /// Creates a context on the adapter named by `WGPU_ADAPTER_NAME` (a case-insensitive
    /// substring) among the backends in `WGPU_BACKEND` (default: Vulkan), else the first one,
    /// preferring a real GPU.
    pub fn new() -> Result<Context> {
        let backends = wgpu::Backends::from_env().unwrap_or(wgpu::Backends::VULKAN);
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = backends;
        let instance = wgpu::Instance::new(desc);
        let adapters = pollster::block_on(instance.enumerate_adapters(backends));
        if adapters.is_empty() {
            return Err(SvoError::Device(format!(
                "no GPU adapter found for backends {backends:?}: {INSTALL_HINT}"
            )));
        }
        let wanted = std::env::var("WGPU_ADAPTER_NAME").ok().map(|s| s.to_lowercase());
        let rank = |a: &wgpu::Adapter| match a.get_info().device_type {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu => 2,
            wgpu::DeviceType::Cpu => 3,
            wgpu::DeviceType::Other => 4,
        };
        let adapter = match &wanted {
            Some(name) => adapters
                .into_iter()
                .find(|a| a.get_info().name.to_lowercase().contains(name))
                .ok_or_else(|| SvoError::Device(format!("no adapter name contains WGPU_ADAPTER_NAME={name:?}")))?,
            None => adapters.into_iter().min_by_key(rank).expect("non-empty"),
        };
        Self::from_adapter(instance, adapter, Settings::from_env()?)
    }

    fn from_adapter(instance: wgpu::Instance, adapter: wgpu::Adapter, settings: Settings) -> Result<Context> {
        let ainfo = adapter.get_info();
        let alimits = adapter.limits();
        let afeatures = adapter.features();
        let timestamps = afeatures.contains(wgpu::Features::TIMESTAMP_QUERY);
        let mut features = wgpu::Features::empty();
        if timestamps {
            features |= wgpu::Features::TIMESTAMP_QUERY;
        }
        // Ask for everything the adapter has: pools and fragment lists are sized from it.
        let limits = alimits.clone();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("svo"),
            required_features: features,
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| SvoError::Device(format!("cannot open the adapter {:?}: {e}", ainfo.name)))?;
        let errors = Arc::new(Mutex::new(Vec::new()));
        let sink = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e| {
            sink.lock().unwrap_or_else(|p| p.into_inner()).push(e)
        }));
        let info = DeviceInfo {
            name: ainfo.name.clone(),
            backend: format!("{:?}", ainfo.backend).to_lowercase(),
            driver: ainfo.driver.clone(),
            driver_info: ainfo.driver_info.clone(),
            device_type: format!("{:?}", ainfo.device_type),
            timestamps,
            max_storage_binding: limits.max_storage_buffer_binding_size,
            max_buffer_size: limits.max_buffer_size,
            max_texture_2d: limits.max_texture_dimension_2d,
        };
        let binding = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
        let page_tiles = page_tiles(binding, settings.node_page_tiles);
        Ok(Context {
            instance,
            adapter: adapter.clone(),
            device,
            queue,
            info,
            limits,
            downlevel: adapter.get_downlevel_capabilities().flags,
            settings: RwLock::new(settings),
            page_tiles,
            errors,
            layouts: Default::default(),
        })
    }

    /// The process-wide context, created on first use.
    pub fn shared() -> Result<Arc<Context>> {
        static SHARED: OnceLock<std::result::Result<Arc<Context>, String>> = OnceLock::new();
        SHARED
            .get_or_init(|| Context::new().map(Arc::new).map_err(|e| e.to_string()))
            .clone()
            .map_err(SvoError::Device)
    }

    /// Waits for all submitted work, then turns any error wgpu reported into an `SvoError`.
    pub fn check(&self) -> Result<()> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| SvoError::Gpu(format!("device poll failed: {e}")))?;
        let first = {
            let mut errs = self.errors.lock().unwrap_or_else(|p| p.into_inner());
            let first = errs.drain(..).next();
            first
        };
        match first {
            None => Ok(()),
            Some(wgpu::Error::OutOfMemory { .. }) => Err(SvoError::OutOfMemory(
                "the GPU ran out of memory: lower the resolution".into(),
            )),
            Some(e) => Err(SvoError::Gpu(e.to_string())),
        }
    }

    /// The wgpu objects alive on this context's instance, by kind (wgpu-core's registries): what a
    /// long run checks to see that its calls release what they make.
    pub fn live_objects(&self) -> Vec<(&'static str, usize)> {
        let Some(report) = self.instance.generate_report() else {
            return Vec::new();
        };
        let h = &report.hub;
        [
            ("buffers", &h.buffers),
            ("textures", &h.textures),
            ("texture_views", &h.texture_views),
            ("samplers", &h.samplers),
            ("bind_groups", &h.bind_groups),
            ("bind_group_layouts", &h.bind_group_layouts),
            ("pipeline_layouts", &h.pipeline_layouts),
            ("shader_modules", &h.shader_modules),
            ("compute_pipelines", &h.compute_pipelines),
            ("render_pipelines", &h.render_pipelines),
            ("query_sets", &h.query_sets),
            ("command_buffers", &h.command_buffers),
        ]
        .into_iter()
        .map(|(name, r)| (name, r.num_kept_from_user))
        .collect()
    }

    /// What the adapter supports beyond WebGPU's baseline (shader validation follows it).
    pub fn downlevel_flags(&self) -> wgpu::DownlevelFlags {
        self.downlevel
    }

    /// Bytes one storage binding may hold (and one buffer).
    pub fn max_binding(&self) -> u64 {
        self.limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size)
    }

    /// Node tiles in one page of the node pool: the most one storage binding holds (a power of
    /// two, at most 2^26), or fewer where [`Settings::node_page_tiles`] says (tests page small
    /// trees so).
    pub fn node_page_tiles(&self) -> u32 {
        self.page_tiles
    }

    /// The context's current settings.
    pub fn settings(&self) -> Settings {
        self.settings.read().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// Replaces the settings; work started after this call follows them. The node page size is
    /// fixed when the context is made: a different one is refused and nothing changes.
    pub fn set_settings(&self, settings: Settings) -> Result<()> {
        let mut current = self.settings.write().unwrap_or_else(|p| p.into_inner());
        if settings.node_page_tiles != current.node_page_tiles {
            return Err(SvoError::InvalidArgument(
                "node_page_tiles is fixed when the GPU context is made: set SVO_NODE_PAGE_TILES before \
                 the process first uses the GPU"
                    .into(),
            ));
        }
        *current = settings;
        Ok(())
    }

    /// With [`Settings::trace`], prints wall-clock milliseconds since `start` at a named step.
    pub fn trace(&self, start: std::time::Instant, what: &str) {
        if self.settings.read().unwrap_or_else(|p| p.into_inner()).trace {
            eprintln!("svo trace: {:9.2} ms  {what}", start.elapsed().as_secs_f64() * 1e3);
        }
    }

    /// Creates a buffer, refusing sizes beyond the device's limits with `OutOfMemory`.
    pub fn buffer(&self, label: &str, size: u64, usage: wgpu::BufferUsages) -> Result<wgpu::Buffer> {
        let size = size.max(16).next_multiple_of(16);
        if size > self.limits.max_buffer_size {
            return Err(SvoError::OutOfMemory(format!(
                "{label} needs {size} bytes, more than this device's largest buffer ({} bytes): lower the resolution",
                self.limits.max_buffer_size
            )));
        }
        if usage.contains(wgpu::BufferUsages::STORAGE) && size > self.limits.max_storage_buffer_binding_size {
            return Err(SvoError::OutOfMemory(format!(
                "{label} needs {size} bytes, more than this device binds at once ({} bytes): lower the resolution",
                self.limits.max_storage_buffer_binding_size
            )));
        }
        Ok(self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage,
            mapped_at_creation: false,
        }))
    }

    /// A `w` x `h` 2D texture of one level.
    pub fn texture_2d(
        &self,
        label: &str,
        w: u32,
        h: u32,
        format: wgpu::TextureFormat,
        usage: wgpu::TextureUsages,
    ) -> wgpu::Texture {
        self.device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size: wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            view_formats: &[],
        })
    }

    /// A storage buffer initialised with `data`.
    pub fn storage_with(&self, label: &str, data: &[u8], extra: wgpu::BufferUsages) -> Result<wgpu::Buffer> {
        let buf = self.buffer(
            label,
            data.len() as u64,
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | extra,
        )?;
        self.queue.write_buffer(&buf, 0, data);
        Ok(buf)
    }

    /// Maps an already filled MAP_READ buffer and copies out its first `size` bytes.
    pub fn map_read(&self, staging: &wgpu::Buffer, size: u64) -> Result<Vec<u8>> {
        self.map_read_with(staging, |bytes| bytes[..size as usize].to_vec())
    }

    /// Copies the first bytes of buffers (`(buffer, bytes)` each, multiples of 4) into one
    /// staging buffer after what `enc` recorded, submits it, and reads each part back as `T`s.
    pub fn read_after<T: bytemuck::Pod>(
        &self,
        mut enc: wgpu::CommandEncoder,
        label: &str,
        parts: &[(&wgpu::Buffer, u64)],
    ) -> Result<Vec<Vec<T>>> {
        let total: u64 = parts.iter().map(|p| p.1).sum();
        let staging = self.buffer(
            label,
            total,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        )?;
        let mut at = 0;
        for &(buf, bytes) in parts {
            if bytes > 0 {
                enc.copy_buffer_to_buffer(buf, 0, &staging, at, bytes);
            }
            at += bytes;
        }
        self.queue.submit([enc.finish()]);
        self.map_read_with(&staging, |b| {
            let mut at = 0usize;
            parts
                .iter()
                .map(|&(_, bytes)| {
                    let v = bytemuck::pod_collect_to_vec(&b[at..at + bytes as usize]);
                    at += bytes as usize;
                    v
                })
                .collect()
        })
    }

    /// [`Context::read_after`] with nothing recorded before the copies.
    pub fn read_back<T: bytemuck::Pod>(&self, label: &str, parts: &[(&wgpu::Buffer, u64)]) -> Result<Vec<Vec<T>>> {
        self.read_after(self.device.create_command_encoder(&Default::default()), label, parts)
    }

    /// Maps an already filled MAP_READ buffer (waiting for the GPU) and lets `f` read it in place.
    pub fn map_read_with<T>(&self, staging: &wgpu::Buffer, f: impl FnOnce(&[u8]) -> T) -> Result<T> {
        let (tx, rx) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        self.check()?;
        rx.recv()
            .map_err(|_| SvoError::Gpu("buffer map callback was dropped".into()))?
            .map_err(|e| SvoError::Gpu(format!("buffer map failed: {e}")))?;
        let out = {
            let view = staging
                .get_mapped_range(..)
                .map_err(|e| SvoError::Gpu(format!("buffer map failed: {e}")))?;
            f(&view)
        };
        staging.unmap();
        Ok(out)
    }
}

/// Node tiles a page holds: a power of two of at most 32-byte tiles one binding of `binding`
/// bytes holds (at most 2^26), no more than `wanted` (at least 64) where given.
fn page_tiles(binding: u64, wanted: Option<u32>) -> u32 {
    let device = 1u32 << (63 - (binding / 32).max(1).leading_zeros()).min(26);
    wanted.map_or(device, |w| w.clamp(64, device).next_power_of_two().min(device))
}

/// Workgroup counts for `n` invocations of 256-wide workgroups, folded into 2-D past 65535.
pub fn workgroups(n: u32) -> (u32, u32) {
    let groups = n.div_ceil(256);
    let x = groups.min(65535);
    if x == 0 {
        return (0, 0);
    }
    (x, groups.div_ceil(x))
}
