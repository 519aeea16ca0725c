//! Sparse voxelization on the hardware rasterizer: the stages before and after the octree
//! insertion (`crate::octree`'s insert), which [`crate::build::Voxelizer`] drives.
//!
//! [`Grid`]: the grid, and what every pass of a build shares on the GPU; `raster`: per batch of
//! triangles a setup pass (voxel-space triangle, dominant axis, raster polygon, fragment bound),
//! then per chunk whose fragment bound fits one list a render pass that appends voxel
//! fragments; `merge`: the fragments merged into their voxels' sums (found through the octree's
//! leaves) and the sums turned into values; `split`, `sort`: triangles too large for one list
//! split, the voxels read back sorted.

mod grid;
mod merge;
mod raster;
mod sort;
mod split;

pub use grid::{Grid, MAX_RESOLUTION};
pub(crate) use grid::{
    GridBuffers, GridParams, C_FLAGS, C_FRAGS, C_NODE_TILES, C_UNIQUE, C_VOXELS, FLAG_FRAG_OVERFLOW,
    FLAG_NODE_OVERFLOW, FLAG_VOXEL_OVERFLOW,
};
pub(crate) use merge::{touched_values, Merge, VoxelValues};
pub(crate) use raster::{plan_chunks, Chunk, FragmentList, Raster, RasterInput, BATCH, FRAG_BYTES};
pub(crate) use sort::sort;
pub(crate) use split::split_large;
#[cfg(test)]
pub(crate) use {grid::constants, raster::TRI_BYTES};

/// The voxelizer's structs that mirror WGSL ones.
#[cfg(test)]
pub(crate) fn mirrors() -> Vec<crate::shaders::Mirror> {
    vec![grid::mirror()]
}

/// The conservative mode's tolerance for float32 rounding of positions and products, in voxels
/// of a grid of `resolution` a side (it grows with the resolution): a voxel that comes within
/// twice this distance of a triangle without touching it may be reported (once for the grown
/// box, once for the bound of the plane's depth error). The CPU references use it too.
pub fn conservative_eps(resolution: u32) -> f32 {
    1e-5 + resolution as f32 * 1e-6
}

/// Conservative: every voxel whose closed box meets a triangle.
/// Thin: every voxel whose three axis-aligned centre lines (length 1 through its centre) a triangle
/// crosses. Along the dominant axis that is standard rasterization at pixel centres; the other two
/// axes add the voxels it misses where neighbouring triangles project along different axes, which
/// makes the result 6-separating (a closed mesh gives a shell no 6-connected path crosses).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    Thin,
    Conservative,
}

impl std::str::FromStr for Mode {
    type Err = crate::SvoError;
    fn from_str(s: &str) -> crate::Result<Mode> {
        match s {
            "thin" => Ok(Mode::Thin),
            "conservative" => Ok(Mode::Conservative),
            _ => Err(crate::SvoError::InvalidArgument(format!(
                "mode must be \"thin\" or \"conservative\", not {s:?}"
            ))),
        }
    }
}

/// What to voxelize into: resolution and mode, and optionally the grid cube (default: the mesh's
/// bounding cube with 1.5 voxels of margin on each side).
#[derive(Clone, Debug)]
pub struct VoxelizeOptions {
    pub resolution: u32,
    pub mode: Mode,
    pub origin: Option<[f32; 3]>,
    pub size: Option<f32>,
}

impl VoxelizeOptions {
    pub fn new(resolution: u32, mode: Mode) -> Self {
        VoxelizeOptions {
            resolution,
            mode,
            origin: None,
            size: None,
        }
    }
}

/// One entry per occupied voxel, sorted by (x, y, z).
#[derive(Clone, Debug, Default)]
pub struct Voxels {
    pub coords: Vec<[u32; 3]>,
    /// Mean colour of the voxel's fragments (RGBA8, rounded).
    pub colors: Vec<[u8; 4]>,
    /// Normalised mean of the fragments' face normals (zero where they cancel or are degenerate).
    pub normals: Vec<[f32; 3]>,
    /// Fraction of the standard 4x MSAA sample positions of the voxel's pixel covered by any of its
    /// triangles in their dominant projections (0 where a triangle only grazes the pixel).
    pub coverage: Vec<f32>,
    pub grid: Grid,
    /// GPU milliseconds per stage from timestamp queries, then `total` (their sum) and `wall`.
    pub timings: Vec<(String, f64)>,
    /// Voxel fragments emitted by the rasterizer.
    pub fragments: u64,
}

impl Voxels {
    pub fn len(&self) -> usize {
        self.coords.len()
    }

    pub fn is_empty(&self) -> bool {
        self.coords.is_empty()
    }
}
