//! The node pool of a build (`shaders/common/nodes_*.wgsl`): paged storage buffers of 2x2x2 node
//! tiles that grow as insertion needs, and each tile's metadata.

use crate::error::{Result, SvoError};
use crate::gpu::{Context, Growable};
use wgpu::BufferUsages as U;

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
