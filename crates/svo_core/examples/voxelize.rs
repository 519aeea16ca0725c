//! Voxelizes a glTF/GLB file (or a built-in cube) and prints what came out.
//!
//! cargo run --release -p svo_core --example voxelize -- [MESH.glb] [RESOLUTION] [thin|conservative]

mod common;

use svo_core::{Context, Mode, VoxelizeOptions, Voxelizer};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mesh = common::mesh_or_cube(args.first())?;
    let resolution = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(128);
    let mode: Mode = args
        .get(2)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(Mode::Conservative);
    let ctx = Context::shared()?;
    println!("adapter: {} ({}, {})", ctx.info.name, ctx.info.backend, ctx.info.driver);
    let voxelizer = Voxelizer::new(ctx);
    let voxels = voxelizer.voxelize(&mesh, &VoxelizeOptions::new(resolution, mode), &mut |_, _| {})?;
    println!(
        "{} triangles -> {} fragments -> {} voxels at {resolution}^3 ({mode:?})",
        mesh.triangles.len(),
        voxels.fragments,
        voxels.len()
    );
    for (stage, ms) in &voxels.timings {
        println!("  {stage:>8}: {ms:8.2} ms");
    }
    Ok(())
}
