//! GPU buffers that grow on demand: the node pool, the voxel store and the voxel accumulators. Growing keeps the contents, so an overflowing pass can simply be run again.

use crate::error::{Result, SvoError};
use crate::gpu::Context;
use wgpu::BufferUsages as U;

/// A set of parallel storage buffers holding `cap` entries each (entry width per buffer).
pub struct Growable {
    label: &'static str,
    widths: &'static [u64],
    pub cap: u32,
    pub bufs: Vec<wgpu::Buffer>,
}

impl Growable {
    pub const fn new(label: &'static str, widths: &'static [u64]) -> Growable {
        Growable {
            label,
            widths,
            cap: 0,
            bufs: Vec::new(),
        }
    }

    /// Most entries one binding of the widest buffer holds.
    pub fn max_entries(&self, ctx: &Context) -> u32 {
        let binding = ctx
            .limits
            .max_storage_buffer_binding_size
            .min(ctx.limits.max_buffer_size);
        let widest = self.widths.iter().copied().max().unwrap_or(4);
        (binding / widest).min(i32::MAX as u64) as u32
    }

    /// Holds at least `need` entries. When it must (re)allocate it takes at least `hint` (the
    /// expected total) and at least double, so repeated growth stays rare; old contents are kept.
    pub fn ensure(&mut self, ctx: &Context, need: u32, hint: u32) -> Result<()> {
        if need <= self.cap && !self.bufs.is_empty() {
            return Ok(());
        }
        let max = self.max_entries(ctx);
        if need > max {
            return Err(SvoError::OutOfMemory(format!(
                "the {} needs {need} entries, more than this device binds at once ({max}): lower the resolution",
                self.label
            )));
        }
        let cap = (need as u64 * 5 / 4)
            .max(self.cap as u64 * 2)
            .max(hint as u64)
            .clamp(1, max as u64) as u32;
        let bufs: Vec<wgpu::Buffer> = self
            .widths
            .iter()
            .map(|w| ctx.buffer(self.label, cap as u64 * w, U::STORAGE | U::COPY_SRC | U::COPY_DST))
            .collect::<Result<_>>()?;
        if !self.bufs.is_empty() {
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            for (old, new) in self.bufs.iter().zip(&bufs) {
                enc.copy_buffer_to_buffer(old, 0, new, 0, old.size());
            }
            ctx.queue.submit([enc.finish()]);
        }
        self.cap = cap;
        self.bufs = bufs;
        Ok(())
    }
}

/// Node pool: 2x2x2 tiles of node words (32 bytes a tile), and each tile's metadata (the
/// coordinates and level of the node whose children it holds; 8 bytes).
pub fn node_pool() -> Growable {
    Growable::new("octree node pool", &[32, 8])
}

/// The create list of one level: (node, fragment) of each newly flagged node. A level flags at
/// most as many new nodes as the chunk adds voxels, so it is sized like the voxel store.
pub fn create_list() -> Growable {
    Growable::new("octree create list", &[8])
}

/// Voxel store: packed x | y << 16 and z of each allocated voxel.
pub fn voxel_store() -> Growable {
    Growable::new("voxel store", &[4, 4])
}

/// Per-voxel sums: r, g, b, a, nx, ny, nz, count << 4 | coverage mask.
pub fn accumulators() -> Growable {
    Growable::new("voxel accumulators", &[4; 8])
}
