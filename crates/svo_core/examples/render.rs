//! Renders a small scene with voxel cone traced global illumination and writes it as a PNG:
//! a white floor, a red and a white cube, a point light above.
//!
//! cargo run --release -p svo_core --example render -- [OUT.png] [WIDTHxHEIGHT]

mod common;

use std::sync::Arc;
use svo_core::{Builder, Camera, Context, Light, LightKind, Material, Mesh, RenderOptions, Renderer, Scene, Voxelizer};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = args.first().map_or("render.png", String::as_str);
    let (width, height) = match args.get(1).and_then(|s| s.split_once('x')) {
        Some((w, h)) => (w.parse()?, h.parse()?),
        None => (256u32, 192u32),
    };
    let mut scene = Scene::default();
    let floor = Mesh::new(
        vec![[-2.0, 0.0, -2.0], [2.0, 0.0, -2.0], [2.0, 0.0, 2.0], [-2.0, 0.0, 2.0]],
        vec![[0, 2, 1], [0, 3, 2]],
        None,
    )?;
    let white = Material {
        base_color: [0.8, 0.8, 0.8],
        ..Material::default()
    };
    let red = Material {
        base_color: [0.8, 0.1, 0.08],
        roughness: 0.9,
        ..Material::default()
    };
    scene.add(&floor, white)?;
    scene.add(&common::cube_at([-1.2, 0.0, -0.6], 0.9), red)?;
    scene.add(&common::cube_at([0.3, 0.0, -0.2], 0.6), white)?;
    scene.add_light(Light {
        position: [0.0, 2.5, 1.0],
        ..Light::new(LightKind::Point, 12.0, [1.0, 0.95, 0.9])?
    })?;
    scene.camera = Some(Camera {
        eye: [0.5, 2.2, 4.0],
        target: [0.0, 0.4, 0.0],
        up: [0.0, 1.0, 0.0],
        fov_y: 40.0,
    });
    let builder = Builder::new(Arc::new(Voxelizer::new(Context::shared()?)));
    let opts = RenderOptions {
        levels: 7,
        ..RenderOptions::default()
    };
    let mut renderer = Renderer::new(&builder, scene, opts, &mut |_, _| {})?;
    let frame = renderer.render(width, height, None)?;
    // Linear radiance to 8-bit sRGB through a Reinhard tone map.
    let srgb = |v: f32| {
        let x = (v / (1.0 + v)).clamp(0.0, 1.0);
        let s = if x <= 0.0031308 {
            12.92 * x
        } else {
            1.055 * x.powf(1.0 / 2.4) - 0.055
        };
        (s * 255.0).round() as u8
    };
    let pixels: Vec<u8> = frame.output("color")?.iter().flatten().map(|&v| srgb(v)).collect();
    image::save_buffer(out, &pixels, width, height, image::ExtendedColorType::Rgb8)?;
    let gpu: f64 = renderer
        .timings()
        .iter()
        .filter(|(k, _)| k == "frame_total")
        .map(|t| t.1)
        .sum();
    println!("{out}: {width}x{height}, frame {gpu:.1} ms on the GPU");
    Ok(())
}
