//! The voxel grid: a cube of edge `size` at `origin` split into `resolution`^3 voxels; and what
//! every pass of a build shares on the GPU (`shaders/common/grid.wgsl`): the grid's parameters,
//! the counters and the indirect dispatch arguments written from them.

use super::Mode;
use crate::error::{Result, SvoError};
use crate::gpu::{Context, Profiler};
use crate::mesh::Mesh;
use wgpu::BufferUsages as U;

/// Voxel (i, j, k) is the closed box origin + h * [i, i+1] x [j, j+1] x [k, k+1], h = size / resolution.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Grid {
    pub origin: [f32; 3],
    pub size: f32,
    pub resolution: u32,
}

/// Largest resolution the 16-bit packed fragment coordinates hold.
pub const MAX_RESOLUTION: u32 = 65535;

impl Grid {
    pub fn voxel_size(&self) -> f32 {
        self.size / self.resolution as f32
    }

    /// Octree depth L with 2^L >= resolution (at least 1).
    pub fn levels(&self) -> u32 {
        (32 - (self.resolution.max(2) - 1).leading_zeros()).max(1)
    }

    /// The grid for `mesh`: the given cube, or the bounding cube with 1.5 voxels of margin.
    pub fn resolve(
        mesh: &Mesh,
        resolution: u32,
        origin: Option<[f32; 3]>,
        size: Option<f32>,
        max_resolution: u32,
    ) -> Result<Grid> {
        if resolution == 0 || resolution > max_resolution {
            return Err(SvoError::InvalidArgument(format!(
                "resolution must be between 1 and {max_resolution} on this device, not {resolution}"
            )));
        }
        let (lo, hi) = mesh.bounds();
        let r = resolution as f64;
        let size = match size {
            Some(s) if s.is_finite() && s > 0.0 => s,
            Some(s) => {
                return Err(SvoError::InvalidArgument(format!(
                    "size must be a positive finite number, not {s}"
                )))
            }
            None => {
                let extent = (0..3).map(|a| (hi[a] - lo[a]) as f64).fold(0.0, f64::max);
                if extent <= 0.0 {
                    return Err(SvoError::InvalidMesh(
                        "the mesh has zero extent (all vertices coincide): pass origin and size for its grid".into(),
                    ));
                }
                // 1.5 empty voxels on each side (fewer on tiny grids): the outermost layer stays empty.
                let margin = (r / 4.0).min(1.5);
                (extent * r / (r - 2.0 * margin)) as f32
            }
        };
        let origin = match origin {
            Some(o) if o.iter().all(|c| c.is_finite()) => o,
            Some(o) => return Err(SvoError::InvalidArgument(format!("origin must be finite, not {o:?}"))),
            None => std::array::from_fn(|a| ((lo[a] as f64 + hi[a] as f64) * 0.5 - size as f64 * 0.5) as f32),
        };
        if !(resolution as f32 / size).is_finite() {
            return Err(SvoError::InvalidArgument(format!(
                "a grid of size {size} is too small for float32 voxel coordinates at resolution \
                 {resolution}: scale the mesh up or pass a larger size"
            )));
        }
        Ok(Grid {
            origin,
            size,
            resolution,
        })
    }
}

/// Mirrors `GridParams` in `shaders/common/grid.wgsl` (128 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GridParams {
    pub origin: [f32; 3],
    pub inv_h: f32,
    pub resolution: u32,
    pub levels: u32,
    pub mode: u32,
    pub tri_count: u32,
    pub frag_capacity: u32,
    pub node_capacity: u32,
    pub voxel_capacity: u32,
    pub eps: f32,
    pub has_colors: u32,
    pub voxel_count: u32,
    pub list_capacity: u32,
    pub has_surface: u32,
    /// The box of voxels kept, `clip_lo <= c < clip_hi` (a tile of a tiled build; else the grid).
    pub clip_lo: [u32; 3],
    pub pad0: u32,
    pub clip_hi: [u32; 3],
    /// The triangles `chunk_start..chunk_end` of the batch that one raster chunk covers.
    pub chunk_start: u32,
    pub chunk_end: u32,
    /// Triangles whose pixel footprint is at most this are voxelized by the compute pass.
    pub small_pixels: u32,
    /// Slots of the insertion's hash table of voxels, minus one (a power of two minus one).
    pub hash_mask: u32,
    /// 1 where the build voxelizes a batch of meshes, each in its slot (`shaders/common/grid.wgsl`).
    pub batched: u32,
    /// log2 of the slots a side, and of a slot's side in voxels.
    pub slot_bits: u32,
    pub slot_scale: u32,
    pub pad1: [u32; 2],
}

impl GridParams {
    /// The grid's parameters (capacities and counts are set as the build goes).
    pub fn new(grid: &Grid, mode: Mode) -> GridParams {
        let r = grid.resolution;
        GridParams {
            origin: grid.origin,
            inv_h: r as f32 / grid.size,
            resolution: r,
            levels: grid.levels(),
            mode: (mode == Mode::Conservative) as u32,
            eps: super::conservative_eps(r),
            clip_hi: [r; 3],
            ..Default::default()
        }
    }
}

#[cfg(test)]
pub(crate) fn mirror() -> crate::shaders::Mirror {
    crate::shaders::mirror!(GridParams => "GridParams" in crate::shaders::VOXELIZE_SETUP;
        origin, inv_h, resolution, levels, mode, tri_count, frag_capacity, node_capacity,
        voxel_capacity, eps, has_colors, voxel_count, list_capacity, has_surface, clip_lo, clip_hi, chunk_start, chunk_end, small_pixels, hash_mask, batched, slot_bits, slot_scale)
}

// Counter indices and flags, as in shaders/common/grid.wgsl.
pub(crate) const C_FRAGS: usize = 0;
pub(crate) const C_NODE_TILES: usize = 1;
pub(crate) const C_VOXELS: usize = 2;
pub(crate) const C_FLAGS: usize = 3;
pub(crate) const C_UNIQUE: usize = 6;
pub(crate) const FLAG_FRAG_OVERFLOW: u32 = 1;
pub(crate) const FLAG_NODE_OVERFLOW: u32 = 2;
pub(crate) const FLAG_VOXEL_OVERFLOW: u32 = 4;

/// The counter indices and flags above, as the shaders declare them.
#[cfg(test)]
pub(crate) fn constants() -> Vec<crate::shaders::SharedConstant> {
    let stage = &crate::shaders::OCTREE_FLAG;
    let counters = [
        ("C_FRAGS", C_FRAGS),
        ("C_NODE_TILES", C_NODE_TILES),
        ("C_VOXELS", C_VOXELS),
        ("C_FLAGS", C_FLAGS),
        ("C_UNIQUE", C_UNIQUE),
    ];
    let flags = [
        ("FLAG_FRAG_OVERFLOW", FLAG_FRAG_OVERFLOW),
        ("FLAG_NODE_OVERFLOW", FLAG_NODE_OVERFLOW),
        ("FLAG_VOXEL_OVERFLOW", FLAG_VOXEL_OVERFLOW),
    ];
    let mut v: Vec<crate::shaders::SharedConstant> = counters.map(|(n, c)| (n, stage, c as f64)).to_vec();
    v.extend(flags.map(|(n, c)| (n, stage, c as f64)));
    v
}

/// What every pass of a build binds first: the grid's parameters (binding 0), the counters
/// and the indirect dispatch arguments the passes write from them; and the counters as last
/// read back.
pub(crate) struct GridBuffers {
    pub params: GridParams,
    pub params_buffer: wgpu::Buffer,
    pub counters: wgpu::Buffer,
    pub args: wgpu::Buffer,
    /// A batch's fragments per mesh, counted by the merge (a small unused buffer otherwise).
    pub slot_frags: wgpu::Buffer,
    staging: wgpu::Buffer,
    pub last: [u32; 8],
}

impl GridBuffers {
    /// The buffers of a build that starts with tile 0 (the root) allocated.
    pub fn new(ctx: &Context, params: GridParams) -> Result<GridBuffers> {
        let start = [0u32, 1, 0, 0, 0, 0, 0, 0];
        let b = GridBuffers {
            params,
            params_buffer: ctx.buffer(
                "svo.voxelize.grid",
                std::mem::size_of::<GridParams>() as u64,
                U::STORAGE | U::COPY_DST,
            )?,
            counters: ctx.storage_with("svo.voxelize.counters", bytemuck::cast_slice(&start), U::COPY_SRC)?,
            args: ctx.buffer("svo.voxelize.indirect", 64, U::STORAGE | U::INDIRECT)?,
            slot_frags: ctx.buffer("svo.voxelize.slot_fragments", 16, U::STORAGE)?,
            staging: ctx.buffer("svo.voxelize.counters.readback", 32, U::MAP_READ | U::COPY_DST)?,
            last: start,
        };
        b.write_params(ctx);
        Ok(b)
    }

    /// Uploads `params` for the passes submitted next.
    pub fn write_params(&self, ctx: &Context) {
        ctx.queue
            .write_buffer(&self.params_buffer, 0, bytemuck::bytes_of(&self.params));
    }

    /// Sets counters `at..` to `values` for the passes submitted next.
    pub fn set_counters(&self, ctx: &Context, at: usize, values: &[u32]) {
        ctx.queue
            .write_buffer(&self.counters, (at * 4) as u64, bytemuck::cast_slice(values));
    }

    /// Binding entries 0 (parameters), then the counters and the arguments at the given bindings.
    pub fn entries(&self, counters: u32, args: Option<u32>) -> Vec<(u32, wgpu::BindingResource<'_>)> {
        let mut e = vec![
            (0, self.params_buffer.as_entire_binding()),
            (counters, self.counters.as_entire_binding()),
        ];
        e.extend(args.map(|a| (a, self.args.as_entire_binding())));
        e
    }

    /// The own group of an `indirect_args.wgsl` pipeline: parameters, counters, arguments.
    pub fn args_group(&self, ctx: &Context, pipe: &wgpu::ComputePipeline) -> wgpu::BindGroup {
        let entries = [
            (0, self.params_buffer.as_entire_binding()),
            (1, self.counters.as_entire_binding()),
            (2, self.args.as_entire_binding()),
        ];
        crate::gpu::bind(ctx, pipe, "svo.indirect_args", &entries)
    }

    /// Submits `enc` with a copy of the counters, waits, and keeps them in `last`.
    pub fn submit_and_read(&mut self, ctx: &Context, mut enc: wgpu::CommandEncoder, prof: &mut Profiler) -> Result<()> {
        enc.copy_buffer_to_buffer(&self.counters, 0, &self.staging, 0, 32);
        prof.resolve(&mut enc);
        ctx.queue.submit([enc.finish()]);
        let v: Vec<u32> = ctx.map_read_with(&self.staging, |b| bytemuck::pod_collect_to_vec(&b[..32]))?;
        prof.collect(ctx)?;
        self.last = std::array::from_fn(|i| v[i]);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_cover_the_resolution() {
        for (r, l) in [
            (1, 1),
            (2, 1),
            (3, 2),
            (4, 2),
            (5, 3),
            (512, 9),
            (513, 10),
            (2048, 11),
            (4096, 12),
        ] {
            let g = Grid {
                origin: [0.0; 3],
                size: 1.0,
                resolution: r,
            };
            assert_eq!(g.levels(), l, "resolution {r}");
            assert!(1u64 << g.levels() >= r as u64);
        }
    }

    #[test]
    fn default_grid_has_a_margin() {
        let mesh = Mesh::new(vec![[0.0; 3], [2.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]], None).unwrap();
        let g = Grid::resolve(&mesh, 64, None, None, 4096).unwrap();
        let h = g.voxel_size();
        assert!((g.origin[0] + h * 1.5).abs() < h * 1e-3, "{g:?}");
        assert!((g.origin[0] + g.size - 2.0 - 1.5 * h).abs() < h * 1e-3);
        assert!(Grid::resolve(&mesh, 0, None, None, 4096).is_err());
        assert!(Grid::resolve(&mesh, 5000, None, None, 4096).is_err());
        assert!(Grid::resolve(&mesh, 8, None, Some(-1.0), 4096).is_err());
    }
}
