//! Tiled octrees: the grid split into cubes of `2^k` voxels (tiles, in Morton order), each tile's
//! subtree built on its own by the GPU pipeline and streamed to one file, then loaded whole, to
//! fewer levels, or a region at a time.
//!
//! A tile's subtree depends on its own voxels only: the fragments of a tile are the whole grid's
//! clipped to it (`GridParams::clip_lo/hi`), and a node's MIP value is its children's box filter.
//! Bricks are not: a brick's border texels average the neighbours' children, across tile borders.
//! So the file keeps the tree and its values, never bricks; whoever loads it writes the bricks on
//! the GPU from the nodes it loaded (the build's brick pass), and they equal an in-core build's.
//!
//! The file, version 3 of the `.svo` format (little-endian):
//! ```text
//! magic 8 bytes "SVOOCT\r\n", version u32 = 3, levels u32 L, tile_levels u32 k,
//! origin f32 x3, size f32                                    (the header, 36 bytes)
//! tile blobs, in Morton order of their tile coordinates
//! trailer: tiles u32 T, fragments u64, nodes per level u64 x (L + 1),
//!          per tile: x, y, z u32 (tile coordinates), offset u64, bytes u64
//! trailer offset u64, crc32 u32 of the header and the trailer
//! ```
//! A tile blob: nodes per level u32 x (k + 1) (level 0: the tile's root); for each level j < k,
//! the nodes' child masks (u8, padded to 4 bytes), values (RGBA16: red-green u32, blue-alpha
//! u32) and normal words (the normalised sum of the children's, octahedral as a leaf's: what a
//! load to fewer levels renders with); for the leaves their colour (RGBA8) and normal word;
//! crc32 u32 of the blob. Nodes of a level are in breadth-first order (each parent's children by
//! octant), which is Morton order: a level of the whole tree is its tiles' levels one after
//! another. (Version 2 had no interior normals.)

use super::format::{io_err, Reader, MAGIC};
use crate::error::{Result, SvoError};
use crate::voxelize::Grid;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

pub const TILED_VERSION: u32 = 3;
const HEADER_BYTES: u64 = 36;
const FLAG: u32 = 0x8000_0000;

/// Interleaves the bits of x, y, z (x lowest): the Morton code of tile coordinates.
pub fn morton(c: [u32; 3]) -> u64 {
    let spread = |v: u32| {
        let mut x = v as u64 & 0x1f_ffff;
        x = (x | x << 32) & 0x1f_0000_0000_ffff;
        x = (x | x << 16) & 0x1f_0000_ff00_00ff;
        x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
        x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
        (x | x << 2) & 0x1249_2492_4924_9249
    };
    spread(c[0]) | spread(c[1]) << 1 | spread(c[2]) << 2
}

/// One tile's subtree in the file's order, and what it counted.
#[derive(Clone, Debug)]
pub struct TileBlob {
    pub coords: [u32; 3],
    pub bytes: Vec<u8>,
    /// Nodes per level of the subtree, its root (level L - k) first.
    pub level_nodes: Vec<u64>,
    pub fragments: u64,
}

/// A built tree read back: node words (8 a tile; leaves hold their normal), the leaves' colours
/// by node word, and the interior nodes' values and normal words by child tile.
pub(crate) struct PoolData<'a> {
    pub words: &'a [u32],
    pub leaf_colors: &'a [u32],
    pub values: [&'a [u32]; 2],
    pub normals: &'a [u32],
    pub levels: u32,
}

impl PoolData<'_> {
    /// The blob of the subtree of the level-`top` node at `coords` (None where it is empty).
    pub fn subtree(&self, top: u32, coords: [u32; 3], fragments: u64) -> Option<TileBlob> {
        let mut m = 0usize;
        for l in 0..top {
            let w = *self.words.get(m)?;
            if w & FLAG == 0 {
                return None;
            }
            let s = top - 1 - l;
            let o = ((coords[0] >> s) & 1) | ((coords[1] >> s) & 1) << 1 | ((coords[2] >> s) & 1) << 2;
            m = (w & !FLAG) as usize * 8 + o as usize;
        }
        if self.words.get(m)? & FLAG == 0 {
            return None;
        }
        let k = self.levels - top;
        let mut counts = Vec::with_capacity(k as usize + 1);
        let mut body = Vec::new();
        let mut level = vec![m];
        for _ in 0..k {
            counts.push(level.len() as u32);
            let mut next = Vec::new();
            let mut masks = Vec::with_capacity(level.len());
            let mut values = Vec::with_capacity(level.len() * 8);
            let mut normals = Vec::with_capacity(level.len() * 4);
            for &m in &level {
                let tile = (self.words[m] & !FLAG) as usize;
                let mut mask = 0u8;
                for o in 0..8 {
                    if self.words.get(tile * 8 + o).is_some_and(|w| w & FLAG != 0) {
                        mask |= 1 << o;
                        next.push(tile * 8 + o);
                    }
                }
                masks.push(mask);
                values.extend_from_slice(&self.values[0][tile].to_le_bytes());
                values.extend_from_slice(&self.values[1][tile].to_le_bytes());
                normals.extend_from_slice(&self.normals[tile].to_le_bytes());
            }
            masks.resize(masks.len().next_multiple_of(4), 0);
            body.extend_from_slice(&masks);
            body.extend_from_slice(&values);
            body.extend_from_slice(&normals);
            level = next;
        }
        counts.push(level.len() as u32);
        for &m in &level {
            body.extend_from_slice(&self.leaf_colors[m].to_le_bytes());
        }
        for &m in &level {
            body.extend_from_slice(&(self.words[m] & !FLAG).to_le_bytes());
        }
        let mut bytes: Vec<u8> = counts.iter().flat_map(|c| c.to_le_bytes()).collect();
        bytes.extend_from_slice(&body);
        let crc = crc32fast::hash(&bytes);
        bytes.extend_from_slice(&crc.to_le_bytes());
        Some(TileBlob {
            coords,
            bytes,
            level_nodes: counts.iter().map(|&c| c as u64).collect(),
            fragments,
        })
    }
}

/// What a tiled file holds, from its header and trailer alone (no node is read).
#[derive(Clone, Debug, PartialEq)]
pub struct TiledInfo {
    pub path: PathBuf,
    pub grid: Grid,
    pub levels: u32,
    pub tile_levels: u32,
    pub fragments: u64,
    /// Occupied nodes per level, 0 ..= levels.
    pub level_nodes: Vec<u64>,
    /// Non-empty tiles: coordinates (in the grid of 2^(L - k) tiles a side), offset and bytes.
    pub tiles: Vec<([u32; 3], u64, u64)>,
    pub file_bytes: u64,
}

/// Writes a tiled file as its tiles come, in Morton order.
pub struct TiledWriter {
    file: std::io::BufWriter<std::fs::File>,
    path: PathBuf,
    /// Where the file is written until `finish` renames it to `path` (removed if never finished).
    partial: PathBuf,
    finished: bool,
    grid: Grid,
    levels: u32,
    tile_levels: u32,
    at: u64,
    fragments: u64,
    level_nodes: Vec<u64>,
    tiles: Vec<([u32; 3], u64, u64)>,
    header: Vec<u8>,
}

impl TiledWriter {
    pub fn create(path: &Path, grid: Grid, levels: u32, tile_levels: u32) -> Result<TiledWriter> {
        if !(1..=super::MAX_LEVELS).contains(&levels) {
            return Err(SvoError::InvalidArgument(format!(
                "levels must be between 1 and {}, not {levels}",
                super::MAX_LEVELS
            )));
        }
        if tile_levels == 0 || tile_levels > levels {
            return Err(SvoError::InvalidArgument(format!(
                "tile_levels must be between 1 and the levels ({levels}), not {tile_levels}"
            )));
        }
        if !(grid.size.is_finite() && grid.size > 0.0 && grid.origin.iter().all(|o| o.is_finite())) {
            return Err(SvoError::InvalidArgument(format!(
                "the grid needs a finite origin and a positive finite size, not {:?} and {}",
                grid.origin, grid.size
            )));
        }
        let mut header = Vec::with_capacity(HEADER_BYTES as usize);
        header.extend_from_slice(MAGIC);
        for v in [TILED_VERSION, levels, tile_levels] {
            header.extend_from_slice(&v.to_le_bytes());
        }
        for v in grid.origin.iter().chain([&grid.size]) {
            header.extend_from_slice(&v.to_le_bytes());
        }
        let mut partial = path.as_os_str().to_owned();
        partial.push(".partial");
        let partial = PathBuf::from(partial);
        let file = std::fs::File::create(&partial).map_err(|e| io_err(path, e))?;
        let mut file = std::io::BufWriter::new(file);
        file.write_all(&header).map_err(|e| io_err(path, e))?;
        Ok(TiledWriter {
            file,
            path: path.to_path_buf(),
            partial,
            finished: false,
            grid,
            levels,
            tile_levels,
            at: HEADER_BYTES,
            fragments: 0,
            level_nodes: vec![0; levels as usize + 1],
            tiles: Vec::new(),
            header,
        })
    }

    /// Appends a tile; tiles must come in increasing Morton order of their coordinates.
    pub fn push(&mut self, blob: &TileBlob) -> Result<()> {
        let side = 1u32 << (self.levels - self.tile_levels);
        if blob.coords.iter().any(|&c| c >= side) || blob.level_nodes.len() != self.tile_levels as usize + 1 {
            return Err(SvoError::InvalidArgument(format!(
                "tile {:?} does not belong to this file ({side} tiles a side, {} levels a tile)",
                blob.coords, self.tile_levels
            )));
        }
        if let Some(last) = self.tiles.last() {
            if morton(blob.coords) <= morton(last.0) {
                return Err(SvoError::InvalidArgument(format!(
                    "tile {:?} comes after tile {:?}: tiles are written once each, in Morton order",
                    blob.coords, last.0
                )));
            }
        }
        self.file.write_all(&blob.bytes).map_err(|e| io_err(&self.path, e))?;
        let top = (self.levels - self.tile_levels) as usize;
        for (j, n) in blob.level_nodes.iter().enumerate() {
            self.level_nodes[top + j] += n;
        }
        self.fragments += blob.fragments;
        self.tiles.push((blob.coords, self.at, blob.bytes.len() as u64));
        self.at += blob.bytes.len() as u64;
        Ok(())
    }

    /// Writes the trailer: the levels above the tiles are counted from the tiles' ancestors.
    pub fn finish(mut self) -> Result<TiledInfo> {
        let top = self.levels - self.tile_levels;
        let coords: Vec<[u32; 3]> = self.tiles.iter().map(|t| t.0).collect();
        for l in 0..top {
            let s = top - l;
            let mut up: Vec<u64> = coords.iter().map(|c| morton(c.map(|v| v >> s))).collect();
            up.dedup();
            self.level_nodes[l as usize] = up.len() as u64;
        }
        let mut trailer = Vec::new();
        trailer.extend_from_slice(&(self.tiles.len() as u32).to_le_bytes());
        trailer.extend_from_slice(&self.fragments.to_le_bytes());
        for n in &self.level_nodes {
            trailer.extend_from_slice(&n.to_le_bytes());
        }
        for (c, off, len) in &self.tiles {
            for v in c {
                trailer.extend_from_slice(&v.to_le_bytes());
            }
            trailer.extend_from_slice(&off.to_le_bytes());
            trailer.extend_from_slice(&len.to_le_bytes());
        }
        let trailer_at = self.at;
        trailer.extend_from_slice(&trailer_at.to_le_bytes());
        let mut hasher = crc32fast::Hasher::new();
        hasher.update(&self.header);
        hasher.update(&trailer);
        trailer.extend_from_slice(&hasher.finalize().to_le_bytes());
        self.file.write_all(&trailer).map_err(|e| io_err(&self.path, e))?;
        self.file.flush().map_err(|e| io_err(&self.path, e))?;
        std::fs::rename(&self.partial, &self.path).map_err(|e| io_err(&self.path, e))?;
        self.finished = true;
        Ok(TiledInfo {
            path: self.path.clone(),
            grid: self.grid,
            levels: self.levels,
            tile_levels: self.tile_levels,
            fragments: self.fragments,
            level_nodes: std::mem::take(&mut self.level_nodes),
            tiles: std::mem::take(&mut self.tiles),
            file_bytes: trailer_at + trailer.len() as u64,
        })
    }
}

impl Drop for TiledWriter {
    /// A build that failed or was abandoned leaves no partial file behind.
    fn drop(&mut self) {
        if !self.finished {
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}

fn bad(path: &Path, what: &str) -> SvoError {
    SvoError::Format(format!("{}: {what}", path.display()))
}

/// Reads the header and trailer of a tiled file (version 3); anything inconsistent is a
/// `Format` error naming the file.
pub fn read_info(path: &Path) -> Result<TiledInfo> {
    let mut f = std::fs::File::open(path).map_err(|e| io_err(path, e))?;
    let file_bytes = f.metadata().map_err(|e| io_err(path, e))?.len();
    let mut header = vec![0u8; HEADER_BYTES as usize];
    if file_bytes < HEADER_BYTES + 12 || f.read_exact(&mut header).is_err() {
        return Err(bad(
            path,
            "truncated (shorter than a tiled octree's header and trailer)",
        ));
    }
    let mut h = Reader { data: &header, at: 8 };
    if &header[..8] != MAGIC {
        return Err(bad(path, "not an svo octree file (bad magic)"));
    }
    let version = h.u32().unwrap_or(0);
    if version == 2 {
        return Err(bad(
            path,
            &format!("tiled format version 2, which this svo no longer reads (version {TILED_VERSION} keeps the interior nodes' normals): build the file again"),
        ));
    }
    if version != TILED_VERSION {
        return Err(bad(
            path,
            &format!("format version {version}, not the tiled format {TILED_VERSION}"),
        ));
    }
    let (levels, tile_levels) = (h.u32().unwrap_or(0), h.u32().unwrap_or(0));
    let origin = [h.f32(), h.f32(), h.f32()].map(|v| v.unwrap_or(f32::NAN));
    let size = h.f32().unwrap_or(f32::NAN);
    let mut end = [0u8; 12];
    f.seek(SeekFrom::End(-12)).map_err(|e| io_err(path, e))?;
    f.read_exact(&mut end).map_err(|e| io_err(path, e))?;
    let trailer_at = u64::from_le_bytes(end[..8].try_into().expect("8 bytes"));
    let stored = u32::from_le_bytes(end[8..].try_into().expect("4 bytes"));
    if trailer_at < HEADER_BYTES || trailer_at > file_bytes - 12 || file_bytes - 12 - trailer_at > (1 << 40) {
        return Err(bad(path, "truncated or corrupt (the trailer's offset is out of range)"));
    }
    let mut trailer = vec![0u8; (file_bytes - trailer_at) as usize];
    f.seek(SeekFrom::Start(trailer_at)).map_err(|e| io_err(path, e))?;
    f.read_exact(&mut trailer).map_err(|e| io_err(path, e))?;
    let mut hasher = crc32fast::Hasher::new();
    hasher.update(&header);
    hasher.update(&trailer[..trailer.len() - 4]);
    if hasher.finalize() != stored {
        return Err(bad(
            path,
            "checksum mismatch in the header or the tile index (the file is corrupt)",
        ));
    }
    if !(1..=super::MAX_LEVELS).contains(&levels) || tile_levels > levels || !(size > 0.0 && size.is_finite()) {
        return Err(bad(path, "corrupt header"));
    }
    let mut t = Reader { data: &trailer, at: 0 };
    let parsed = (|| {
        let count = t.u32()?;
        let fragments = t.u64()?;
        let level_nodes: Vec<u64> = (0..=levels).map(|_| t.u64()).collect::<Option<_>>()?;
        if count as usize > trailer.len() / 28 {
            return None;
        }
        let tiles: Vec<([u32; 3], u64, u64)> = (0..count)
            .map(|_| Some(([t.u32()?, t.u32()?, t.u32()?], t.u64()?, t.u64()?)))
            .collect::<Option<_>>()?;
        Some((fragments, level_nodes, tiles))
    })();
    let (fragments, level_nodes, tiles) = parsed.ok_or_else(|| bad(path, "corrupt tile index"))?;
    let side = 1u64 << (levels - tile_levels);
    let mut last = None;
    for (c, off, len) in &tiles {
        let m = morton(*c);
        if c.iter().any(|&v| v as u64 >= side)
            || last.is_some_and(|l| m <= l)
            || *off < HEADER_BYTES
            || off.checked_add(*len).is_none_or(|end| end > trailer_at)
        {
            return Err(bad(path, "corrupt tile index"));
        }
        last = Some(m);
    }
    Ok(TiledInfo {
        path: path.to_path_buf(),
        grid: Grid {
            origin,
            size,
            resolution: 1 << levels,
        },
        levels,
        tile_levels,
        fragments,
        level_nodes,
        tiles,
        file_bytes,
    })
}

/// One tile's levels `0 ..= upto` read from its blob: child masks of the levels above `upto`,
/// and at `upto` the values (RGBA16 words pairs) and normal words or, at the leaves, colours and
/// normal words.
pub(crate) struct TileLevels {
    pub masks: Vec<Vec<u8>>,
    pub values: Vec<[u32; 2]>,
    pub normals: Vec<u32>,
    pub leaves: Option<(Vec<u32>, Vec<u32>)>,
}

/// Reads tile `i` of `info` to relative level `upto` (whole blobs are checked by their CRC).
pub(crate) fn read_tile(info: &TiledInfo, file: &mut std::fs::File, i: usize, upto: u32) -> Result<TileLevels> {
    let path = &info.path;
    let (coords, off, len) = info.tiles[i];
    let corrupt = || bad(path, &format!("tile {coords:?} is truncated or corrupt"));
    let mut blob = vec![0u8; len as usize];
    file.seek(SeekFrom::Start(off)).map_err(|e| io_err(path, e))?;
    file.read_exact(&mut blob).map_err(|e| io_err(path, e))?;
    if blob.len() < 4 {
        return Err(corrupt());
    }
    let (body, crc) = blob.split_at(blob.len() - 4);
    if crc32fast::hash(body) != u32::from_le_bytes(crc.try_into().expect("4 bytes")) {
        return Err(bad(
            path,
            &format!("checksum mismatch in tile {coords:?} (the file is corrupt)"),
        ));
    }
    let k = info.tile_levels;
    let mut f = Reader { data: body, at: 0 };
    let counts: Vec<u32> = (0..=k).map(|_| f.u32()).collect::<Option<_>>().ok_or_else(corrupt)?;
    let mut out = TileLevels {
        masks: Vec::new(),
        values: Vec::new(),
        normals: Vec::new(),
        leaves: None,
    };
    for j in 0..=upto.min(k) {
        let n = counts[j as usize] as usize;
        let expected: usize = match j {
            0 => 1,
            _ => out.masks[j as usize - 1].iter().map(|m| m.count_ones() as usize).sum(),
        };
        if n != expected {
            return Err(corrupt());
        }
        if j == k {
            let words = |f: &mut Reader| (0..n).map(|_| f.u32()).collect::<Option<Vec<u32>>>();
            let colors = words(&mut f).ok_or_else(corrupt)?;
            let normals = words(&mut f).ok_or_else(corrupt)?;
            out.leaves = Some((colors, normals));
            break;
        }
        let masks = f.data.get(f.at..f.at + n).ok_or_else(corrupt)?.to_vec();
        f.at += n.next_multiple_of(4);
        if masks.contains(&0) {
            return Err(corrupt());
        }
        let values: Vec<[u32; 2]> = (0..n)
            .map(|_| Some([f.u32()?, f.u32()?]))
            .collect::<Option<_>>()
            .ok_or_else(corrupt)?;
        let normals: Vec<u32> = (0..n).map(|_| f.u32()).collect::<Option<_>>().ok_or_else(corrupt)?;
        if j == upto {
            out.values = values;
            out.normals = normals;
            break;
        }
        out.masks.push(masks);
    }
    Ok(out)
}

/// A tree assembled for the GPU from a tiled file: node words as the build has them (leaves:
/// FLAG | leaf index), the words after the build (leaves: FLAG | normal), each tile's metadata
/// (coordinates, level) and the leaves' values.
pub(crate) struct Assembled {
    /// Per level: the nodes' coordinates, and (above the finest) their child masks.
    pub coords: Vec<Vec<[u32; 3]>>,
    pub masks: Vec<Vec<u8>>,
    pub build_words: Vec<u32>,
    pub final_words: Vec<u32>,
    pub meta: Vec<[u32; 2]>,
    pub leaf_colors: Vec<u32>,
    /// Leaves' RGBA16 values, for a tree loaded to fewer levels than it has.
    pub leaf_values: Option<Vec<[u32; 2]>>,
    /// Each leaf's node word (its place in the pool).
    pub leaf_words: Vec<u32>,
    pub level_nodes: Vec<u64>,
}

/// Assembles levels `0 ..= depth` of the tiles of `info` whose boxes meet `region` (tile
/// coordinates, inclusive; all where None).
pub(crate) fn assemble(info: &TiledInfo, depth: u32, region: Option<([u32; 3], [u32; 3])>) -> Result<Assembled> {
    let top = info.levels - info.tile_levels;
    let mut file = std::fs::File::open(&info.path).map_err(|e| io_err(&info.path, e))?;
    let chosen: Vec<usize> = (0..info.tiles.len())
        .filter(|&i| {
            let c = info.tiles[i].0;
            region.is_none_or(|(lo, hi)| (0..3).all(|a| c[a] >= lo[a] && c[a] <= hi[a]))
        })
        .collect();
    if depth < top {
        return Err(SvoError::InvalidArgument(format!(
            "assemble levels above the tiles ({top}) from the tiles' level, not {depth}"
        )));
    }
    // Per level: each node's coordinates, and its child mask (interior levels). Above the tiles
    // they are the tiles' ancestors (Morton order is kept by the shift).
    let mut coords: Vec<Vec<[u32; 3]>> = vec![Vec::new(); depth as usize + 1];
    let mut masks: Vec<Vec<u8>> = vec![Vec::new(); depth as usize];
    let ancestors = |l: u32| {
        let mut v: Vec<[u32; 3]> = chosen
            .iter()
            .map(|&i| info.tiles[i].0.map(|c| c >> (top - l)))
            .collect();
        v.dedup();
        v
    };
    for l in 0..top {
        let (parents, children) = (ancestors(l), ancestors(l + 1));
        let mut m = vec![0u8; parents.len()];
        let mut p = 0;
        for c in &children {
            while parents[p] != c.map(|v| v >> 1) {
                p += 1;
            }
            m[p] |= 1 << ((c[0] & 1) | (c[1] & 1) << 1 | (c[2] & 1) << 2);
        }
        coords[l as usize] = parents;
        masks[l as usize] = m;
    }
    let mut leaf_colors = Vec::new();
    let mut normals = Vec::new();
    let mut values = Vec::new();
    let mut value_normals = Vec::new();
    {
        let upto = depth - top;
        // Tiles' levels, one after another (Morton order), below the tiles' roots.
        for &i in &chosen {
            let t = read_tile(info, &mut file, i, upto)?;
            let mut level = vec![[0u32; 3]];
            for (j, m) in t.masks.iter().enumerate() {
                if m.len() != level.len() {
                    return Err(bad(&info.path, "corrupt tile"));
                }
                let mut next = Vec::new();
                for (c, &mask) in level.iter().zip(m) {
                    for o in 0..8u32 {
                        if mask & (1 << o) != 0 {
                            next.push([2 * c[0] + (o & 1), 2 * c[1] + ((o >> 1) & 1), 2 * c[2] + ((o >> 2) & 1)]);
                        }
                    }
                }
                let base = info.tiles[i].0.map(|v| v << j);
                coords[top as usize + j].extend(level.iter().map(|c| [base[0] + c[0], base[1] + c[1], base[2] + c[2]]));
                masks[top as usize + j].extend_from_slice(m);
                level = next;
            }
            let base = info.tiles[i].0.map(|v| v << upto);
            coords[depth as usize].extend(level.iter().map(|c| [base[0] + c[0], base[1] + c[1], base[2] + c[2]]));
            match t.leaves {
                Some((c, n)) => {
                    leaf_colors.extend(c);
                    normals.extend(n);
                }
                None => {
                    values.extend(t.values);
                    value_normals.extend(t.normals);
                }
            }
        }
    }
    let full = depth == info.levels;
    let leaves = match full {
        true => Leaves::Voxels(leaf_colors, normals),
        false => Leaves::Values(values, value_normals),
    };
    pool_of(coords, masks, leaves).ok_or_else(|| bad(&info.path, "corrupt tile"))
}

/// The finest level's values: voxels' colours and normal words, or MIP values (RGBA16) and the
/// interior normal words found there.
pub(crate) enum Leaves {
    Voxels(Vec<u32>, Vec<u32>),
    Values(Vec<[u32; 2]>, Vec<u32>),
}

/// The RGBA8 colour of a MIP value (RGBA16, colour premultiplied by opacity): the colour of the
/// occupied part, as a leaf of that size has (opaque).
fn color_of_value(v: [u32; 2]) -> u32 {
    let unit = |w: u32, hi: bool| ((if hi { w >> 16 } else { w & 0xffff }) as f32) / 65535.0;
    let alpha = unit(v[1], true);
    let byte = |c: f32| (c / alpha.max(1e-6) * 255.0).round().clamp(0.0, 255.0) as u32;
    byte(unit(v[0], false)) | byte(unit(v[0], true)) << 8 | byte(unit(v[1], false)) << 16 | 255 << 24
}

/// The node pool of a tree given by level (see [`Assembled`]); None where the leaves' count is
/// not the finest level's.
pub(crate) fn pool_of(coords: Vec<Vec<[u32; 3]>>, masks: Vec<Vec<u8>>, leaves: Leaves) -> Option<Assembled> {
    let depth = masks.len();
    let count = match &leaves {
        Leaves::Voxels(c, n) if c.len() == n.len() => c.len(),
        Leaves::Values(v, n) if v.len() == n.len() => v.len(),
        _ => return None,
    };
    if coords.len() != depth + 1 || coords[depth].len() != count {
        return None;
    }
    // Node pool: tile 0 holds the root; interior node i (breadth-first over levels < depth) owns
    // tile i + 1; leaf j's word holds j (voxels) or tiles + j (values: after the interior ones').
    let tiles = masks.iter().map(|m| m.len()).sum::<usize>() + 1;
    let mut build_words = vec![0u32; tiles * 8];
    let mut final_words = vec![0u32; tiles * 8];
    let mut meta = vec![[0u32; 2]; tiles];
    if !coords[0].is_empty() {
        build_words[0] = FLAG | if depth > 0 { 1 } else { 0 };
        final_words[0] = build_words[0];
    }
    let (leaf_base, normals) = match &leaves {
        Leaves::Voxels(_, n) => (0, n),
        Leaves::Values(_, n) => (tiles as u32, n),
    };
    let mut owner = 1usize; // tile of the next interior node
    let mut leaf = 0usize;
    let mut leaf_words = Vec::with_capacity(count);
    for l in 0..depth {
        let last = l + 1 == depth;
        // The next child's index among the next level's nodes.
        let mut next_child = 0usize;
        for (i, &m) in masks[l].iter().enumerate() {
            let t = owner + i;
            let c = coords[l][i];
            meta[t] = [c[0] | c[1] << 16, c[2] | (l as u32) << 16];
            for o in 0..8 {
                if m & (1 << o) == 0 {
                    continue;
                }
                let w = t * 8 + o;
                if last {
                    build_words[w] = FLAG | (leaf_base + leaf as u32);
                    final_words[w] = FLAG | normals.get(leaf).copied().unwrap_or(0);
                    leaf_words.push(w as u32);
                    leaf += 1;
                } else {
                    build_words[w] = FLAG | (owner + masks[l].len() + next_child) as u32;
                    final_words[w] = build_words[w];
                    next_child += 1;
                }
            }
        }
        owner += masks[l].len();
    }
    if leaf != count {
        return None;
    }
    let level_nodes = match coords[0].is_empty() {
        true => vec![0; depth + 1],
        false => coords.iter().map(|c| c.len() as u64).collect(),
    };
    let (leaf_colors, leaf_values) = match leaves {
        Leaves::Voxels(c, _) => (c, None),
        Leaves::Values(v, _) => (v.iter().map(|&v| color_of_value(v)).collect(), Some(v)),
    };
    Some(Assembled {
        coords,
        masks,
        build_words,
        final_words,
        meta,
        leaf_colors,
        leaf_values,
        leaf_words,
        level_nodes,
    })
}

impl Assembled {
    /// The first tile of level `l`'s interior nodes (each owns the tile of its children).
    pub fn first_tile_of(&self, l: usize) -> usize {
        1 + self.masks[..l].iter().map(|m| m.len()).sum::<usize>()
    }

    /// Levels `0 ..= depth` of this tree, the level-`depth` nodes valued by `values` and given
    /// `normals` (the value and normal passes' results over this tree, by child tile: red-green,
    /// blue-alpha; normal words).
    pub fn truncated(&self, depth: usize, values: [&[u32]; 2], normals: &[u32]) -> Option<Assembled> {
        let first = self.first_tile_of(depth);
        let n = self.coords[depth].len();
        let leaf_values = (0..n)
            .map(|j| Some([*values[0].get(first + j)?, *values[1].get(first + j)?]))
            .collect::<Option<Vec<_>>>()?;
        let leaf_normals = normals.get(first..first + n)?.to_vec();
        let coords = self.coords[..=depth].to_vec();
        let masks = self.masks[..depth].to_vec();
        pool_of(coords, masks, Leaves::Values(leaf_values, leaf_normals))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mip_values_colour_is_its_occupied_parts() {
        // Half occupied, premultiplied (0.4, 0.2, 0.1) x 0.5: the colour (0.4, 0.2, 0.1), opaque.
        let q = |c: f32| (c * 65535.0).round() as u32;
        let v = [q(0.2) | q(0.1) << 16, q(0.05) | q(0.5) << 16];
        let c = color_of_value(v);
        assert_eq!(c.to_le_bytes(), [102, 51, 26, 255]);
        assert_eq!(color_of_value([0, 0]), 255 << 24);
    }

    #[test]
    fn morton_interleaves_x_lowest() {
        assert_eq!(morton([1, 0, 0]), 1);
        assert_eq!(morton([0, 1, 0]), 2);
        assert_eq!(morton([0, 0, 1]), 4);
        assert_eq!(morton([3, 0, 0]), 9);
        assert_eq!(morton([0x1f_ffff; 3]), (1 << 63) - 1);
        // Children follow their parent: code(child) = 8 code(parent) + octant.
        for c in [[5, 9, 2], [0, 7, 1], [1023, 0, 511]] {
            for o in 0..8u32 {
                let child = [2 * c[0] + (o & 1), 2 * c[1] + ((o >> 1) & 1), 2 * c[2] + (o >> 2)];
                assert_eq!(morton(child), 8 * morton(c) + o as u64);
            }
        }
    }

    /// A pool of `levels` levels holding the given leaves (coordinates), built as the GPU does
    /// (tiles in allocation order: here, the order leaves are inserted, so not Morton order).
    fn pool(levels: u32, leaves: &[[u32; 3]]) -> (Vec<u32>, Vec<u32>, [Vec<u32>; 2]) {
        let mut words = vec![0u32; 8]; // tile 0: the root
        for (i, c) in leaves.iter().enumerate() {
            let mut m = 0usize;
            for l in 0..levels {
                if words[m] & FLAG == 0 {
                    words[m] = FLAG | (words.len() / 8) as u32;
                    words.extend([0; 8]);
                }
                let s = levels - 1 - l;
                let o = ((c[0] >> s) & 1) | ((c[1] >> s) & 1) << 1 | ((c[2] >> s) & 1) << 2;
                m = (words[m] & !FLAG) as usize * 8 + o as usize;
            }
            words[m] = FLAG | (100 + i as u32);
        }
        let tiles = words.len() / 8;
        let colors = (0..tiles * 8).map(|w| w as u32 * 3).collect();
        (
            words,
            colors,
            [(0..tiles as u32).collect(), (0..tiles as u32).map(|t| !t).collect()],
        )
    }

    #[test]
    fn tiles_round_trip_through_a_file() {
        let levels = 4;
        let leaves = [[0, 0, 0], [15, 15, 15], [3, 4, 5], [8, 0, 0], [9, 1, 0], [7, 8, 9]];
        let (words, colors, values) = pool(levels, &leaves);
        let normals: Vec<u32> = (0..words.len() as u32 / 8).map(|t| 5000 + t).collect();
        let data = PoolData {
            words: &words,
            leaf_colors: &colors,
            values: [&values[0], &values[1]],
            normals: &normals,
            levels,
        };
        let grid = Grid {
            origin: [0.0; 3],
            size: 1.0,
            resolution: 16,
        };
        let dir = std::env::temp_dir().join(format!("svo-tiles-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.svo");
        let k = 2;
        let mut tiles: Vec<[u32; 3]> = leaves.iter().map(|c| c.map(|v| v >> k)).collect();
        tiles.sort_by_key(|c| morton(*c));
        tiles.dedup();
        let mut w = TiledWriter::create(&path, grid, levels, k).unwrap();
        for c in &tiles {
            let blob = data.subtree(levels - k, *c, 7).expect("occupied tile");
            w.push(&blob).unwrap();
        }
        assert!(data.subtree(levels - k, [3, 0, 3], 0).is_none());
        // Out of order: refused, nothing written.
        let again = data.subtree(levels - k, tiles[0], 7).unwrap();
        assert!(matches!(w.push(&again), Err(SvoError::InvalidArgument(_))));
        let info = w.finish().unwrap();
        assert!(!dir.join("t.svo.partial").exists());
        assert_eq!(info.level_nodes[levels as usize], leaves.len() as u64);
        assert_eq!(info.fragments, 7 * tiles.len() as u64);
        assert_eq!(read_info(&path).unwrap(), info);
        let a = assemble(&info, levels, None).unwrap();
        // Every leaf once, with its normal word from the pool.
        assert_eq!(a.leaf_colors.len(), leaves.len());
        for i in 0..leaves.len() as u32 {
            assert_eq!(a.final_words.iter().filter(|&&w| w == FLAG | (100 + i)).count(), 1);
        }
        assert_eq!(a.level_nodes, info.level_nodes);
        // Coarser loads keep the values of their finest level.
        let coarse = assemble(&info, levels - 1, None).unwrap();
        assert_eq!(coarse.leaf_values.as_ref().unwrap().len() as u64, info.level_nodes[3]);
        // ... and the normal words stored with them, which a renderer lights them by.
        let leaf_normals: Vec<u32> = coarse
            .leaf_words
            .iter()
            .map(|&w| coarse.final_words[w as usize])
            .collect();
        assert!(leaf_normals
            .iter()
            .all(|&w| w & FLAG != 0 && (5000..5000 + normals.len() as u32).contains(&(w & !FLAG))));
        let mut distinct = leaf_normals.clone();
        distinct.sort_unstable();
        distinct.dedup();
        assert_eq!(distinct.len(), leaf_normals.len());
        assert!(assemble(&info, 1, None).is_err());
        // Every truncation or flipped byte is a Format error, never a panic.
        let bytes = std::fs::read(&path).unwrap();
        for cut in (0..bytes.len()).step_by(7) {
            std::fs::write(&path, &bytes[..cut]).unwrap();
            let r = read_info(&path).and_then(|i| assemble(&i, levels, None).map(|_| ()));
            assert!(matches!(r, Err(SvoError::Format(_))), "cut at {cut}");
        }
        for at in 0..bytes.len() {
            let mut b = bytes.clone();
            b[at] ^= 0x10;
            std::fs::write(&path, &b).unwrap();
            let r = read_info(&path).and_then(|i| assemble(&i, levels, None).map(|_| ()));
            assert!(matches!(r, Err(SvoError::Format(_))), "flip at {at}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
