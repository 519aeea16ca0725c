//! The drivers of the pipeline: the [`Voxelizer`] (raster, octree insertion, merge: voxels) and
//! the octree [`Builder`] (the voxelizer's build, then the values and bricks). They sit above
//! `voxelize` and `octree`, whose stages they run in turn.

mod octree;
mod tiled;
mod update;
mod voxelizer;

pub use octree::{Builder, OctreeOptions, StaticOctree};
pub use tiled::{tile_bytes, tile_plan, TilePlan, Tiling, MIN_TILE_LEVELS, TILE_BYTES_PER_VOXEL};
#[cfg(test)]
pub(crate) use update::shared;
pub use update::Region;
pub(crate) use update::Updatable;
pub use voxelizer::Voxelizer;
