//! The node pool of a build (`shaders/common/nodes_*.wgsl`): paged storage buffers of 2x2x2 node
//! tiles that grow as insertion needs, and each tile's metadata.

use crate::error::{Result, SvoError};
use crate::gpu::{grown_capacity, Context, Growable};
use crate::shaders::{SharedGroup, NODES_READ_GROUP, NODES_WRITE_GROUP};
use wgpu::BufferUsages as U;

/// Node pages a shader binds (group 1 of `shaders/common/nodes_*.wgsl`).
pub const NODE_PAGES: usize = 4;

/// The node pool: 2x2x2 tiles of node words (32 bytes a tile) in pages of `page_tiles` tiles,
/// one storage binding each, so a pool may exceed one binding; and each tile's metadata (the
/// coordinates and level of the node whose children it holds; 8 bytes) in one buffer. Its bind
/// groups (read-only and writable) are made when the pages change.
pub struct NodePool {
    pub page_tiles: u32,
    pub cap: u32,
    pub pages: Vec<wgpu::Buffer>,
    pub meta: Growable,
    dummy: wgpu::Buffer,
    groups: Option<[wgpu::BindGroup; 2]>,
}

impl NodePool {
    pub fn new(ctx: &Context) -> Result<NodePool> {
        Ok(NodePool {
            page_tiles: ctx.node_page_tiles(),
            cap: 0,
            pages: Vec::new(),
            meta: Growable::new("octree tile metadata", &[8]),
            dummy: ctx.buffer("svo.octree.nodes.unused_page", 32, U::STORAGE)?,
            groups: None,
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
        let cap = grown_capacity(need, self.cap, hint, max);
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
        let group = |g| nodes_group(ctx, g, &pages, &self.dummy);
        self.groups = Some([group(&NODES_READ_GROUP), group(&NODES_WRITE_GROUP)]);
        self.pages = pages;
        self.cap = cap;
        Ok(())
    }

    /// The pool's read-only group 1 (after the first [`NodePool::ensure`]).
    pub fn read_group(&self) -> &wgpu::BindGroup {
        &self.groups.as_ref().expect("the pool holds pages")[0]
    }

    /// The pool's writable group 1 (after the first [`NodePool::ensure`]).
    pub fn write_group(&self) -> &wgpu::BindGroup {
        &self.groups.as_ref().expect("the pool holds pages")[1]
    }

    pub fn dummy(&self) -> &wgpu::Buffer {
        &self.dummy
    }
}

/// Group 1 of the node pool (`group`: read-only or writable) over `pages`, unused ones bound to
/// `dummy`.
pub fn nodes_group(
    ctx: &Context,
    group: &SharedGroup,
    pages: &[wgpu::Buffer],
    dummy: &wgpu::Buffer,
) -> wgpu::BindGroup {
    group.bind(
        ctx,
        (0..NODE_PAGES).map(|i| pages.get(i).unwrap_or(dummy).as_entire_binding()),
    )
}
