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
        let binding = ctx.max_binding();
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

/// Node pages a shader binds (bindings 16-19, `shaders/common/nodes_*.wgsl`).
pub const NODE_PAGES: usize = 4;

/// The node pool: 2x2x2 tiles of node words (32 bytes a tile) in pages of `page_tiles` tiles,
/// one storage binding each, so a pool may exceed one binding; and each tile's metadata (the
/// coordinates and level of the node whose children it holds; 8 bytes) in one buffer.
pub struct NodePool {
    pub page_tiles: u32,
    pub cap: u32,
    pub pages: Vec<wgpu::Buffer>,
    pub meta: Growable,
    dummy: wgpu::Buffer,
}

impl NodePool {
    pub fn new(ctx: &Context) -> Result<NodePool> {
        Ok(NodePool {
            page_tiles: ctx.node_page_tiles(),
            cap: 0,
            pages: Vec::new(),
            meta: Growable::new("octree tile metadata", &[8]),
            dummy: ctx.buffer("svo.octree.nodes.unused_page", 32, U::STORAGE)?,
        })
    }

    /// Most tiles this device's bindings hold.
    pub fn max_tiles(&self, ctx: &Context) -> u32 {
        (self.page_tiles as u64 * NODE_PAGES as u64).min(self.meta.max_entries(ctx) as u64) as u32
    }

    /// Holds at least `need` tiles (growth as `Growable::ensure`; old contents are kept).
    pub fn ensure(&mut self, ctx: &Context, need: u32, hint: u32) -> Result<()> {
        if need <= self.cap && !self.pages.is_empty() {
            return Ok(());
        }
        let max = self.max_tiles(ctx);
        if need > max {
            return Err(SvoError::OutOfMemory(format!(
                "the octree node pool needs {need} tiles, more than this device holds ({max} in {NODE_PAGES} \
                 bindings of {} tiles): lower the levels",
                self.page_tiles
            )));
        }
        let cap = (need as u64 * 5 / 4)
            .max(self.cap as u64 * 2)
            .max(hint as u64)
            .clamp(1, max as u64) as u32;
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        let mut pages = Vec::new();
        for p in 0..cap.div_ceil(self.page_tiles) {
            let tiles = (cap - p * self.page_tiles).min(self.page_tiles) as u64;
            match self.pages.get(p as usize) {
                // A full page keeps its buffer.
                Some(old) if old.size() == tiles * 32 => pages.push(old.clone()),
                old => {
                    let page = ctx.buffer("svo.octree.nodes", tiles * 32, U::STORAGE | U::COPY_SRC | U::COPY_DST)?;
                    if let Some(old) = old {
                        enc.copy_buffer_to_buffer(old, 0, &page, 0, old.size());
                    }
                    pages.push(page);
                }
            }
        }
        ctx.queue.submit([enc.finish()]);
        self.meta.ensure(ctx, cap, cap)?;
        self.pages = pages;
        self.cap = cap;
        Ok(())
    }

    /// Bind group entries 16-19 for `pages` (unused ones bound to a dummy buffer).
    pub fn entries<'a>(pages: &'a [wgpu::Buffer], dummy: &'a wgpu::Buffer) -> Vec<(u32, wgpu::BindingResource<'a>)> {
        (0..NODE_PAGES)
            .map(|i| (16 + i as u32, pages.get(i).unwrap_or(dummy).as_entire_binding()))
            .collect()
    }

    pub fn page_entries(&self) -> Vec<(u32, wgpu::BindingResource<'_>)> {
        Self::entries(&self.pages, &self.dummy)
    }

    pub fn dummy(&self) -> &wgpu::Buffer {
        &self.dummy
    }
}

/// The create list of one level: (node, fragment) of each newly flagged node (at most one per
/// fragment of the chunk).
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
