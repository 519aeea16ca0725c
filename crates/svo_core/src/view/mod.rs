//! The interactive viewer: a renderer's frames in a window (winit, X11), presented through a wgpu
//! surface of the renderer's own device by `shaders/view_blit.wgsl`, which reads each frame where
//! the camera pass left it on the GPU (no read-back). The mouse orbits (left drag), pans (middle or
//! shift + left drag), looks around (right drag) and zooms (wheel); W/S, A/D and Q/E fly forward
//! and back, left and right, down and up; F resets the view, C steps through the scene's cameras,
//! keys 1-8 pick the output (color, direct, indirect diffuse, indirect specular, ao, albedo,
//! normal, and the octree's voxels ray-cast, at the level the `[` and `]` keys choose), H shows and
//! hides the overlay panel, - and = build the octree with one level fewer or more, a left drag with
//! L held moves the selected light (a point or spot light under the cursor, in the view's plane
//! through it; a directional light turns), P writes a screenshot (PNG: what the window shows; EXR:
//! the output's linear values), Space plays and pauses the scene's animations and the arrow keys
//! step them. While the view moves under the mouse or keys, frames are rendered at half the
//! window's size (a quarter of the pixels), their indirect light at twice the indirect step, and
//! shown enlarged; once it rests, full frames follow, each jittered to its own cell of a k x k
//! grid within the pixel and added to a sum the window shows the mean of, until k x k samples a
//! pixel make the supersampled image (`svo render --supersample k`'s). The window's title shows
//! the frame time and the samples summed, and the overlay panel (`overlay`, H shows and hides
//! it) the passes' GPU times, the memory, the adapter and controls for the samples at rest, the
//! output, the animations, the lights and the renderer's settings (cones, filter, bounces,
//! octree levels).
//! A scripted run presents `frames` frames (turning the
//! view by `spin` degrees before each, where asked), writes what the last one showed and closes;
//! the frames rendered and their mean time go to stderr.

use crate::camera::Camera;
use crate::error::{Result, SvoError};
use crate::gpu::Context;
use crate::render::{write_exr, Light, LightKind, RenderOptions, Renderer, OUTPUTS};
use crate::shaders;
use glam::Vec3;
use overlay::{Controls, Overlay, Stats};
use std::path::PathBuf;
use std::sync::Arc;
use winit::application::ApplicationHandler;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, EventLoop};
use winit::keyboard::{Key, ModifiersState, NamedKey};
use winit::window::{Window, WindowId};

mod overlay;

/// What a viewer shows and for how long.
#[derive(Clone, Debug)]
pub struct ViewOptions {
    pub width: u32,
    pub height: u32,
    /// The first view (and F's).
    pub camera: Camera,
    /// Present this many frames, then close (None: until the window is closed).
    pub frames: Option<u32>,
    /// Where a scripted run writes its last frame, and the P key the one shown (`.png`: as the
    /// window shows it, tone-mapped; `.exr`: the output's linear values). P without one writes
    /// `svo-view.png` in the working folder.
    pub screenshot: Option<PathBuf>,
    /// The output shown first (one of `VIEW_OUTPUTS`: the renderer's, or "voxels", the octree's
    /// nodes at a chosen level ray-cast).
    pub output: String,
    /// Turn the view this many degrees about its target before each frame (0: still): a
    /// scripted run then renders every frame it presents.
    pub spin: f32,
    /// The spin's turns count as a drag's: its frames are rendered as while the view moves (half
    /// size, a wider indirect step), which times the moving frames in a scripted run.
    pub moving: bool,
    /// Show the overlay panel at the start (None: in interactive runs, not in scripted ones,
    /// whose screenshots are then the renderer's frame alone).
    pub overlay: Option<bool>,
    /// Once the view rests, frames accumulate toward this many samples a pixel: k x k frames
    /// (k from 1 to 8), each jittered to its own place of a k x k grid within the pixel, make
    /// the image of `svo render --supersample k` (None: 16 in interactive runs, 1 in scripted
    /// ones, whose frames are then `svo render`'s).
    pub samples: Option<u32>,
}

/// The most frames at rest accumulate (8 x 8 jitters a pixel).
pub const MAX_SAMPLES: u32 = 64;

/// The jitter of the `i`th of `samples` (k x k) frames accumulated: the centre of one cell of a
/// k x k grid over the pixel, in pixels from its centre. The cells come in a stride coprime to
/// their count, near its golden section, so that the first few spread across the pixel.
fn jitter(i: u32, samples: u32) -> [f32; 2] {
    let k = samples.isqrt().max(1);
    let n = k * k;
    let gcd = |mut a: u32, mut b: u32| {
        while b != 0 {
            (a, b) = (b, a % b);
        }
        a
    };
    let stride = ((n as f32 * 0.618).round() as u32..=n)
        .find(|&s| gcd(s, n) == 1)
        .unwrap_or(1);
    let cell = (i % n) * stride % n;
    let at = |c: u32| (c as f32 + 0.5) / k as f32 - 0.5;
    [at(cell % k), at(cell / k)]
}

fn is_exr(path: &std::path::Path) -> bool {
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("exr"))
}

/// Whether a display is there to open a window on (X11's `DISPLAY`, or `WAYLAND_DISPLAY` for
/// XWayland).
fn check_display() -> Result<()> {
    let set = |v: &str| std::env::var_os(v).is_some_and(|s| !s.is_empty());
    if set("DISPLAY") || set("WAYLAND_DISPLAY") {
        return Ok(());
    }
    Err(SvoError::Device(
        "no display to open a window on: set DISPLAY (or WAYLAND_DISPLAY), run under Xvfb, or use `svo render` for images"
            .into(),
    ))
}

/// Opens the window and runs until it closes (or the scripted frames are done).
pub fn view(renderer: &mut Renderer, opts: &ViewOptions) -> Result<()> {
    check_display()?;
    if !VIEW_OUTPUTS.contains(&opts.output.as_str()) {
        return Err(SvoError::InvalidArgument(format!(
            "output must be one of {}, not {:?}",
            VIEW_OUTPUTS.join(", "),
            opts.output
        )));
    }
    if let Some(n) = opts
        .samples
        .filter(|&n| n == 0 || n > MAX_SAMPLES || n.isqrt().pow(2) != n)
    {
        return Err(SvoError::InvalidArgument(format!(
            "samples a pixel must be a square number from 1 to {MAX_SAMPLES} (k x k jittered frames), not {n}"
        )));
    }
    if opts.width == 0 || opts.height == 0 {
        return Err(SvoError::InvalidArgument(
            "the window needs a size of at least 1x1".into(),
        ));
    }
    opts.camera.basis()?;
    use winit::platform::x11::EventLoopBuilderExtX11;
    let event_loop = EventLoop::builder().with_any_thread(true).build().map_err(|e| {
        SvoError::Device(format!(
            "cannot open a window ({e}): check DISPLAY, or use `svo render`; a process opens one viewer"
        ))
    })?;
    let lights = user_lights(renderer);
    let renderer_levels = renderer.options().levels;
    let options = renderer.options().clone();
    let samples = opts.samples.unwrap_or(if opts.frames.is_none() { 16 } else { 1 });
    let mut app = App {
        ctx: renderer.context(),
        renderer,
        opts: opts.clone(),
        camera: opts.camera,
        output: opts.output.clone(),
        window: None,
        presented: 0,
        drag: None,
        modifiers: ModifiersState::empty(),
        error: None,
        dirty: true,
        rendered: 0,
        render_seconds: 0.0,
        present_seconds: 0.0,
        started: None,
        voxels: None,
        shoot: false,
        time: 0.0,
        playing: None,
        moved: None,
        coarse: false,
        frame_ms: 0.0,
        frame_size: (0, 0),
        controls: Controls {
            samples,
            output: opts.output.clone(),
            time: 0.0,
            playing: false,
            lights,
            selected: 0,
            lights_changed: false,
            time_changed: false,
            level: renderer_levels,
            level_changed: false,
            options,
            options_changed: false,
            options_error: None,
        },
        samples,
        summed: 0,
        camera_index: 0,
        light_key: false,
        light_dragged: false,
        light_ms: f64::INFINITY,
    };
    event_loop
        .run_app(&mut app)
        .map_err(|e| SvoError::Device(format!("the window's event loop failed: {e}")))?;
    if app.rendered > 0 && app.error.is_none() {
        let all = app.started.map_or(0.0, |t| t.elapsed().as_secs_f64());
        eprintln!(
            "svo view: {} frames rendered, {:.1} ms each on average ({:.2} frames/s); {} presented, {:.1} ms \
             each to present; {:.2} frames/s in all",
            app.rendered,
            app.render_seconds * 1e3 / app.rendered as f64,
            app.rendered as f64 / app.render_seconds.max(1e-9),
            app.presented,
            app.present_seconds * 1e3 / app.presented.max(1) as f64,
            app.presented as f64 / all.max(1e-9)
        );
    }
    match app.error {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// A window with its surface and the present pass.
struct Shown {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    /// The blit's pipelines by output and by whether it reads linear values
    /// (`view_blit.wgsl`'s OUTPUT and LINEAR: index 2 OUTPUT + LINEAR), made as first shown, and
    /// `accumulate`'s by output.
    blits: Vec<Option<wgpu::RenderPipeline>>,
    accumulates: Vec<Option<wgpu::ComputePipeline>>,
    /// The frame's and the window's sizes for the blit (`view_blit.wgsl`'s `shown`).
    shown: wgpu::Buffer,
    /// The last frame's blit pipeline (its index) and the blit's bind group: the frame's words,
    /// or the linear values (the accumulated sum, the voxels), and `shown`.
    frame: Option<(usize, wgpu::BindGroup)>,
    /// Linear RGB f32 a pixel: the voxels output's cast, uploaded; the accumulated frames' sum.
    raw: Option<wgpu::Buffer>,
    sum: Option<wgpu::Buffer>,
    overlay: Overlay,
}

/// The renderer's lights as the scene gives them, without the environment's sun (which
/// `Renderer::set_lights` adds itself).
fn user_lights(renderer: &Renderer) -> Vec<Light> {
    let scene = renderer.scene();
    let sun = scene.environment.sun.is_some() as usize;
    scene.lights[..scene.lights.len().saturating_sub(sun)].to_vec()
}

struct App<'r> {
    ctx: Arc<Context>,
    renderer: &'r mut Renderer,
    opts: ViewOptions,
    camera: Camera,
    output: String,
    window: Option<Shown>,
    presented: u32,
    /// Where a drag is, and what it does.
    drag: Option<((f64, f64), Drag)>,
    modifiers: ModifiersState,
    error: Option<SvoError>,
    /// The view changed since the last frame was rendered.
    dirty: bool,
    /// Frames rendered and the seconds they took.
    rendered: u32,
    render_seconds: f64,
    /// Seconds spent presenting, and when the first frame was rendered.
    present_seconds: f64,
    started: Option<std::time::Instant>,
    /// The voxels output's cast, for an EXR screenshot (the renderer's outputs are read back from
    /// the accumulated sum, or rendered again, for one).
    voxels: Option<Vec<[f32; 4]>>,
    /// P was pressed: the next present writes the screenshot.
    shoot: bool,
    /// The animations' time, and since when they play (None: paused).
    time: f64,
    playing: Option<std::time::Instant>,
    /// When the mouse or a key last moved the view, and whether the frame shown was rendered
    /// small for it.
    moved: Option<std::time::Instant>,
    coarse: bool,
    /// The last frame's time and size, for the overlay.
    frame_ms: f64,
    frame_size: (u32, u32),
    /// What the overlay's controls edit.
    controls: Controls,
    /// Samples a pixel frames at rest accumulate toward, and how many the frame shown has
    /// summed (0: it is a single frame, not accumulated).
    samples: u32,
    summed: u32,
    /// Which of the scene's cameras C last chose (the first is the scene's own).
    camera_index: usize,
    /// L is held (a left drag moves the selected light), the light was dragged since the
    /// button went down, and the last light pass's wall milliseconds.
    light_key: bool,
    light_dragged: bool,
    light_ms: f64,
}

/// The blit's output index of the octree's voxels (`view_blit.wgsl`'s VOXELS), after [`OUTPUTS`]'.
const VOXELS_OUTPUT: u32 = OUTPUTS.len() as u32;

/// What the viewer shows: the renderer's outputs, then the octree's nodes at a chosen level.
pub const VIEW_OUTPUTS: [&str; 8] = [
    OUTPUTS[0], OUTPUTS[1], OUTPUTS[2], OUTPUTS[3], OUTPUTS[4], OUTPUTS[5], OUTPUTS[6], "voxels",
];

/// While the view moves, the indirect step is this many times the frame's own (at most 8).
const MOVING_STEP: u32 = 2;
/// How long after the last move the view counts as moving (frames rendered small).
const MOVING: std::time::Duration = std::time::Duration::from_millis(250);
/// A dragged light follows the cursor where a light pass takes less than this (wall ms).
const LIVE_LIGHT_MS: f64 = 100.0;

/// The accumulated frames' mean from their sum (`view_blit.wgsl`'s `accumulate`: four f32 a
/// pixel); normals renormalised.
fn mean_of_sum(sum: &[[f32; 4]], summed: u32, normals: bool) -> Vec<[f32; 3]> {
    let scale = 1.0 / summed.max(1) as f32;
    sum.iter()
        .map(|s| {
            let mean = Vec3::new(s[0], s[1], s[2]) * scale;
            match normals {
                true => mean.normalize_or_zero().into(),
                false => mean.into(),
            }
        })
        .collect()
}

/// The world-space move under a drag of `dx`, `dy` pixels (right, down) of the window shown, in
/// the plane `depth` in front of `camera`'s eye.
fn drag_shift(camera: &Camera, shown: Option<&Shown>, dx: f64, dy: f64, depth: f32) -> Vec3 {
    let (eye, target) = (Vec3::from(camera.eye), Vec3::from(camera.target));
    let up = Vec3::from(camera.up).normalize_or(Vec3::Y);
    let forward = (target - eye).normalize_or(Vec3::NEG_Z);
    let right = forward.cross(up).normalize_or(Vec3::X);
    let true_up = right.cross(forward);
    let h = shown.map_or(1, |s| s.config.height) as f32;
    let scale = 2.0 * depth * (camera.fov_y.to_radians() * 0.5).tan() / h;
    (right * dx as f32 - true_up * dy as f32) * scale
}

/// A buffer made by [`ensure_buffer`], bound whole.
fn whole(buffer: &Option<wgpu::Buffer>) -> wgpu::BindingResource<'_> {
    buffer.as_ref().expect("made first").as_entire_binding()
}

/// Makes `buffer` a storage buffer (copied from, and to) of at least `bytes`.
fn ensure_buffer(ctx: &Context, buffer: &mut Option<wgpu::Buffer>, label: &str, bytes: u64) -> Result<()> {
    if buffer.as_ref().is_none_or(|b| b.size() < bytes) {
        let usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC;
        *buffer = Some(ctx.buffer(label, bytes, usage)?);
    }
    Ok(())
}

/// What a mouse drag does.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Drag {
    Orbit,
    Pan,
    Look,
    /// The selected light, with L held: a point or spot light moves in the view's plane through
    /// it (under the cursor), a directional light turns (a quarter degree a pixel).
    Light,
}

/// Seconds the arrow keys step the animations.
const ANIMATION_STEP: f64 = 1.0 / 24.0;

impl App<'_> {
    fn fail(&mut self, el: &ActiveEventLoop, e: SvoError) {
        self.error.get_or_insert(e);
        el.exit();
    }

    fn open(&mut self, el: &ActiveEventLoop) -> Result<()> {
        let attrs = Window::default_attributes()
            .with_title("svo")
            .with_inner_size(winit::dpi::PhysicalSize::new(self.opts.width, self.opts.height));
        let window = Arc::new(
            el.create_window(attrs)
                .map_err(|e| SvoError::Device(format!("cannot open a window: {e}")))?,
        );
        let surface = self
            .ctx
            .instance
            .create_surface(window.clone())
            .map_err(|e| SvoError::Device(format!("cannot present to the window: {e}")))?;
        let caps = surface.get_capabilities(&self.ctx.adapter);
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| matches!(f, wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Rgba8Unorm))
            .or_else(|| caps.formats.first().copied())
            .ok_or_else(|| SvoError::Device("the window's surface offers no format".into()))?;
        // The screenshot reads the presented texture back where the surface allows.
        let usage = wgpu::TextureUsages::RENDER_ATTACHMENT | (caps.usages & wgpu::TextureUsages::COPY_SRC);
        let size = window.inner_size();
        let config = wgpu::SurfaceConfiguration {
            usage,
            format,
            width: size.width.max(1),
            height: size.height.max(1),
            // Mailbox where offered: no tearing, and a frame is never held for the display's
            // refresh (on lavapipe under Xvfb, FIFO's wait was 20-90 ms of a frame).
            present_mode: match caps.present_modes.contains(&wgpu::PresentMode::Mailbox) {
                true => wgpu::PresentMode::Mailbox,
                false => wgpu::PresentMode::Fifo,
            },
            desired_maximum_frame_latency: 2,
            alpha_mode: caps
                .alpha_modes
                .first()
                .copied()
                .unwrap_or(wgpu::CompositeAlphaMode::Auto),
            view_formats: vec![],
            color_space: Default::default(),
        };
        surface.configure(&self.ctx.device, &config);
        let shown = self
            .ctx
            .storage_with("svo.view.shown", &[0; 32], wgpu::BufferUsages::empty())?;
        let mut overlay = Overlay::new(
            &window,
            &self.ctx.device,
            format,
            self.ctx.limits.max_texture_dimension_2d,
        );
        overlay.visible = self.opts.overlay.unwrap_or(self.opts.frames.is_none());
        self.window = Some(Shown {
            window,
            surface,
            config,
            blits: vec![None; 2 * (VOXELS_OUTPUT as usize + 1)],
            accumulates: vec![None; VOXELS_OUTPUT as usize],
            shown,
            frame: None,
            raw: None,
            sum: None,
            overlay,
        });
        Ok(())
    }

    /// Whether the mouse or keys moved the view a moment ago.
    fn moving(&self) -> bool {
        self.moved.is_some_and(|t| t.elapsed() < MOVING)
    }

    /// Notes a move by the mouse or keys: the view changed, and frames go small for a moment.
    fn moved(&mut self) {
        self.moved = Some(std::time::Instant::now());
        self.dirty = true;
    }

    /// Renders the view's frame, left on the GPU for the blit: at the window's size, or half of
    /// it while the view moves. At rest (where more than one sample a pixel is asked for) the
    /// frames are jittered and summed, and the blit shows their mean.
    fn render(&mut self) -> Result<()> {
        let coarse = self.moving();
        let accumulate = !coarse && self.samples > 1 && self.output != "voxels";
        let summed = match self.dirty || !accumulate {
            true => 0,
            false => self.summed,
        };
        let shown = self.window.as_mut().expect("opened");
        let (win_w, win_h) = (shown.config.width, shown.config.height);
        let (w, h) = match coarse {
            true => (win_w.div_ceil(2), win_h.div_ceil(2)),
            false => (win_w, win_h),
        };
        let start = std::time::Instant::now();
        self.started.get_or_insert(start);
        let params = [w, h, summed, win_w, win_h, (1.0 / (summed + 1) as f32).to_bits(), 0, 0];
        self.ctx
            .queue
            .write_buffer(&shown.shown, 0, bytemuck::cast_slice(&params));
        // The frame stays on the GPU: the blit decodes the renderer's packed words where the
        // camera pass wrote them, or shows the sum `accumulate` adds them to; the voxels' cast
        // comes as linear RGBA. While the view moves, the indirect light is traced at a wider
        // step too.
        let tweaks = crate::render::FrameTweaks {
            indirect_step: (coarse && self.output != "voxels")
                .then(|| (self.renderer.options().indirect_step_for(w, h) * MOVING_STEP).min(8)),
            jitter: match accumulate {
                true => jitter(summed, self.samples),
                false => [0.0; 2],
            },
        };
        let (output, frame) = match self.output.as_str() {
            "voxels" => {
                self.renderer.update(&mut |_, _| {})?;
                let cast = self
                    .renderer
                    .octree()
                    .render_level(w, h, &self.camera, self.controls.level)?;
                let bytes: &[u8] = bytemuck::cast_slice(&cast);
                ensure_buffer(&self.ctx, &mut shown.raw, "svo.view.voxels", bytes.len() as u64)?;
                self.ctx
                    .queue
                    .write_buffer(shown.raw.as_ref().expect("made above"), 0, bytes);
                self.voxels = Some(cast);
                (VOXELS_OUTPUT, whole(&shown.raw))
            }
            name => {
                self.voxels = None;
                let index = OUTPUTS.iter().position(|o| *o == name).expect("checked") as u32;
                let words = self.renderer.render_on_gpu(w, h, Some(&self.camera), tweaks)?;
                if accumulate {
                    ensure_buffer(&self.ctx, &mut shown.sum, "svo.view.sum", w as u64 * h as u64 * 16)?;
                    let pipe = shown.accumulates[index as usize].get_or_insert_with(|| {
                        let constants = [("OUTPUT", index as f64)];
                        shaders::VIEW_BLIT.specialized_pipeline(&self.ctx, "accumulate", &constants)
                    });
                    let group = crate::gpu::bind(
                        &self.ctx,
                        pipe,
                        "svo.view_accumulate",
                        &[
                            (0, words.as_entire_binding()),
                            (1, shown.shown.as_entire_binding()),
                            (2, whole(&shown.sum)),
                        ],
                    );
                    let mut enc = self.ctx.device.create_command_encoder(&Default::default());
                    let size = crate::gpu::Size::Invocations(w * h);
                    crate::gpu::compute_pass(&mut enc, "svo.view_accumulate", None, pipe, &[(0, &group)], size);
                    self.ctx.queue.submit([enc.finish()]);
                    (index, whole(&shown.sum))
                } else {
                    (index, words.as_entire_binding())
                }
            }
        };
        let is_linear = accumulate || output == VOXELS_OUTPUT;
        let pipeline = 2 * output as usize + is_linear as usize;
        let blit = shown.blits[pipeline].get_or_insert_with(|| {
            let target = wgpu::ColorTargetState::from(shown.config.format);
            let constants = [
                ("SURFACE_SRGB", shown.config.format.is_srgb() as u32 as f64),
                ("OUTPUT", output as f64),
                ("LINEAR", is_linear as u32 as f64),
            ];
            shaders::VIEW_BLIT.specialized_render_pipeline(
                &self.ctx,
                Some(("fs", &[Some(target)])),
                None,
                &constants,
                None,
            )
        });
        let group = self.ctx.bind_group(
            &blit.get_bind_group_layout(0),
            "svo.view_blit",
            &[(0, frame), (1, shown.shown.as_entire_binding())],
        );
        shown.frame = Some((pipeline, group));
        let samples = match (accumulate, tweaks.indirect_step) {
            (true, _) => format!(", {} of {} samples", summed + 1, self.samples),
            (false, Some(step)) => format!(", indirect step {step}"),
            (false, None) => String::new(),
        };
        shown.window.set_title(&format!(
            "svo - {} - {:.0} ms a frame ({}x{}{samples}, {})",
            self.output,
            start.elapsed().as_secs_f64() * 1e3,
            w,
            h,
            self.ctx.info.name
        ));
        self.dirty = false;
        self.coarse = coarse;
        self.summed = if accumulate { summed + 1 } else { 0 };
        self.frame_ms = start.elapsed().as_secs_f64() * 1e3;
        self.frame_size = (w, h);
        self.rendered += 1;
        self.render_seconds += start.elapsed().as_secs_f64();
        Ok(())
    }

    /// Presents the frame (and, on a scripted run's last frame, writes the screenshot).
    fn present(&mut self) -> Result<()> {
        let start = std::time::Instant::now();
        let r = self.present_frame();
        self.present_seconds += start.elapsed().as_secs_f64();
        r
    }

    fn present_frame(&mut self) -> Result<()> {
        let last = self.opts.frames.is_some_and(|n| self.presented + 1 >= n);
        let passes = self.renderer.timings();
        let stats = Stats {
            frame_ms: self.frame_ms,
            size: self.frame_size,
            coarse: self.coarse,
            passes: &passes,
            octree_levels: self.renderer.options().levels,
            max_levels: self.renderer.max_levels(),
            octree_bytes: self.renderer.octree().memory_bytes(),
            texture_bytes: self.renderer.texture_bytes(),
            adapter: &self.ctx.info.name,
            duration: self.renderer.scene().animations.duration(),
            cameras: (self.camera_index, self.renderer.scene().cameras.len()),
            summed: self.summed,
        };
        self.controls.output.clone_from(&self.output);
        self.controls.time = self.time;
        self.controls.playing = self.playing.is_some();
        let shown = self.window.as_mut().expect("opened");
        let Some((output, group)) = &shown.frame else {
            return Ok(());
        };
        let texture = match shown.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t) | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                // Resized or lost: configure again and draw on the next redraw.
                shown.surface.configure(&self.ctx.device, &shown.config);
                return Ok(());
            }
            other => return Err(SvoError::Device(format!("the window's surface failed: {other:?}"))),
        };
        let target = texture.texture.create_view(&Default::default());
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("svo.view_blit"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &target,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(shown.blits[*output].as_ref().expect("made with the frame"));
            pass.set_bind_group(0, group, &[]);
            pass.draw(0..3, 0..1);
        }
        let size = (shown.config.width, shown.config.height);
        let uploads = shown.overlay.draw(
            &shown.window,
            &self.ctx.device,
            &self.ctx.queue,
            &mut enc,
            &target,
            size,
            &stats,
            &mut self.controls,
        );
        let shown = self.window.as_ref().expect("opened");
        let path = match (last, self.shoot) {
            (true, _) => self.opts.screenshot.clone(),
            (false, true) => Some(self.opts.screenshot.clone().unwrap_or_else(|| "svo-view.png".into())),
            (false, false) => None,
        };
        self.shoot = false;
        let exr = path.as_ref().is_some_and(|p| is_exr(p));
        let shot = match (&path, exr) {
            (Some(_), false) => Some(self.read_back(&mut enc, &texture.texture)?),
            _ => None,
        };
        self.ctx.queue.submit(uploads.into_iter().chain([enc.finish()]));
        let (w, h) = (shown.config.width, shown.config.height);
        if let Some(path) = &path {
            match shot {
                Some((buffer, row)) => self.write_screenshot(path, &buffer, row, shown.config.format, w, h)?,
                None => {
                    // The output's linear values: the voxels' as uploaded, the accumulated
                    // frames' mean read back, or a single frame rendered again and read back.
                    let (fw, fh) = self.frame_size;
                    let values = match (&self.voxels, &shown.sum) {
                        (Some(cast), _) => cast.iter().map(|c| [c[0], c[1], c[2]]).collect(),
                        (None, Some(sum)) if self.summed > 0 => {
                            let bytes = fw as u64 * fh as u64 * 16;
                            let sum = self
                                .ctx
                                .read_back::<[f32; 4]>("svo.view.sum.read", &[(sum, bytes)])?
                                .concat();
                            mean_of_sum(&sum, self.summed, self.output == "normal")
                        }
                        _ => self.renderer.render(fw, fh, Some(&self.camera))?.output(&self.output)?,
                    };
                    write_exr(path, &values, fw, fh)?
                }
            }
            if self.opts.frames.is_none() {
                eprintln!("svo view: wrote {}", path.display());
            }
        }
        self.ctx.queue.present(texture);
        self.ctx.check()?;
        self.presented += 1;
        Ok(())
    }

    /// Records a copy of the presented texture into a buffer: it and its padded row bytes.
    fn read_back(&self, enc: &mut wgpu::CommandEncoder, texture: &wgpu::Texture) -> Result<(wgpu::Buffer, u32)> {
        let shown = self.window.as_ref().expect("opened");
        if !shown.config.usage.contains(wgpu::TextureUsages::COPY_SRC) {
            return Err(SvoError::Device(
                "this display's surface cannot be read back for a screenshot".into(),
            ));
        }
        let row = (shown.config.width * 4).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
        let buffer = self.ctx.buffer(
            "svo.view.screenshot",
            row as u64 * shown.config.height as u64,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        )?;
        enc.copy_texture_to_buffer(
            texture.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(row),
                    rows_per_image: None,
                },
            },
            texture.size(),
        );
        Ok((buffer, row))
    }

    fn write_screenshot(
        &self,
        path: &std::path::Path,
        buffer: &wgpu::Buffer,
        row: u32,
        format: wgpu::TextureFormat,
        w: u32,
        h: u32,
    ) -> Result<()> {
        let bytes = self.ctx.map_read(buffer, row as u64 * h as u64)?;
        let bgra = matches!(
            format,
            wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb
        );
        let mut rgba = Vec::with_capacity((w * h * 4) as usize);
        for y in 0..h as usize {
            for px in bytes[y * row as usize..][..w as usize * 4].chunks_exact(4) {
                match bgra {
                    true => rgba.extend_from_slice(&[px[2], px[1], px[0], 255]),
                    false => rgba.extend_from_slice(&[px[0], px[1], px[2], 255]),
                }
            }
        }
        image::save_buffer(path, &rgba, w, h, image::ColorType::Rgba8).map_err(|e| SvoError::io(path, e))
    }

    /// Orbits the camera about its target by pixel deltas.
    fn orbit(&mut self, dx: f64, dy: f64) {
        let (eye, target) = (Vec3::from(self.camera.eye), Vec3::from(self.camera.target));
        let up = Vec3::from(self.camera.up).normalize_or(Vec3::Y);
        let offset = eye - target;
        let yaw = glam::Quat::from_axis_angle(up, -dx as f32 * 0.01);
        let right = offset.cross(up).normalize_or(Vec3::X);
        let pitched = glam::Quat::from_axis_angle(right, dy as f32 * 0.01) * (yaw * offset);
        // Stop short of the poles, where the view would flip.
        let next = if pitched.normalize().dot(up).abs() < 0.99 {
            pitched
        } else {
            yaw * offset
        };
        self.camera.eye = (target + next).into();
        self.dirty = true;
    }

    /// Moves the selected light by a drag's pixel deltas (see [`Drag::Light`]).
    fn drag_light(&mut self, dx: f64, dy: f64) {
        let Some(light) = self.controls.lights.get_mut(self.controls.selected) else {
            return;
        };
        if light.kind == LightKind::Directional {
            let (azimuth, elevation) = overlay::from_direction(light.direction);
            let elevation = (elevation + dy as f32 * 0.25).clamp(-89.0, 89.0);
            light.direction = overlay::to_direction(azimuth - dx as f32 * 0.25, elevation);
        } else {
            let (eye, target) = (Vec3::from(self.camera.eye), Vec3::from(self.camera.target));
            let forward = (target - eye).normalize_or(Vec3::NEG_Z);
            let depth = (Vec3::from(light.position) - eye).dot(forward).max(1e-3);
            let shift = drag_shift(&self.camera, self.window.as_ref(), dx, dy, depth);
            light.position = (Vec3::from(light.position) + shift).into();
        }
        self.light_dragged = true;
        // Where the light pass is quick, the light moves with the cursor; else when the drag ends.
        self.controls.lights_changed |= self.light_ms < LIVE_LIGHT_MS;
    }

    fn pan(&mut self, dx: f64, dy: f64) {
        let (eye, target) = (Vec3::from(self.camera.eye), Vec3::from(self.camera.target));
        // The scene follows the cursor: the view moves the other way.
        let shift = -drag_shift(&self.camera, self.window.as_ref(), dx, dy, (target - eye).length());
        self.camera.eye = (eye + shift).into();
        self.camera.target = (target + shift).into();
        self.dirty = true;
    }

    /// Turns the view direction about the eye by pixel deltas (the target follows).
    fn look(&mut self, dx: f64, dy: f64) {
        let (eye, target) = (Vec3::from(self.camera.eye), Vec3::from(self.camera.target));
        let up = Vec3::from(self.camera.up).normalize_or(Vec3::Y);
        let ahead = target - eye;
        let yaw = glam::Quat::from_axis_angle(up, -dx as f32 * 0.005);
        let right = ahead.cross(up).normalize_or(Vec3::X);
        let pitched = glam::Quat::from_axis_angle(right, -dy as f32 * 0.005) * (yaw * ahead);
        let next = match pitched.normalize().dot(up).abs() < 0.99 {
            true => pitched,
            false => yaw * ahead,
        };
        self.camera.target = (eye + next).into();
        self.dirty = true;
    }

    /// Flies eye and target together along the view's forward, right and up axes, by a twentieth
    /// of the distance between them a step.
    fn fly(&mut self, forward: f32, right: f32, up: f32) {
        let (eye, target) = (Vec3::from(self.camera.eye), Vec3::from(self.camera.target));
        let world_up = Vec3::from(self.camera.up).normalize_or(Vec3::Y);
        let ahead = (target - eye).normalize_or(Vec3::NEG_Z);
        let side = ahead.cross(world_up).normalize_or(Vec3::X);
        let shift = (ahead * forward + side * right + side.cross(ahead) * up) * 0.05 * (target - eye).length();
        self.camera.eye = (eye + shift).into();
        self.camera.target = (target + shift).into();
        self.dirty = true;
    }

    /// Poses the scene's animations at `t` (wrapped into their length).
    fn pose(&mut self, t: f64) -> Result<()> {
        let length = self.renderer.scene().animations.duration();
        self.time = match length > 0.0 {
            true => t.rem_euclid(length),
            false => 0.0,
        };
        self.renderer.set_time(self.time)?;
        self.dirty = true;
        Ok(())
    }

    /// A key press: outputs, reset, flight, screenshots, animations.
    fn key(&mut self, el: &ActiveEventLoop, key: Key) -> Result<()> {
        let fly = |c: &str| match c {
            "w" => Some((1.0, 0.0, 0.0)),
            "s" => Some((-1.0, 0.0, 0.0)),
            "d" => Some((0.0, 1.0, 0.0)),
            "a" => Some((0.0, -1.0, 0.0)),
            "e" => Some((0.0, 0.0, 1.0)),
            "q" => Some((0.0, 0.0, -1.0)),
            _ => None,
        };
        let animated = !self.renderer.scene().animations.is_empty();
        match key {
            Key::Named(NamedKey::Escape) => el.exit(),
            Key::Named(NamedKey::Space) if animated => {
                self.playing = match self.playing {
                    Some(_) => None,
                    None => Some(std::time::Instant::now() - std::time::Duration::from_secs_f64(self.time)),
                };
            }
            Key::Named(k @ (NamedKey::ArrowLeft | NamedKey::ArrowRight)) if animated => {
                self.playing = None;
                let step = if k == NamedKey::ArrowLeft {
                    -ANIMATION_STEP
                } else {
                    ANIMATION_STEP
                };
                self.pose(self.time + step)?;
            }
            Key::Character(ref c) => {
                let c = c.to_lowercase();
                if c == "f" {
                    self.camera = self.opts.camera;
                    self.dirty = true;
                } else if c == "c" {
                    // The scene's next camera.
                    let cameras = &self.renderer.scene().cameras;
                    if !cameras.is_empty() {
                        self.camera_index = (self.camera_index + 1) % cameras.len();
                        self.camera = cameras[self.camera_index];
                        self.dirty = true;
                    }
                } else if c == "h" {
                    if let Some(shown) = &mut self.window {
                        shown.overlay.visible = !shown.overlay.visible;
                    }
                } else if c == "p" {
                    // The screenshot shows the full frame, at rest.
                    self.shoot = true;
                    self.moved = None;
                    self.dirty |= self.coarse;
                } else if let Some((f, r, u)) = fly(&c) {
                    self.fly(f, r, u);
                    self.moved();
                } else if c == "-" || c == "=" || c == "+" {
                    // The octree's levels: one fewer or one more (the octree built again).
                    let mut opts = self.renderer.options().clone();
                    opts.levels = match c.as_str() {
                        "-" => opts.levels.saturating_sub(1),
                        _ => opts.levels + 1,
                    };
                    self.set_options(opts)?;
                } else if c == "[" || c == "]" {
                    // The voxels' level: coarser or finer.
                    let levels = self.renderer.options().levels;
                    let level = match c.as_str() {
                        "[" => self.controls.level.saturating_sub(1).max(1),
                        _ => (self.controls.level + 1).min(levels),
                    };
                    self.dirty |= level != self.controls.level && self.output == "voxels";
                    self.controls.level = level;
                } else if let Some(k) = c.parse::<usize>().ok().filter(|k| (1..=VIEW_OUTPUTS.len()).contains(k)) {
                    self.output = VIEW_OUTPUTS[k - 1].to_string();
                    self.dirty = true;
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// Takes what the overlay's controls changed: the output, the animations, the lights.
    fn apply_controls(&mut self) -> Result<()> {
        if std::mem::take(&mut self.controls.level_changed) && self.output == "voxels" {
            self.dirty = true;
        }
        if self.controls.samples != self.samples {
            // Another grid of jitters: the sum starts again.
            self.samples = self.controls.samples;
            self.dirty = true;
        }
        if self.controls.output != self.output {
            self.output.clone_from(&self.controls.output);
            self.dirty = true;
        }
        if self.controls.playing != self.playing.is_some() {
            self.playing = match self.controls.playing {
                true => Some(std::time::Instant::now() - std::time::Duration::from_secs_f64(self.time)),
                false => None,
            };
        }
        if std::mem::take(&mut self.controls.time_changed) {
            self.pose(self.controls.time)?;
        }
        self.apply_pending()
    }

    /// Takes the lights and settings changed by the panel or by the mouse and keys (a light's
    /// drag ended, - or =): before each frame renders too, so that a screenshot asked for after
    /// a change shows it.
    fn apply_pending(&mut self) -> Result<()> {
        if std::mem::take(&mut self.controls.lights_changed) {
            let start = std::time::Instant::now();
            self.renderer.set_lights(self.controls.lights.clone())?;
            self.light_ms = start.elapsed().as_secs_f64() * 1e3;
            self.dirty = true;
        }
        if std::mem::take(&mut self.controls.options_changed) {
            self.set_options(self.controls.options.clone())?;
        }
        Ok(())
    }

    /// Gives the renderer new settings. One it refuses (levels past the device's, a grid too
    /// large) is shown in the panel and on stderr, and the renderer keeps its own; a device
    /// failure ends the viewer.
    fn set_options(&mut self, opts: RenderOptions) -> Result<()> {
        let rebuild = opts.levels != self.renderer.options().levels;
        let start = std::time::Instant::now();
        match self.renderer.set_options(opts, &mut |_, _| {}) {
            Ok(()) => {
                self.controls.options_error = None;
                let o = self.renderer.options();
                eprintln!(
                    "svo view: {} levels, {} diffuse cones, {} filter, specular cone {}{} ({:.0} ms)",
                    o.levels,
                    o.diffuse_cones,
                    o.filter.name(),
                    if o.specular { "on" } else { "off" },
                    if rebuild { ", octree built again" } else { "" },
                    start.elapsed().as_secs_f64() * 1e3
                );
            }
            Err(e @ (SvoError::InvalidArgument(_) | SvoError::OutOfMemory(_))) => {
                eprintln!("svo view: {e}");
                self.controls.options_error = Some(e.to_string());
            }
            Err(e) => return Err(e),
        }
        self.controls.options = self.renderer.options().clone();
        self.controls.level = self.controls.level.min(self.controls.options.levels);
        self.dirty = true;
        Ok(())
    }

    fn zoom(&mut self, steps: f32) {
        let (eye, target) = (Vec3::from(self.camera.eye), Vec3::from(self.camera.target));
        self.camera.eye = (target + (eye - target) * 0.9f32.powf(steps)).into();
        self.dirty = true;
    }
}

impl ApplicationHandler for App<'_> {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.window.is_none() {
            if let Err(e) = self.open(el) {
                self.fail(el, e);
            }
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _: WindowId, event: WindowEvent) {
        // The overlay sees every event first; what it takes (a click on the panel, keys while
        // one of its fields is edited) does not move the view.
        let taken = match &mut self.window {
            Some(shown) => shown.overlay.on_event(&shown.window, &event),
            None => false,
        };
        let result = match event {
            WindowEvent::CloseRequested => {
                el.exit();
                Ok(())
            }
            WindowEvent::Resized(size) => {
                if let Some(shown) = &mut self.window {
                    // Minimised: nothing to draw until it has a size again.
                    if size.width > 0 && size.height > 0 {
                        shown.config.width = size.width;
                        shown.config.height = size.height;
                        shown.surface.configure(&self.ctx.device, &shown.config);
                        self.dirty = true;
                    }
                }
                Ok(())
            }
            WindowEvent::ModifiersChanged(m) => {
                self.modifiers = m.state();
                Ok(())
            }
            WindowEvent::MouseInput { state, .. } if taken && state == ElementState::Pressed => Ok(()),
            WindowEvent::MouseInput { state, button, .. } => {
                let start = (f64::NAN, f64::NAN);
                if self.drag.is_some_and(|(_, d)| d == Drag::Light) && std::mem::take(&mut self.light_dragged) {
                    self.controls.lights_changed = true;
                    if let Some(l) = self.controls.lights.get(self.controls.selected) {
                        let (at, [x, y, z]) = match l.kind {
                            LightKind::Directional => ("along", l.direction),
                            _ => ("at", l.position),
                        };
                        eprintln!(
                            "svo view: light {} ({}) {at} {x:.4} {y:.4} {z:.4}",
                            self.controls.selected,
                            l.kind.name()
                        );
                    }
                }
                self.drag = match (state, button) {
                    (ElementState::Pressed, MouseButton::Left) if self.light_key => Some((start, Drag::Light)),
                    (ElementState::Pressed, MouseButton::Left) if self.modifiers.shift_key() => {
                        Some((start, Drag::Pan))
                    }
                    (ElementState::Pressed, MouseButton::Left) => Some((start, Drag::Orbit)),
                    (ElementState::Pressed, MouseButton::Middle) => Some((start, Drag::Pan)),
                    (ElementState::Pressed, MouseButton::Right) => Some((start, Drag::Look)),
                    _ => None,
                };
                Ok(())
            }
            WindowEvent::CursorMoved { position, .. } => {
                if let Some(((x0, y0), what)) = self.drag {
                    let (dx, dy) = (position.x - x0, position.y - y0);
                    if dx.is_finite() && dy.is_finite() {
                        match what {
                            Drag::Orbit => self.orbit(dx, dy),
                            Drag::Pan => self.pan(dx, dy),
                            Drag::Look => self.look(dx, dy),
                            Drag::Light => self.drag_light(dx, dy),
                        }
                        if what != Drag::Light {
                            self.moved();
                        }
                    }
                    self.drag = Some(((position.x, position.y), what));
                }
                Ok(())
            }
            WindowEvent::MouseWheel { .. } if taken => Ok(()),
            WindowEvent::MouseWheel { delta, .. } => {
                let steps = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y,
                    MouseScrollDelta::PixelDelta(p) => p.y as f32 / 40.0,
                };
                self.zoom(steps);
                self.moved();
                Ok(())
            }
            WindowEvent::KeyboardInput { ref event, .. } if matches!(&event.logical_key, Key::Character(c) if c.eq_ignore_ascii_case("l")) =>
            {
                // L held: a left drag moves the selected light.
                self.light_key = event.state == ElementState::Pressed && !taken;
                Ok(())
            }
            WindowEvent::KeyboardInput { event, .. } if event.state == ElementState::Pressed && !taken => {
                self.key(el, event.logical_key)
            }
            WindowEvent::RedrawRequested => {
                if self.opts.spin != 0.0 {
                    // orbit() turns 0.01 radians a pixel.
                    self.orbit(self.opts.spin.to_radians() as f64 / 0.01, 0.0);
                    if self.opts.moving {
                        self.moved();
                    }
                }
                let posed = self.apply_pending().and_then(|_| match self.playing {
                    Some(since) => self.pose(since.elapsed().as_secs_f64()),
                    None => Ok(()),
                });
                // At rest again after moving: the full frame.
                self.dirty |= self.coarse && !self.moving();
                // At rest with fewer frames summed than samples asked for: the next one.
                let accumulate = self.summed > 0 && self.summed < self.samples;
                let r = posed.and_then(|_| match self.dirty || accumulate {
                    true => self.render(),
                    false => Ok(()),
                });
                r.and_then(|_| self.present())
                    .and_then(|_| self.apply_controls())
                    .map(|_| {
                        if self.opts.frames.is_some_and(|n| self.presented >= n) {
                            el.exit();
                        }
                    })
            }
            _ => Ok(()),
        };
        if let Err(e) = result {
            self.fail(el, e);
        }
    }

    fn about_to_wait(&mut self, _: &ActiveEventLoop) {
        if let Some(shown) = &self.window {
            shown.window.request_redraw();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn k_by_k_jitters_visit_each_cell_of_the_pixels_grid_once() {
        for k in 1..=8u32 {
            let n = k * k;
            let mut cells: Vec<(i64, i64)> = (0..n)
                .map(|i| {
                    let [x, y] = jitter(i, n);
                    assert!(x.abs() < 0.5 && y.abs() < 0.5, "{k}: {x} {y}");
                    // Cell centres sit at (c + 0.5) / k - 0.5.
                    let cell = |v: f32| ((v + 0.5) * k as f32 - 0.5).round() as i64;
                    assert!(((cell(x) as f32 + 0.5) / k as f32 - 0.5 - x).abs() < 1e-6);
                    (cell(x), cell(y))
                })
                .collect();
            cells.sort_unstable();
            cells.dedup();
            assert_eq!(cells.len() as u32, n, "k = {k}");
            // The mean jitter is the pixel's centre: the sum is an unbiased box filter.
            let mean = (0..n)
                .map(|i| Vec3::new(jitter(i, n)[0], jitter(i, n)[1], 0.0))
                .sum::<Vec3>()
                / n as f32;
            assert!(mean.length() < 1e-6, "{k}: {mean}");
        }
        assert_eq!(jitter(0, 1), [0.0, 0.0]);
        // The first two of 2 x 2 lie on a diagonal, not side by side.
        let (a, b) = (jitter(0, 4), jitter(1, 4));
        assert!(a[0] != b[0] && a[1] != b[1], "{a:?} {b:?}");
    }
}
