//! The sparse voxel octree of Crassin & Green, built and kept on the GPU.
//!
//! Node pool: a storage buffer of 2x2x2 node tiles, one word per node (bit 31: occupied, bits
//! 0..30: child tile, or at the finest level the voxel's index during the build). Tile 0 holds
//! only the root (word 0); the root's children are tile 1's. Brick pool: one rgba8unorm 3D texture
//! with a 3x3x3 brick per tile (the brick of the node whose children the tile holds), laid out as
//! described in `shaders/common/octree.wgsl`: shared, neighbour-consistent borders, so hardware
//! trilinear filtering is continuous across bricks. Values are premultiplied colour and opacity.

mod format;
mod insert;
mod nodes;
mod pipelines;
mod raycast;
mod sample;
pub(crate) mod tiles;
pub(crate) mod values;

pub use format::{file_version, FORMAT_VERSION, MAGIC};
pub(crate) use insert::{Insert, InsertPools};
pub use nodes::{nodes_group, NodePool, NODE_PAGES};
pub(crate) use pipelines::{node_pages, OctreePipelines};
pub use tiles::{morton, read_info, TileBlob, TiledInfo, TiledWriter, TILED_VERSION};

use crate::error::{Result, SvoError};
use crate::gpu::Context;
use crate::voxelize::Grid;
use std::sync::Arc;

/// The octree's structs that mirror WGSL ones.
#[cfg(test)]
pub(crate) fn mirrors() -> Vec<crate::shaders::Mirror> {
    use crate::shaders::{self, mirror};
    vec![
        mirror!(BrickLayout => "BrickLayout" in shaders::OCTREE_LEVELS; cols, rows, count, levels),
        sample::mirror(),
        raycast::mirror(),
    ]
}

/// Most levels an octree may have: 16-bit packed coordinates, 16 level lists.
pub const MAX_LEVELS: u32 = 15;

/// Mirrors `BrickLayout` in `shaders/common/octree.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct BrickLayout {
    /// Bricks per texture row, rows per slab.
    pub cols: u32,
    pub rows: u32,
    /// Bricks (tiles) in use, including tile 0.
    pub count: u32,
    pub levels: u32,
}

impl BrickLayout {
    /// A near-cubic arrangement of `count` bricks, refused where the texture would exceed `max_dim`.
    pub fn new(count: u32, levels: u32, max_dim: u32) -> Result<BrickLayout> {
        let side = ((count.max(1) as f64).cbrt().ceil() as u32).max(1);
        let layout = BrickLayout {
            cols: side,
            rows: side,
            count,
            levels,
        };
        layout.check(max_dim)?;
        Ok(layout)
    }

    /// The layout of `count` bricks arranged as `capacity` would be, so that up to `capacity`
    /// bricks keep their places as the count changes (an updatable octree's).
    pub fn with_room(count: u32, capacity: u32, levels: u32, max_dim: u32) -> Result<BrickLayout> {
        let full = BrickLayout::new(capacity.max(count), levels, max_dim)?;
        Ok(BrickLayout { count, ..full })
    }

    /// This arrangement holding `capacity` bricks (the texture an updatable octree allocates).
    pub fn holding(&self, capacity: u32) -> BrickLayout {
        BrickLayout {
            count: capacity.max(self.count),
            ..*self
        }
    }

    /// Refuses a layout whose texture exceeds `max_dim` texels on a side.
    pub fn check(&self, max_dim: u32) -> Result<()> {
        let [w, h, d] = self.extent();
        if w.max(h).max(d) > max_dim {
            return Err(SvoError::OutOfMemory(format!(
                "the brick pool needs {} bricks ({w}x{h}x{d} texels), more than this device's largest 3D \
                 texture ({max_dim} texels a side): lower the levels",
                self.count
            )));
        }
        Ok(())
    }

    /// Texture size in texels.
    pub fn extent(&self) -> [u32; 3] {
        let slabs = self.count.max(1).div_ceil(self.cols * self.rows);
        [3 * self.cols, 3 * self.rows, 3 * slabs]
    }

    pub fn bytes(&self) -> u64 {
        let [w, h, d] = self.extent();
        w as u64 * h as u64 * d as u64 * 4
    }
}

/// An octree on the GPU, with what the build measured.
pub struct Octree {
    pub(crate) ctx: Arc<Context>,
    pub(crate) pipes: Arc<OctreePipelines>,
    pub grid: Grid,
    pub levels: u32,
    /// Occupied nodes per level, 0 (root) ..= levels (leaves).
    pub level_nodes: Vec<u64>,
    /// Voxel fragments the rasterizer emitted.
    pub fragments: u64,
    /// GPU milliseconds in the seed's breakdown, then `total` and `wall`.
    pub timings: Vec<(String, f64)>,
    pub(crate) layout: BrickLayout,
    pub(crate) layout_buf: wgpu::Buffer,
    /// The node pool in pages (`octree::NodePool`), exactly sized.
    pub(crate) nodes: Vec<wgpu::Buffer>,
    pub(crate) bricks: wgpu::Texture,
    pub(crate) groups: OctreeGroups,
    /// What the renderer's light pass needs, kept where the build was asked to.
    pub(crate) leaves: Option<Leaves>,
    /// What an update in place needs (a dynamic scene's octree, `crate::build::update`).
    pub(crate) updatable: Option<crate::build::Updatable>,
}

/// The shared groups every reader of a built octree binds, made with it: its node pool
/// (read-only) and its layout, sampler and albedo bricks.
pub(crate) struct OctreeGroups {
    pub nodes: wgpu::BindGroup,
    pub albedo: wgpu::BindGroup,
}

impl OctreeGroups {
    pub fn new(
        ctx: &Context,
        pipes: &OctreePipelines,
        layout: &wgpu::Buffer,
        nodes: &[wgpu::Buffer],
        dummy: &wgpu::Buffer,
        bricks: &wgpu::Texture,
    ) -> OctreeGroups {
        let view = bricks.create_view(&Default::default());
        OctreeGroups {
            nodes: nodes::nodes_group(ctx, &crate::shaders::NODES_READ_GROUP, nodes, dummy),
            albedo: crate::shaders::ALBEDO_GROUP.bind(
                ctx,
                [
                    layout.as_entire_binding(),
                    wgpu::BindingResource::Sampler(&pipes.sampler),
                    wgpu::BindingResource::TextureView(&view),
                ],
            ),
        }
    }
}

/// A leaf's colour per node word (tiles x 8, zero where empty) and the lists the value passes walk.
pub(crate) struct Leaves {
    pub colors: wgpu::Buffer,
    pub lists: values::LevelLists,
}

impl Octree {
    pub fn resolution(&self) -> u32 {
        1 << self.levels
    }

    /// The pipeline constants of a stage that reads this octree's node pool (`NODE_PAGES` of
    /// `common/nodes_page.wgsl`): the pages it uses.
    pub(crate) fn node_constants(&self) -> [(&'static str, f64); 1] {
        [("NODE_PAGES", self.nodes.len().max(1) as f64)]
    }

    /// Occupied nodes of every level, root and leaves included.
    pub fn node_count(&self) -> u64 {
        self.level_nodes.iter().sum()
    }

    /// Bricks holding values: one per occupied non-leaf node.
    pub fn brick_count(&self) -> u64 {
        self.layout.count.saturating_sub(1) as u64
    }

    /// Node tiles allocated (tile 0, which holds the root, included).
    pub fn tile_count(&self) -> u32 {
        self.layout.count
    }

    /// GPU bytes held: the node pool and the brick pool texture (with an updatable octree's
    /// room for more tiles).
    pub fn memory_bytes(&self) -> u64 {
        let t = self.bricks.size();
        let bricks = t.width as u64 * t.height as u64 * t.depth_or_array_layers as u64 * 4;
        self.nodes.iter().map(|b| b.size()).sum::<u64>() + bricks
    }

    pub fn layout(&self) -> BrickLayout {
        self.layout
    }

    /// The node pool's words (8 a tile).
    pub fn read_nodes(&self) -> Result<Vec<u32>> {
        let mut left = self.layout.count as u64 * 32;
        // An updatable octree's pages have room beyond the tiles in use.
        let parts: Vec<(&wgpu::Buffer, u64)> = self
            .nodes
            .iter()
            .map(|page| {
                let n = page.size().min(left);
                left -= n;
                (page, n)
            })
            .collect();
        Ok(self.ctx.read_back::<u32>("svo.octree.nodes.readback", &parts)?.concat())
    }

    /// World-space box (min, max) of the occupied nodes of a coarse level (at most 6): the
    /// occupied space, to within 1/64 of the grid; the whole grid when the octree is empty.
    pub fn occupied_bounds(&self) -> Result<([f32; 3], [f32; 3])> {
        let upto = self.levels.min(6);
        let coords = level_coords_to(&self.read_nodes()?, self.levels, upto);
        let cell = self.grid.size / (1u32 << upto) as f32;
        let g = &self.grid;
        let last = &coords[upto as usize];
        if last.is_empty() {
            return Ok((g.origin, g.origin.map(|o| o + g.size)));
        }
        let lo: [f32; 3] =
            std::array::from_fn(|a| g.origin[a] + cell * last.iter().map(|c| c[a]).min().unwrap_or(0) as f32);
        let hi: [f32; 3] =
            std::array::from_fn(|a| g.origin[a] + cell * (last.iter().map(|c| c[a]).max().unwrap_or(0) + 1) as f32);
        Ok((lo, hi))
    }

    /// The occupied nodes of every level as coordinates in that level's grid (2^l per axis),
    /// sorted, from a depth-first walk of the node pool read back.
    pub fn all_level_coords(&self) -> Result<Vec<Vec<[u32; 3]>>> {
        Ok(level_coords(&self.read_nodes()?, self.levels))
    }
}

/// Occupied node coordinates per level of a node pool (`words`: 8 per tile, tile 0 = root).
pub fn level_coords(words: &[u32], levels: u32) -> Vec<Vec<[u32; 3]>> {
    level_coords_to(words, levels, levels)
}

/// As [`level_coords`], for levels 0 ..= `upto` only.
fn level_coords_to(words: &[u32], levels: u32, upto: u32) -> Vec<Vec<[u32; 3]>> {
    const FLAG: u32 = 0x8000_0000;
    let mut out = vec![Vec::new(); upto as usize + 1];
    if words.first().is_none_or(|w| w & FLAG == 0) {
        return out;
    }
    // (word index, level, coordinates)
    let mut stack = vec![(0usize, 0u32, [0u32; 3])];
    while let Some((n, l, c)) = stack.pop() {
        out[l as usize].push(c);
        if l == levels || l == upto {
            continue;
        }
        let child = (words[n] & !FLAG) as usize;
        for o in 0..8usize {
            let m = child * 8 + o;
            if words.get(m).is_some_and(|w| w & FLAG != 0) {
                let cc = [
                    2 * c[0] + (o & 1) as u32,
                    2 * c[1] + ((o >> 1) & 1) as u32,
                    2 * c[2] + ((o >> 2) & 1) as u32,
                ];
                stack.push((m, l + 1, cc));
            }
        }
    }
    for v in &mut out {
        v.sort_unstable();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brick_layout_holds_every_brick() {
        for count in [1u32, 2, 7, 8, 9, 27, 28, 1000, 545_000] {
            let l = BrickLayout::new(count, 9, 2048).unwrap();
            let [w, h, d] = l.extent();
            assert!((w / 3) * (h / 3) * (d / 3) >= count, "{count}");
            assert!(l.bytes() <= (count as u64 + 2 * l.cols as u64 * l.rows as u64) * 108 + 108);
        }
        assert!(BrickLayout::new(400_000_000, 12, 2048).is_err());
    }

    #[test]
    fn level_coords_walks_the_pool() {
        // Root -> tile 1; node (1,0,0) of level 1 -> tile 2 with leaf (3,1,0).
        let f = 0x8000_0000u32;
        let mut w = vec![0u32; 24];
        w[0] = f | 1;
        w[8 + 1] = f | 2;
        w[16 + 1 + 2] = f | 7; // leaf word: voxel index 7
        let c = level_coords(&w, 2);
        assert_eq!(c, vec![vec![[0, 0, 0]], vec![[1, 0, 0]], vec![[3, 1, 0]]]);
    }
}
