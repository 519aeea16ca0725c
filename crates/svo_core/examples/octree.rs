//! Builds the sparse voxel octree of a mesh (or a built-in cube) on the GPU and samples it.
//!
//! cargo run --release -p svo_core --example octree -- [MESH.glb|MESH.obj] [LEVELS]

mod common;

use std::sync::Arc;
use svo_core::{Builder, Context, Mode, OctreeOptions, Voxelizer};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mesh = common::mesh_or_cube(args.first())?;
    let levels = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(6);
    let builder = Builder::new(Arc::new(Voxelizer::new(Context::shared()?)));
    let opts = OctreeOptions {
        levels,
        mode: Mode::Conservative,
        origin: None,
        size: None,
        keep_leaves: false,
    };
    let octree = builder.build(&mesh, &opts, &mut |_, _| {})?;
    println!(
        "{} triangles -> octree of {} levels: {:?} nodes per level, {} bricks, {:.2} MiB on the GPU",
        mesh.triangles.len(),
        octree.levels,
        octree.level_nodes,
        octree.brick_count(),
        octree.memory_bytes() as f64 / (1 << 20) as f64
    );
    // Premultiplied RGBA through the hardware trilinear filter, at the finest level and two
    // levels up, at the centres of the first triangles (on the surface, where the voxels are).
    let points: Vec<[f32; 3]> = mesh
        .triangles
        .iter()
        .take(4)
        .map(|t| std::array::from_fn(|a| t.iter().map(|&v| mesh.positions[v as usize][a]).sum::<f32>() / 3.0))
        .collect();
    for lod in [0.0, 2.0] {
        let values = octree.sample(&points, lod)?;
        println!("lod {lod}: {values:.3?}");
    }
    for (stage, ms) in &octree.timings {
        println!("  {stage:>13}: {ms:8.2} ms");
    }
    Ok(())
}
