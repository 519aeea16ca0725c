//! The viewer's overlay panel, drawn with egui (through `egui-winit` for input and `egui-wgpu`
//! onto the presented surface texture): the frame time, the last frame's and light pass's GPU
//! times by pass, the octree's and the maps' memory, the adapter; and controls for the samples
//! frames at rest accumulate, the output, the animations' time, the renderer's settings and the
//! selected light (its place, direction and intensity, applied when a drag ends: a light pass
//! costs about a second on lavapipe). H shows and hides it.

use super::VIEW_OUTPUTS;
use crate::render::{Light, LightKind, RadianceFilter, RenderOptions};
use winit::window::Window;

/// The egui state the panel keeps between frames.
pub(super) struct Overlay {
    ctx: egui::Context,
    input: egui_winit::State,
    painter: egui_wgpu::Renderer,
    pub visible: bool,
}

/// What the panel shows, read before it runs.
pub(super) struct Stats<'a> {
    pub frame_ms: f64,
    pub size: (u32, u32),
    pub coarse: bool,
    pub passes: &'a [(String, f64)],
    pub octree_levels: u32,
    /// The deepest octree the device builds.
    pub max_levels: u32,
    pub octree_bytes: u64,
    pub texture_bytes: u64,
    pub adapter: &'a str,
    /// The animations' length in seconds (0: none).
    pub duration: f64,
    /// The scene's camera C last chose, and how many it has.
    pub cameras: (usize, usize),
    /// Frames summed in the one shown (0: a single frame).
    pub summed: u32,
}

/// What the panel edits: the viewer's own state, changed in place.
pub(super) struct Controls {
    /// Samples a pixel frames at rest accumulate toward (k x k).
    pub samples: u32,
    pub output: String,
    pub time: f64,
    pub playing: bool,
    /// The scene's lights as the user placed them (the environment's sun left out), and the one
    /// selected.
    pub lights: Vec<Light>,
    pub selected: usize,
    /// The lights changed and a drag ended: the renderer should take them.
    pub lights_changed: bool,
    /// The time was scrubbed.
    pub time_changed: bool,
    /// The level the voxels output shows, and whether the panel changed it.
    pub level: u32,
    pub level_changed: bool,
    /// The renderer's settings as the panel edits them (cones, filter, octree levels), and
    /// whether an edit ended: the renderer should take them.
    pub options: RenderOptions,
    pub options_changed: bool,
    /// The last refused or failed change of settings, shown under them.
    pub options_error: Option<String>,
}

impl Overlay {
    pub fn new(window: &Window, device: &wgpu::Device, format: wgpu::TextureFormat, max_side: u32) -> Overlay {
        let ctx = egui::Context::default();
        let input = egui_winit::State::new(
            ctx.clone(),
            egui::ViewportId::ROOT,
            window,
            Some(window.scale_factor() as f32),
            None,
            Some(max_side as usize),
        );
        let painter = egui_wgpu::Renderer::new(device, format, egui_wgpu::RendererOptions::default());
        Overlay {
            ctx,
            input,
            painter,
            visible: true,
        }
    }

    /// Passes a window event to the panel; whether the panel took it (the mouse over it).
    pub fn on_event(&mut self, window: &Window, event: &winit::event::WindowEvent) -> bool {
        let response = self.input.on_window_event(window, event);
        self.visible && response.consumed
    }

    /// Runs the panel, where shown, and records its drawing over `target` (`size` pixels) into
    /// `enc`; the command buffers egui's uploads need, to be submitted before `enc`.
    #[allow(clippy::too_many_arguments)]
    pub fn draw(
        &mut self,
        window: &Window,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        enc: &mut wgpu::CommandEncoder,
        target: &wgpu::TextureView,
        size: (u32, u32),
        stats: &Stats<'_>,
        controls: &mut Controls,
    ) -> Vec<wgpu::CommandBuffer> {
        // Hidden, the panel only drains the input it was given (no pass, nothing drawn).
        let raw = self.input.take_egui_input(window);
        if !self.visible {
            return Vec::new();
        }
        let out = self.ctx.run_pass(raw, |ctx| {
            egui::Window::new("svo")
                .default_pos([8.0, 8.0])
                .default_open(true)
                .show(ctx, |ui| panel(ui, stats, controls));
        });
        self.input.handle_platform_output(window, out.platform_output);
        let jobs = self.ctx.tessellate(out.shapes, out.pixels_per_point);
        for (id, deltas) in &out.textures_delta.set {
            for delta in deltas {
                self.painter.update_texture(device, queue, *id, delta);
            }
        }
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: [size.0, size.1],
            pixels_per_point: out.pixels_per_point,
        };
        let uploads = self.painter.update_buffers(device, queue, enc, &jobs, &screen);
        {
            let mut pass = enc
                .begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("svo.view.overlay"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: target,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Load,
                            store: wgpu::StoreOp::Store,
                        },
                    })],
                    depth_stencil_attachment: None,
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                })
                .forget_lifetime();
            self.painter.render(&mut pass, &jobs, &screen);
        }
        for id in &out.textures_delta.free {
            self.painter.free_texture(id);
        }
        uploads
    }
}

/// The azimuth (degrees from +z towards +x) and elevation (degrees above the horizon) a light
/// travelling along `direction` comes from.
pub(super) fn from_direction(direction: [f32; 3]) -> (f32, f32) {
    let d = glam::Vec3::from(direction).normalize_or(glam::Vec3::NEG_Y);
    (
        (-d.x).atan2(-d.z).to_degrees(),
        (-d.y).clamp(-1.0, 1.0).asin().to_degrees(),
    )
}

/// The direction a light travels that comes from `azimuth` and `elevation` (degrees).
pub(super) fn to_direction(azimuth: f32, elevation: f32) -> [f32; 3] {
    let (az, el) = (azimuth.to_radians(), elevation.to_radians());
    [-az.sin() * el.cos(), -el.sin(), -az.cos() * el.cos()]
}

/// Whether an edit is done: a click or typed value, or the end of a drag.
fn settled(r: &egui::Response) -> bool {
    r.drag_stopped() || (r.changed() && !r.dragged())
}

fn panel(ui: &mut egui::Ui, stats: &Stats<'_>, c: &mut Controls) {
    let fps = 1e3 / stats.frame_ms.max(1e-6);
    let moving = if stats.coarse { ", half size while moving" } else { "" };
    ui.label(format!(
        "{:.0} ms a frame ({fps:.1} frames/s), {}x{}{moving}",
        stats.frame_ms, stats.size.0, stats.size.1
    ));
    let mut k = c.samples.isqrt();
    ui.horizontal(|ui| {
        let r = ui.add(egui::Slider::new(&mut k, 1..=8).text("k: k x k samples at rest"));
        if settled(&r) {
            c.samples = k * k;
        }
        if stats.summed > 0 {
            ui.label(format!("{} of {} summed", stats.summed, c.samples));
        }
    });
    ui.label(format!("adapter: {}", stats.adapter));
    ui.label(format!(
        "octree: {} levels, {:.1} MiB; maps {:.1} MiB",
        stats.octree_levels,
        stats.octree_bytes as f64 / 1048576.0,
        stats.texture_bytes as f64 / 1048576.0
    ));
    if stats.cameras.1 > 1 {
        ui.label(format!(
            "camera {} of {} (C: the next)",
            stats.cameras.0 + 1,
            stats.cameras.1
        ));
    }
    egui::CollapsingHeader::new("GPU ms by pass")
        .default_open(false)
        .show(ui, |ui| {
            egui::Grid::new("passes").striped(true).show(ui, |ui| {
                for (name, ms) in stats.passes {
                    ui.label(name);
                    ui.label(format!("{ms:.1}"));
                    ui.end_row();
                }
            });
        });
    ui.separator();
    egui::ComboBox::from_label("output (keys 1-8)")
        .selected_text(c.output.clone())
        .show_ui(ui, |ui| {
            for o in VIEW_OUTPUTS {
                ui.selectable_value(&mut c.output, o.to_string(), o.to_string());
            }
        });
    if c.output == "voxels" {
        let r = ui.add(egui::Slider::new(&mut c.level, 1..=stats.octree_levels).text("level ([ ])"));
        c.level_changed |= settled(&r);
    }
    if stats.duration > 0.0 {
        ui.horizontal(|ui| {
            ui.checkbox(&mut c.playing, "play (Space)");
            let r = ui.add(egui::Slider::new(&mut c.time, 0.0..=stats.duration).text("s"));
            if r.changed() {
                c.playing = false;
                c.time_changed = true;
            }
        });
    }
    egui::CollapsingHeader::new("cones and octree")
        .default_open(false)
        .show(ui, |ui| options(ui, stats, c));
    if c.lights.is_empty() {
        return;
    }
    ui.separator();
    let n = c.lights.len();
    egui::ComboBox::from_label("light")
        .selected_text(format!(
            "{} ({})",
            c.selected,
            c.lights[c.selected.min(n - 1)].kind.name()
        ))
        .show_ui(ui, |ui| {
            for (i, l) in c.lights.iter().enumerate() {
                ui.selectable_value(&mut c.selected, i, format!("{i} ({})", l.kind.name()));
            }
        });
    c.selected = c.selected.min(n - 1);
    let light = &mut c.lights[c.selected];
    let mut done = false;
    let mut intensity = light.intensity_and_color().0;
    let r = ui.add(
        egui::DragValue::new(&mut intensity)
            .speed(0.05)
            .range(0.0..=f32::MAX)
            .prefix("intensity "),
    );
    if r.changed() {
        let (old, color) = light.intensity_and_color();
        light.rgb = match old > 0.0 {
            true => color.map(|c| c * intensity),
            false => [intensity; 3],
        };
    }
    done |= settled(&r);
    if light.kind != LightKind::Directional {
        ui.horizontal(|ui| {
            for (axis, v) in ["x ", "y ", "z "].iter().zip(light.position.iter_mut()) {
                let r = ui.add(egui::DragValue::new(v).speed(0.01).prefix(*axis));
                done |= settled(&r);
            }
        });
    }
    if light.kind != LightKind::Point {
        let (mut azimuth, mut elevation) = from_direction(light.direction);
        let a = ui.add(egui::Slider::new(&mut azimuth, -180.0..=180.0).text("azimuth"));
        let e = ui.add(egui::Slider::new(&mut elevation, -89.0..=89.0).text("elevation"));
        if a.changed() || e.changed() {
            light.direction = to_direction(azimuth, elevation);
        }
        done |= settled(&a) || settled(&e);
    }
    c.lights_changed |= done;
}

/// The renderer's settings that change how it traces: each applied when its edit ends (the
/// light pass runs again; the octree is built again for new levels).
fn options(ui: &mut egui::Ui, stats: &Stats<'_>, c: &mut Controls) {
    let o = &mut c.options;
    let mut done = false;
    let r = ui.add(egui::Slider::new(&mut o.diffuse_cones, 1..=32).text("diffuse cones"));
    done |= settled(&r);
    let r = ui.add(egui::Slider::new(&mut o.step, 0.2..=2.0).text("step (cone diameters)"));
    done |= settled(&r);
    let mut auto = o.indirect_step.is_none();
    let mut step = o.indirect_step.unwrap_or(4);
    ui.horizontal(|ui| {
        done |= ui.checkbox(&mut auto, "indirect step from the size").changed();
        if !auto {
            done |= settled(&ui.add(egui::Slider::new(&mut step, 1..=8).text("px")));
        }
    });
    o.indirect_step = (!auto).then_some(step);
    done |= ui.checkbox(&mut o.specular, "specular cone").changed();
    egui::ComboBox::from_label("radiance filter")
        .selected_text(o.filter.name())
        .show_ui(ui, |ui| {
            for (n, f) in RadianceFilter::NAMES {
                done |= ui.selectable_value(&mut o.filter, f, n).changed();
            }
        });
    let r = ui.add(egui::Slider::new(&mut o.bounces, 1..=2).text("bounces"));
    done |= settled(&r);
    let r = ui.add(egui::Slider::new(&mut o.levels, 2..=stats.max_levels).text("octree levels (- =)"));
    done |= settled(&r);
    if let Some(e) = &c.options_error {
        ui.colored_label(egui::Color32::LIGHT_RED, e);
    }
    c.options_changed |= done;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lights_direction_and_its_azimuth_and_elevation_round_trip() {
        // Straight down is from the zenith; along -z is from the +z horizon.
        assert!((from_direction([0.0, -1.0, 0.0]).1 - 90.0).abs() < 1e-4);
        let (az, el) = from_direction([0.0, 0.0, -1.0]);
        assert!(az.abs() < 1e-4 && el.abs() < 1e-4);
        for (az, el) in [(30.0f32, 45.0f32), (-120.0, 10.0), (170.0, -30.0)] {
            let (a, e) = from_direction(to_direction(az, el));
            assert!((a - az).abs() < 1e-3 && (e - el).abs() < 1e-3, "{az} {el}: {a} {e}");
        }
    }
}
