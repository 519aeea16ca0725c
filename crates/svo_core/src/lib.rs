//! svo_core: a GPU sparse-voxel-octree engine on wgpu, after Crassin & Green's *Octree-Based
//! Sparse Voxelization Using the GPU Hardware Rasterizer* and Crassin et al.'s *Interactive
//! Indirect Illumination Using Voxel Cone Tracing*.
//!
//! The pipeline, one module per stage, each named like its shaders in `shaders/`:
//! [`voxelize`] (the hardware rasterizer turns triangles into voxel fragments and merges them,
//! thin or conservative) → [`octree`] (the sparse octree built top-down on the GPU, MIP-mapped
//! into bricks of a 3D texture sampled by the hardware trilinear filter) → [`render`] (light
//! pass, radiance filtering and the camera pass's cones: global illumination as linear
//! radiance). [`gpu`] holds the context, its settings and the profiler; [`mesh`] the meshes and
//! their loaders.
//!
//! Three jobs, each an example in `examples/` (`cargo run --release -p svo_core --example
//! voxelize|octree|render`):
//!
//! ```no_run
//! use std::sync::Arc;
//! use svo_core::{Builder, Context, Mesh, Mode, OctreeOptions, RenderOptions, Renderer, Scene, Material,
//!                Light, LightKind, VoxelizeOptions, Voxelizer};
//!
//! let ctx = Context::shared()?; // lavapipe where there is no GPU
//! let mesh = Mesh::new(vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]], None)?;
//!
//! // 1. Voxelize: the occupied voxels of a 64^3 grid, sorted, with colour, normal and coverage.
//! let voxelizer = Arc::new(Voxelizer::new(ctx));
//! let voxels = voxelizer.voxelize(&mesh, &VoxelizeOptions::new(64, Mode::Conservative), &mut |_, _| {})?;
//! println!("{} voxels", voxels.len());
//!
//! // 2. Build the sparse voxel octree (2^7 voxels a side) and sample it at a point.
//! let builder = Builder::new(voxelizer);
//! let opts = OctreeOptions { levels: 7, mode: Mode::Conservative, origin: None, size: None, keep_leaves: false };
//! let octree = builder.build(&mesh, &opts, &mut |_, _| {})?;
//! let rgba = octree.sample(&[[0.3, 0.3, 0.0]], 0.0)?;
//!
//! // 3. Render a scene with voxel cone traced global illumination.
//! let mut scene = Scene::default();
//! scene.add(&mesh, Material::default())?;
//! scene.add_light(Light { position: [0.3, 0.3, 1.0], ..Light::new(LightKind::Point, 1.0, [1.0; 3])? })?;
//! let mut renderer = Renderer::new(&builder, scene, RenderOptions::default(), &mut |_, _| {})?;
//! let frame = renderer.render(256, 256, None)?; // the scene's camera, else one framing it
//! let color: Vec<[f32; 3]> = frame.output("color")?; // linear radiance, row 0 at the top
//! # Ok::<(), svo_core::SvoError>(())
//! ```
//!
//! Errors are [`SvoError`]s; wgpu's own errors are captured and returned, never panics.

pub mod build;
pub mod camera;
pub mod error;
pub mod gpu;
pub mod mesh;
pub mod octree;
pub mod reference;
pub mod render;
pub mod shaders;
#[cfg(feature = "view")]
pub mod view;
pub mod voxelize;

pub use build::{Builder, OctreeOptions, StaticOctree, Voxelizer};
pub use camera::Camera;
pub use error::{Result, SvoError};
pub use gpu::{Context, DeviceInfo};
pub use mesh::{load_gltf, load_obj, Mesh, GLTF_EXTENSIONS};
pub use octree::Octree;
pub use render::{
    load_scene, Frame, FrameTweaks, Light, LightKind, Material, RadianceFilter, RenderOptions, Renderer, Scene,
};
pub use voxelize::{conservative_eps, Grid, Mode, VoxelizeOptions, Voxels};
