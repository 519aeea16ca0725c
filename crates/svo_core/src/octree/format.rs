//! The `.svo` file: an octree as the GPU holds it, so loading is two uploads.
//!
//! Little-endian throughout:
//! ```text
//! magic      8 bytes  "SVOOCT\r\n"
//! version    u32      FORMAT_VERSION
//! levels     u32      L (resolution 2^L)
//! tiles      u32      node tiles (tile 0 holds the root)
//! cols, rows u32 x2   brick layout (bricks per row, rows per slab)
//! origin     f32 x3   grid corner, world units
//! size       f32      grid edge, world units
//! fragments  u64      voxel fragments of the build
//! nodes      u64 x (L + 1)   occupied nodes per level
//! node pool  u32 x (8 tiles)
//! bricks     RGBA8 texels of the brick texture, x fastest, then y, then z
//! crc32      u32      of every byte before it
//! ```

use super::pipelines::{node_pages, OctreePipelines};
use super::values::brick_texture;
use super::{BrickLayout, Octree, OctreeGroups, MAX_LEVELS};
use crate::error::{Result, SvoError};
use crate::gpu::Context;
use crate::voxelize::Grid;
use std::path::Path;
use std::sync::Arc;
use wgpu::BufferUsages as U;

pub const MAGIC: &[u8; 8] = b"SVOOCT\r\n";
pub const FORMAT_VERSION: u32 = 1;

pub(super) fn io_err(path: &Path, e: std::io::Error) -> SvoError {
    SvoError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Rows of a texture copy are padded to 256 bytes.
fn padded_row(width: u32) -> u32 {
    (width * 4).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
}

/// The format version of the `.svo` file at `path` (0 where it is too short to say).
pub fn file_version(path: &Path) -> Result<u32> {
    use std::io::Read;
    let mut head = [0u8; 12];
    let mut f = std::fs::File::open(path).map_err(|e| io_err(path, e))?;
    let n = f.read(&mut head).map_err(|e| io_err(path, e))?;
    Ok(match n {
        12 => u32::from_le_bytes(head[8..].try_into().expect("4 bytes")),
        _ => 0,
    })
}

impl Octree {
    /// The brick texture's texels, tightly packed.
    pub fn read_bricks(&self) -> Result<Vec<u8>> {
        let ctx = &*self.ctx;
        let [w, h, d] = self.layout.extent();
        let row = padded_row(w);
        let staging = ctx.buffer(
            "svo.octree.bricks.readback",
            row as u64 * h as u64 * d as u64,
            U::MAP_READ | U::COPY_DST,
        )?;
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        enc.copy_texture_to_buffer(
            self.bricks.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &staging,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(row),
                    rows_per_image: Some(h),
                },
            },
            // The layout's bricks (an updatable octree's texture has room for more).
            wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: d,
            },
        );
        ctx.queue.submit([enc.finish()]);
        ctx.map_read_with(&staging, |b| {
            let mut out = Vec::with_capacity((w * h * d * 4) as usize);
            for r in b.chunks(row as usize).take((h * d) as usize) {
                out.extend_from_slice(&r[..(w * 4) as usize]);
            }
            out
        })
    }

    /// Writes the octree to `path` (format above).
    pub fn save(&self, path: &Path) -> Result<()> {
        let nodes = self.read_nodes()?;
        let bricks = self.read_bricks()?;
        let mut out = Vec::with_capacity(64 + nodes.len() * 4 + bricks.len());
        out.extend_from_slice(MAGIC);
        for v in [
            FORMAT_VERSION,
            self.levels,
            self.layout.count,
            self.layout.cols,
            self.layout.rows,
        ] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for v in self.grid.origin.iter().chain([&self.grid.size]) {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&self.fragments.to_le_bytes());
        for v in &self.level_nodes {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(bytemuck::cast_slice(&nodes));
        out.extend_from_slice(&bricks);
        let crc = crc32fast::hash(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        std::fs::write(path, out).map_err(|e| io_err(path, e))
    }

    /// Reads an octree written by [`Octree::save`] onto `ctx`.
    pub(crate) fn load(ctx: &Arc<Context>, pipes: &Arc<OctreePipelines>, path: &Path) -> Result<Octree> {
        let data = std::fs::read(path).map_err(|e| io_err(path, e))?;
        let bad = |what: &str| SvoError::Format(format!("{}: {what}", path.display()));
        if data.len() < 8 || &data[..8] != MAGIC {
            return Err(bad("not an svo octree file (bad magic)"));
        }
        let mut r = Reader { data: &data, at: 8 };
        let version = r.u32().ok_or_else(|| bad("truncated header"))?;
        if version != FORMAT_VERSION {
            return Err(bad(&format!(
                "format version {version}, this svo reads version {FORMAT_VERSION}"
            )));
        }
        let header = (|| {
            let [levels, tiles, cols, rows] = [r.u32()?, r.u32()?, r.u32()?, r.u32()?];
            let origin = [r.f32()?, r.f32()?, r.f32()?];
            let size = r.f32()?;
            let fragments = r.u64()?;
            Some((levels, tiles, cols, rows, origin, size, fragments))
        })();
        let (levels, tiles, cols, rows, origin, size, fragments) = header.ok_or_else(|| bad("truncated header"))?;
        if !(1..=MAX_LEVELS).contains(&levels) || tiles == 0 || cols == 0 || rows == 0 {
            return Err(bad("corrupt header"));
        }
        let layout = BrickLayout {
            cols,
            rows,
            count: tiles,
            levels,
        };
        let level_nodes: Vec<u64> = (0..=levels)
            .map(|_| r.u64())
            .collect::<Option<_>>()
            .ok_or_else(|| bad("truncated header"))?;
        let node_bytes = tiles as usize * 32;
        let brick_bytes = layout.bytes() as usize;
        if data.len() != r.at + node_bytes + brick_bytes + 4 {
            return Err(bad(&format!(
                "{} bytes, the header implies {} (truncated or corrupt)",
                data.len(),
                r.at + node_bytes + brick_bytes + 4
            )));
        }
        let body_end = data.len() - 4;
        let stored = u32::from_le_bytes(data[body_end..].try_into().expect("4 bytes"));
        if crc32fast::hash(&data[..body_end]) != stored {
            return Err(bad("checksum mismatch (the file is corrupt)"));
        }
        let nodes_data = &data[r.at..r.at + node_bytes];
        let bricks_data = &data[r.at + node_bytes..body_end];

        layout.check(ctx.limits.max_texture_dimension_3d)?;
        let [w, h, _] = layout.extent();
        let nodes = node_pages(ctx, tiles)?;
        let mut at = 0;
        for page in &nodes {
            ctx.queue
                .write_buffer(page, 0, &nodes_data[at..at + page.size() as usize]);
            at += page.size() as usize;
        }
        let dummy = ctx.buffer("svo.octree.nodes.unused_page", 32, U::STORAGE)?;
        let bricks = brick_texture(ctx, &layout, wgpu::TextureFormat::Rgba8Unorm, false);
        ctx.queue.write_texture(
            bricks.as_image_copy(),
            bricks_data,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(w * 4),
                rows_per_image: Some(h),
            },
            bricks.size(),
        );
        let layout_buf = ctx.buffer("svo.octree.layout", 16, U::STORAGE | U::COPY_DST)?;
        ctx.queue.write_buffer(&layout_buf, 0, bytemuck::bytes_of(&layout));
        ctx.check()?;
        let groups = OctreeGroups::new(ctx, pipes, &layout_buf, &nodes, &dummy, &bricks);
        Ok(Octree {
            ctx: ctx.clone(),
            pipes: pipes.clone(),
            grid: Grid {
                origin,
                size,
                resolution: 1 << levels,
            },
            levels,
            level_nodes,
            fragments,
            timings: Vec::new(),
            layout,
            layout_buf,
            nodes,
            bricks,
            groups,
            leaves: None,
            updatable: None,
        })
    }
}

/// Little-endian fields read from a byte slice in turn; None past its end.
pub(super) struct Reader<'a> {
    pub data: &'a [u8],
    pub at: usize,
}

impl Reader<'_> {
    pub fn take<const N: usize>(&mut self) -> Option<[u8; N]> {
        let b = self.data.get(self.at..self.at + N)?.try_into().ok()?;
        self.at += N;
        Some(b)
    }
    pub fn u32(&mut self) -> Option<u32> {
        self.take().map(u32::from_le_bytes)
    }
    pub fn u64(&mut self) -> Option<u64> {
        self.take().map(u64::from_le_bytes)
    }
    pub fn f32(&mut self) -> Option<f32> {
        self.take().map(f32::from_le_bytes)
    }
}
