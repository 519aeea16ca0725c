//! Tiled builds (`crate::octree::tiles`): the grid cut into tiles of `2^k` voxels a side, each
//! tile voxelized from the triangles that reach it (the whole grid's fragments clipped to it) and
//! built by the usual pipeline without bricks, its subtree streamed to the file; and the file
//! loaded back, its bricks written on the GPU from the loaded nodes.

use super::octree::{Builder, Tree, TreeValues};
use crate::error::{Result, SvoError};
use crate::gpu::Profiler;
use crate::mesh::Mesh;
use crate::octree::tiles::{assemble, Assembled, PoolData};
use crate::octree::values::{encode_mipmap, LevelLists, ValuePass, Values};
use crate::octree::{morton, nodes_group, read_info, Leaves, Octree, OctreeGroups, TileBlob, TiledInfo, TiledWriter};
use crate::shaders::NODES_READ_GROUP;
use crate::voxelize::{Grid, Mode};
use std::path::Path;
use wgpu::BufferUsages as U;

/// The non-empty tiles of a tiled build in Morton order, each with the triangles whose bounds
/// (one voxel of margin: more than the conservative tolerance) reach it.
pub type TilePlan = Vec<([u32; 3], Vec<u32>)>;

/// What [`reach`] finds of a triangle: its corners, its grown box's extent, the tiles it reaches.
type Reach = ([[f64; 3]; 3], [f64; 3], Vec<[u32; 3]>);

/// Triangle `tri`'s corners in voxel units of `grid`, the extent of its box grown by one voxel
/// each side, and the tiles of `2^k` voxels (of a grid `2^levels` a side) that box reaches; none
/// where it misses the grid.
fn reach(mesh: &Mesh, tri: &[u32; 3], grid: &Grid, levels: u32, k: u32) -> Reach {
    let r = 1u64 << levels;
    let inv_h = grid.resolution as f64 / grid.size as f64;
    let g = tri.map(|v| {
        let p = mesh.positions[v as usize];
        [0, 1, 2].map(|a| (p[a] as f64 - grid.origin[a] as f64) * inv_h)
    });
    let lo = [0, 1, 2].map(|a| g.iter().map(|q| q[a]).fold(f64::INFINITY, f64::min) - 1.0);
    let hi = [0, 1, 2].map(|a| g.iter().map(|q| q[a]).fold(f64::NEG_INFINITY, f64::max) + 1.0);
    let extent = [0, 1, 2].map(|a| hi[a] - lo[a]);
    if (0..3).any(|a| hi[a] < 0.0 || lo[a] >= r as f64) {
        return (g, extent, Vec::new());
    }
    let span = |a: usize| (lo[a].max(0.0) as u64 >> k) as u32..=((hi[a].min((r - 1) as f64) as u64) >> k) as u32;
    let mut tiles = Vec::new();
    for z in span(2) {
        for y in span(1) {
            tiles.extend(span(0).map(|x| [x, y, z]));
        }
    }
    (g, extent, tiles)
}

/// Bins `mesh`'s triangles into the tiles of `2^tile_levels` voxels of `grid` (2^levels a side).
pub fn tile_plan(mesh: &Mesh, grid: &Grid, levels: u32, tile_levels: u32) -> TilePlan {
    let mut tiles: std::collections::BTreeMap<u64, ([u32; 3], Vec<u32>)> = Default::default();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for c in reach(mesh, tri, grid, levels, tile_levels).2 {
            tiles
                .entry(morton(c))
                .or_insert_with(|| (c, Vec::new()))
                .1
                .push(t as u32);
        }
    }
    tiles.into_values().collect()
}

/// GPU and host bytes a tile's build holds per voxel it keeps: the voxelizer's node pool, voxel
/// store and sums, the octree's copy of the pool, its values and normals, leaf colours and the
/// read-back (measured on lavapipe, where both are host memory; see BENCHMARKS.md).
pub const TILE_BYTES_PER_VOXEL: f64 = 200.0;
/// The smallest tiles a memory limit may ask for (16^3 voxels): below, triangles repeat in too
/// many tiles.
pub const MIN_TILE_LEVELS: u32 = 4;

/// Bytes a fragment needs at most: 20 in the fragment list (the fragment, its node), 40 in the
/// insertion's unique step (its representative, a unique list entry and its node, and up to
/// four hash table slots).
const FRAGMENT_BYTES: f64 = 60.0;

/// An upper estimate of the bytes the largest tile of `2^k` voxels of `grid` (2^levels a side)
/// needs: its voxels (each triangle's area and edges in voxels, at most the tile's largest
/// cross-section), its fragment list and the insertion's unique step (the triangles' fragment
/// bounds, at most `max_frags`) and the raster target (a byte a pixel of the whole grid's
/// viewport).
pub fn tile_bytes(mesh: &Mesh, grid: &Grid, levels: u32, k: u32, max_frags: u64) -> u64 {
    let s = (1u64 << k) as f64;
    let mut per_tile: std::collections::HashMap<u64, (f64, f64)> = Default::default();
    for tri in &mesh.triangles {
        let (g, mut ext, tiles) = reach(mesh, tri, grid, levels, k);
        let e = |i: usize, j: usize| [0, 1, 2].map(|a| g[j][a] - g[i][a]);
        let (e0, e1, e2) = (e(0, 1), e(0, 2), e(1, 2));
        let c = [
            e0[1] * e1[2] - e0[2] * e1[1],
            e0[2] * e1[0] - e0[0] * e1[2],
            e0[0] * e1[1] - e0[1] * e1[0],
        ];
        let area = 0.5 * (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        let len = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let voxels = (1.8 * area + len(e0) + len(e1) + len(e2) + 2.0).min(3.5 * s * s);
        ext.sort_by(|a, b| b.total_cmp(a));
        // The setup pass's bound, within a tile (its pixels, 4 voxels deep at most).
        let frags = ((ext[0] + 2.0) * (ext[1] + 2.0) * 4.0).min(4.0 * s * s);
        for t in tiles {
            let t = per_tile.entry(morton(t)).or_default();
            t.0 += voxels;
            t.1 += frags;
        }
    }
    let worst = per_tile
        .values()
        .map(|&(v, f)| v.min(s * s * s) * TILE_BYTES_PER_VOXEL + f.min(max_frags as f64) * FRAGMENT_BYTES)
        .fold(0.0, f64::max);
    // The raster target: a byte a pixel of the whole grid's viewport.
    worst as u64 + (1u64 << (2 * levels))
}

/// What a tiled build builds: the grid (2^levels voxels a side), the voxelization mode, and
/// tiles of 2^tile_levels voxels a side.
#[derive(Clone, Copy, Debug)]
pub struct Tiling {
    pub grid: Grid,
    pub mode: Mode,
    pub levels: u32,
    pub tile_levels: u32,
}

impl Tiling {
    /// The tile count a side.
    pub fn side(&self) -> u32 {
        1 << (self.levels - self.tile_levels)
    }
}

impl Builder {
    /// The subtree of tile `coords` of the octree of `mesh` tiled as `t`, as the file stores
    /// it; None where the tile has no voxel. `mesh` needs only the triangles that reach the tile
    /// ([`tile_plan`]).
    pub fn build_tile(&self, mesh: &Mesh, t: &Tiling, coords: [u32; 3]) -> Result<Option<TileBlob>> {
        self.check_tiling(t)?;
        if coords.iter().any(|&c| c >= t.side()) {
            return Err(SvoError::InvalidArgument(format!(
                "tile {coords:?} is outside the grid of {} tiles a side",
                t.side()
            )));
        }
        let vox = &self.voxelizer;
        let lo = coords.map(|c| c << t.tile_levels);
        let mut b = vox.begin_clipped(t.grid, t.mode, lo, lo.map(|c| c + (1 << t.tile_levels)))?;
        if !mesh.triangles.is_empty() {
            mesh.validate()?;
            vox.add_mesh(&mut b, mesh, &mut |_, _| {})?;
        }
        vox.compact(&mut b)?;
        let fragments = b.fragments;
        if b.voxel_count() == 0 {
            vox.recycle(b);
            return Ok(None);
        }
        let (octree, values) = self.finish_with(b, t.levels, true, false, 0, &mut |_, _| {})?;
        let tiles = octree.tile_count() as u64;
        let leaves = octree.leaves.as_ref().expect("kept leaves");
        let (normals, enc) = self.interior_normals(&leaves.lists, &octree.groups.nodes, tiles as u32, t.levels)?;
        // One submission: the normals, then the read-back of the node pages, the leaves' colours,
        // the values and the normals.
        let mut parts: Vec<(&wgpu::Buffer, u64)> = octree.nodes.iter().map(|p| (p, p.size())).collect();
        parts.extend([
            (&leaves.colors, tiles * 32),
            (&values[0], tiles * 4),
            (&values[1], tiles * 4),
            (&normals, tiles * 4),
        ]);
        let mut read = vox.context().read_after::<u32>(enc, "svo.tiles.readback", &parts)?;
        let rest = read.split_off(octree.nodes.len());
        let words = read.concat();
        let pool = PoolData {
            words: &words,
            leaf_colors: &rest[0],
            values: [&rest[1], &rest[2]],
            normals: &rest[3],
            levels: t.levels,
        };
        Ok(pool.subtree(t.levels - t.tile_levels, coords, fragments))
    }

    /// The interior nodes' normals of a finished tree of `tiles` tiles and `levels` levels (its
    /// level lists, and its node pool's read group: leaves' words holding their normals), by
    /// child tile as the MIP values, computed on the GPU bottom-up (`octree_normals`): recorded,
    /// with the buffer they go to, into an encoder the caller submits with its read-back.
    fn interior_normals(
        &self,
        lists: &LevelLists,
        nodes: &wgpu::BindGroup,
        tiles: u32,
        levels: u32,
    ) -> Result<(wgpu::Buffer, wgpu::CommandEncoder)> {
        let ctx = self.voxelizer.context();
        let normals = ctx.buffer("svo.octree.normals", tiles.max(1) as u64 * 4, U::STORAGE | U::COPY_SRC)?;
        let values: &Values = &[(8, normals.as_entire_binding())];
        let pass = ValuePass {
            pipe: self.pipes.normals(ctx),
            lists,
            values,
            nodes,
            timing: "normals",
        };
        let mut prof = Profiler::new(ctx)?;
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        let vox = &self.voxelizer;
        encode_mipmap(ctx, &mut enc, &mut prof, &pass, levels, &|l| vox.level_buffer(l));
        Ok((normals, enc))
    }

    /// The largest tiles (`tile_levels`) whose estimated build ([`tile_bytes`]) fits `limit`
    /// bytes; an `OutOfMemory` error naming the smallest limit that works where none does.
    pub fn tile_levels_for(&self, mesh: &Mesh, grid: Grid, levels: u32, limit: u64) -> Result<u32> {
        mesh.validate()?;
        self.check_levels(levels)?;
        let max_frags = self.voxelizer.fragment_limit() as u64;
        let min = MIN_TILE_LEVELS.min(levels);
        for k in (min..=levels).rev() {
            if tile_bytes(mesh, &grid, levels, k, max_frags) <= limit {
                return Ok(k);
            }
        }
        let need = tile_bytes(mesh, &grid, levels, min, max_frags);
        Err(SvoError::OutOfMemory(format!(
            "a memory limit of {limit} bytes is too small for even the smallest tiles (2^{min} voxels a side) \
             of this mesh at {levels} levels: allow at least {need} bytes ({:.1} MiB)",
            need as f64 / (1u64 << 20) as f64
        )))
    }

    /// Builds the octree of `mesh` tile by tile into the file `out` (see
    /// `crate::octree::tiles`): peak memory is one tile's build. `progress("tiles", f)`.
    pub fn build_tiled(
        &self,
        mesh: &Mesh,
        t: &Tiling,
        out: &Path,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<TiledInfo> {
        mesh.validate()?;
        self.check_tiling(t)?;
        let plan = tile_plan(mesh, &t.grid, t.levels, t.tile_levels);
        let mut writer = TiledWriter::create(out, t.grid, t.levels, t.tile_levels)?;
        let n = plan.len().max(1) as f64;
        for (i, (coords, tris)) in plan.iter().enumerate() {
            if let Some(blob) = self.build_tile(&mesh.subset(tris), t, *coords)? {
                writer.push(&blob)?;
            }
            progress("tiles", (i + 1) as f64 / n);
        }
        writer.finish()
    }

    /// Uploads an assembled tree of `levels` levels and runs the value passes over it (with or
    /// without bricks); its leaves' words are their normals afterwards. The node pages, the
    /// unused-page buffer and what the passes made.
    fn tree_on_gpu(
        &self,
        a: &Assembled,
        levels: u32,
        with_bricks: bool,
    ) -> Result<(Vec<wgpu::Buffer>, wgpu::Buffer, TreeValues)> {
        let ctx = self.voxelizer.context();
        let tiles = a.meta.len() as u32;
        let pages = crate::octree::node_pages(ctx, tiles)?;
        let upload = |words: &[u32]| {
            let mut at = 0usize;
            for page in &pages {
                let n = page.size() as usize / 4;
                ctx.queue
                    .write_buffer(page, 0, bytemuck::cast_slice(&words[at..at + n]));
                at += n;
            }
        };
        upload(&a.build_words);
        let dummy = ctx.buffer("svo.octree.nodes.unused_page", 32, U::STORAGE)?;
        let read_group = nodes_group(ctx, &NODES_READ_GROUP, &pages, &dummy);
        let meta = ctx.storage_with("svo.octree.tile_meta", bytemuck::cast_slice(&a.meta), U::empty())?;
        let colors = ctx.storage_with(
            "svo.octree.leaf_colors",
            bytemuck::cast_slice(&a.leaf_colors),
            U::empty(),
        )?;
        let tree = Tree {
            tiles,
            capacity: tiles,
            levels,
            meta: &meta,
            nodes: &read_group,
            colors: &colors,
            leaf_values: a.leaf_values.as_deref(),
        };
        let mut prof = Profiler::new(ctx)?;
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        let v = self.value_passes(
            &tree,
            &mut enc,
            &mut prof,
            std::time::Instant::now(),
            with_bricks,
            &mut |_, _| {},
        )?;
        ctx.queue.submit([enc.finish()]);
        // The leaves' words become their normals once the values are written.
        upload(&a.final_words);
        ctx.check()?;
        Ok((pages, dummy, v))
    }

    /// Refuses levels this device cannot build, a grid that is not 2^levels a side, tiles not
    /// between 1 and `levels` levels.
    fn check_tiling(&self, t: &Tiling) -> Result<()> {
        self.check_levels(t.levels)?;
        if t.grid.resolution != 1 << t.levels {
            return Err(SvoError::InvalidArgument(format!(
                "a tiled build's grid has 2^levels = {} voxels a side, not {}",
                1u32 << t.levels,
                t.grid.resolution
            )));
        }
        if t.tile_levels == 0 || t.tile_levels > t.levels {
            return Err(SvoError::InvalidArgument(format!(
                "tile_levels must be between 1 and the levels ({}), not {}",
                t.levels, t.tile_levels
            )));
        }
        Ok(())
    }

    /// Loads a tiled file: levels `0 ..= max_levels` (all by default) of the tiles that the
    /// world-space box `region` meets and one tile around them (all by default: a region's
    /// bricks average the nodes across its border), the bricks written on the GPU.
    /// With `keep_leaves` the octree keeps what the renderer's light pass needs (leaf colours by
    /// node word, level lists): at fewer levels, its finest nodes' colours are their MIP values'
    /// (the occupied part's) and their normals the file's interior normals.
    pub fn load_tiled(
        &self,
        path: &Path,
        max_levels: Option<u32>,
        region: Option<([f32; 3], [f32; 3])>,
        keep_leaves: bool,
    ) -> Result<Octree> {
        let info = read_info(path)?;
        if max_levels == Some(0) {
            return Err(SvoError::InvalidArgument("max_levels must be at least 1".into()));
        }
        let depth = max_levels.map_or(info.levels, |m| m.min(info.levels));
        let side = 1i64 << (info.levels - info.tile_levels);
        let tiles = region.map(|(lo, hi)| {
            let tile = |p: [f32; 3], d: i64| {
                [0, 1, 2].map(|a| {
                    let t = ((p[a] as f64 - info.grid.origin[a] as f64) / info.grid.size as f64 * side as f64).floor();
                    ((t as i64).saturating_add(d)).clamp(0, side - 1) as u32
                })
            };
            (tile(lo, -1), tile(hi, 1))
        });
        let wall = std::time::Instant::now();
        let top = info.levels - info.tile_levels;
        let a = match depth >= top {
            true => assemble(&info, depth, tiles)?,
            false => {
                // Above the tiles: the tiles' roots MIP-mapped up on the GPU (values and normals),
                // then the tree cut at `depth`, whose nodes keep what was found there.
                let upper = assemble(&info, top, tiles)?;
                let (pages, dummy, v) = self.tree_on_gpu(&upper, top, false)?;
                let n = upper.meta.len() as u64;
                let ctx = self.voxelizer.context();
                let group = nodes_group(ctx, &NODES_READ_GROUP, &pages, &dummy);
                let (normals, enc) = self.interior_normals(&v.lists, &group, n as u32, top)?;
                let parts = [(&v.values[0], n * 4), (&v.values[1], n * 4), (&normals, n * 4)];
                let read = ctx.read_after::<u32>(enc, "svo.tiles.readback", &parts)?;
                upper
                    .truncated(depth as usize, [&read[0], &read[1]], &read[2])
                    .ok_or_else(|| SvoError::Format(format!("{}: corrupt tile index", path.display())))?
            }
        };
        let (pages, dummy, v) = self.tree_on_gpu(&a, depth, true)?;
        let ctx = self.voxelizer.context();
        let leaves = match keep_leaves {
            false => None,
            true => {
                let mut by_word = vec![0u32; a.meta.len() * 8];
                for (&w, &c) in a.leaf_words.iter().zip(&a.leaf_colors) {
                    by_word[w as usize] = c;
                }
                ctx.queue.write_buffer(&v.lists.meta, 0, bytemuck::cast_slice(&a.meta));
                Some(Leaves {
                    colors: ctx.storage_with("svo.octree.leaf_colors", bytemuck::cast_slice(&by_word), U::empty())?,
                    lists: v.lists.clone(),
                })
            }
        };
        let layout_buf = v.lists.layout.clone();
        let groups = OctreeGroups::new(ctx, &self.pipes, &layout_buf, &pages, &dummy, &v.bricks);
        Ok(Octree {
            ctx: ctx.clone(),
            pipes: self.pipes.clone(),
            grid: Grid {
                resolution: 1 << depth,
                ..info.grid
            },
            levels: depth,
            level_nodes: a.level_nodes,
            fragments: info.fragments,
            timings: vec![("wall".into(), wall.elapsed().as_secs_f64() * 1e3)],
            layout: v.layout,
            layout_buf,
            nodes: pages,
            bricks: v.bricks,
            groups,
            leaves,
            updatable: None,
        })
    }
}
