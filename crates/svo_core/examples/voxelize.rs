//! Voxelizes a glTF/GLB file (or a built-in cube) and prints what came out.
//!
//! cargo run --release -p svo_core --example voxelize -- [MESH.glb] [RESOLUTION] [thin|conservative]

use svo_core::{load_gltf, Context, Mesh, Mode, VoxelizeOptions, Voxelizer};

fn cube() -> Mesh {
    let p: Vec<[f32; 3]> = (0..8)
        .map(|i| [(i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32])
        .collect();
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let tris = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    Mesh::new(p, tris, None).expect("valid cube")
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mesh = match args.first() {
        Some(path) if path.ends_with(".glb") || path.ends_with(".gltf") => load_gltf(path)?,
        _ => cube(),
    };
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
