//! svo_core: a GPU sparse-voxel-octree engine on wgpu.
//!
//! Triangle meshes are voxelized in one pass of the hardware rasterizer (dominant-axis projection,
//! thin or conservative), the voxel fragments are inserted top-down into a sparse octree built
//! on the GPU, and the leaves merge the fragments' colours, normals and coverage with atomics.
//!
//! ```no_run
//! use svo_core::{Context, Mesh, Voxelizer, VoxelizeOptions, Mode};
//! let ctx = Context::shared()?;
//! let mesh = Mesh::new(vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]], None)?;
//! let voxels = Voxelizer::new(ctx).voxelize(&mesh, &VoxelizeOptions::new(64, Mode::Conservative), &mut |_, _| {})?;
//! println!("{} voxels", voxels.len());
//! # Ok::<(), svo_core::SvoError>(())
//! ```

pub mod error;
pub mod gpu;
pub mod mesh;
pub mod octree;
pub mod render;
pub mod shaders;
pub mod voxelize;

pub use error::{Result, SvoError};
pub use gpu::{Context, DeviceInfo};
pub use mesh::{load_gltf, load_obj, Mesh};
pub use octree::{Builder, Camera, Octree, OctreeOptions};
pub use render::{load_scene, Frame, Light, LightKind, Material, RadianceFilter, RenderOptions, Renderer, Scene};
pub use voxelize::{Grid, Mode, VoxelizeOptions, Voxelizer, Voxels};
