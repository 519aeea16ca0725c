//! A dynamic scene's octree updated in place (`shaders/bricks_update.wgsl`), the seed's way: the
//! static parts' voxelization is resumed and only the dynamic parts are rasterized and inserted
//! into it, and then only what they can change is redone. The changed leaves lie in the boxes
//! the dynamic parts cover now and covered at the last update (`Region`s); the tiles whose
//! bricks read a node over those boxes are listed by level on the GPU
//! (`octree_levels.wgsl`'s `count_dirty`, `scatter_dirty`), and only they are MIP-mapped again
//! (bottom-up, each reading its children's kept or new values) and have their bricks rewritten
//! in place in the brick texture. Every other tile's value and brick is the one the last update
//! left, which is what a full build gives there: nothing under it changed.
//!
//! The octree is built with room for more tiles (pages, bricks, values, lists): the static
//! tiles keep their indices and bricks, and the dynamic parts' tiles, allocated after them each
//! update, reuse the room. An update that needs more falls back to a full build with more room.

use super::octree::{Builder, StaticOctree};
use crate::error::Result;
use crate::gpu::{bind, compute_pass, Growable, Size};
use crate::mesh::Mesh;
use crate::octree::values::{
    encode_levels, encode_mipmap, DirtyLists, LevelLists, ValuePass, Values, ALL_LEVELS_ARGS, LEVEL_INFO_BYTES,
};
use crate::octree::{nodes_group, BrickLayout, Octree};
use crate::shaders::NODES_WRITE_GROUP;
use crate::voxelize::{touched_values, Grid};
use wgpu::BufferUsages as U;

/// A box of finest voxels `lo <= c < hi` whose leaves an update may change; mirrors `Region`
/// in `shaders/octree_levels.wgsl` (whose `Regions` holds `MAX_REGIONS` after a count).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Region {
    pub lo: [u32; 4],
    pub hi: [u32; 4],
}

impl Region {
    /// The voxels of `grid` a conservative voxelization of geometry inside the world-space box
    /// `lo ..= hi` can mark: the voxels it overlaps and one more on every side (the rasterizer's
    /// dilation and rounding); None where that misses the grid.
    pub fn around(grid: &Grid, lo: [f32; 3], hi: [f32; 3]) -> Option<Region> {
        let r = grid.resolution as f64;
        let cell = |p: f32, a: usize| ((p as f64 - grid.origin[a] as f64) / grid.size as f64 * r).floor();
        let lo: [f64; 3] = std::array::from_fn(|a| (cell(lo[a], a) - 1.0).clamp(0.0, r));
        let hi: [f64; 3] = std::array::from_fn(|a| (cell(hi[a], a) + 2.0).clamp(0.0, r));
        if (0..3).any(|a| lo[a].partial_cmp(&hi[a]) != Some(std::cmp::Ordering::Less)) {
            return None;
        }
        Some(Region {
            lo: [lo[0] as u32, lo[1] as u32, lo[2] as u32, 0],
            hi: [hi[0] as u32, hi[1] as u32, hi[2] as u32, 0],
        })
    }

    fn union(&self, o: &Region) -> Region {
        Region {
            lo: std::array::from_fn(|a| self.lo[a].min(o.lo[a])),
            hi: std::array::from_fn(|a| self.hi[a].max(o.hi[a])),
        }
    }
}

/// Most boxes an update tests every tile against (`MAX_REGIONS` in `octree_levels.wgsl`); more
/// are joined into their bounding box.
const MAX_REGIONS: usize = 64;

/// The update's struct and constant that `octree_levels.wgsl` declares too.
#[cfg(test)]
pub(crate) fn shared() -> (crate::shaders::Mirror, crate::shaders::SharedConstant) {
    use crate::shaders::{self, mirror};
    (
        mirror!(Region => "Region" in shaders::OCTREE_LEVELS; lo, hi),
        ("MAX_REGIONS", &shaders::OCTREE_LEVELS, MAX_REGIONS as f64),
    )
}

/// What an octree keeps to be updated in place: its room, its interior nodes' values, the lists
/// of the tiles an update redoes, and the boxes its dynamic parts covered.
pub(crate) struct Updatable {
    capacity: u32,
    values: [wgpu::Buffer; 2],
    /// The boxes an update tests (`Regions`), the read-back of its level counts, and the
    /// octree's node pool bound writable: made once.
    regions_buf: wgpu::Buffer,
    info_staging: wgpu::Buffer,
    pool: wgpu::BindGroup,
    /// Every voxel's colour and normal: the static ones', then the touched ones' of an update.
    voxels: Growable,
    dirty: LevelLists,
    /// The redone tiles' node words on their way from the build's pool to the octree's.
    staged: wgpu::Buffer,
    /// A word per tile: whether this update redoes it.
    marks: wgpu::Buffer,
    regions: Vec<Region>,
}

impl Builder {
    /// The octree of the static scene `s` with `dynamic` (triangles on its grid, inside the
    /// boxes `regions`) added: the octree a build of both together gives, their fragments
    /// merged exactly (integer sums), whatever `dynamic` was before. Where `s` keeps its leaves
    /// (a renderer's), the octree has room for as many dynamic tiles again and can be updated
    /// in place ([`Builder::update_over`]).
    pub fn build_over(
        &self,
        s: &StaticOctree,
        dynamic: &Mesh,
        regions: &[Region],
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<Octree> {
        let vox = &self.voxelizer;
        let mut b = vox.resume(&s.snapshot)?;
        vox.add_mesh(&mut b, dynamic, progress)?;
        vox.compact(&mut b)?;
        if !s.keep_leaves {
            return self.finish_with(b, s.levels, false, true, 0, progress).map(|(o, _)| o);
        }
        let (tiles, statics) = (b.tile_count(), s.snapshot.tiles());
        let room = (tiles - statics.min(tiles))
            .saturating_add(tiles / 8)
            .saturating_add(1024);
        let (mut octree, values) = self.finish_with(b, s.levels, true, true, room, progress)?;
        let ctx = self.voxelizer.context();
        let capacity = tiles.saturating_add(room);
        let dummy = self.pipes.unused[1].clone();
        octree.updatable = Some(Updatable {
            capacity,
            values,
            regions_buf: ctx.buffer(
                "svo.octree.regions",
                16 + MAX_REGIONS as u64 * 32,
                U::STORAGE | U::COPY_DST,
            )?,
            info_staging: ctx.buffer(
                "svo.octree.level_info.readback",
                LEVEL_INFO_BYTES,
                U::MAP_READ | U::COPY_DST,
            )?,
            pool: nodes_group(ctx, &NODES_WRITE_GROUP, &octree.nodes, &dummy),
            dirty: LevelLists::new(ctx, octree.layout_buf.clone(), capacity)?,
            staged: ctx.buffer("svo.octree.staged_words", capacity as u64 * 32, U::STORAGE)?,
            marks: ctx.buffer("svo.octree.dirty_marks", capacity as u64 * 4, U::STORAGE)?,
            voxels: touched_values(),
            regions: joined(regions.to_vec()),
        });
        Ok(octree)
    }

    /// Updates `octree` (made by [`Builder::build_over`] of `s`) to `s` with `dynamic` (inside
    /// the boxes `regions`), in place, to what `build_over` would give. False where it cannot
    /// (an octree without room, or the dynamic parts need more tiles than it has room for):
    /// then nothing changed, and a `build_over` makes the octree. After an error the octree
    /// is no longer updatable (the next update rebuilds it).
    pub fn update_over(
        &self,
        s: &StaticOctree,
        dynamic: &Mesh,
        octree: &mut Octree,
        regions: &[Region],
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<bool> {
        let Some(mut up) = octree.updatable.take() else {
            return Ok(false);
        };
        let now = joined(regions.to_vec());
        let updated = self.update_in_place(s, dynamic, octree, &mut up, &now, progress)?;
        if updated {
            up.regions = now;
        }
        octree.updatable = Some(up);
        Ok(updated)
    }

    fn update_in_place(
        &self,
        s: &StaticOctree,
        dynamic: &Mesh,
        octree: &mut Octree,
        up: &mut Updatable,
        now: &[Region],
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<bool> {
        let vox = &self.voxelizer;
        let ctx = vox.context();
        let mut b = vox.resume(&s.snapshot)?;
        // The voxels' values start as the static ones; the merge writes those of the voxels the
        // dynamic parts touch (no compaction of every voxel's sums).
        let mut voxels = std::mem::replace(&mut up.voxels, touched_values());
        let statics = b.voxel_count();
        voxels.ensure(ctx, statics.max(1), 0)?;
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        for (from, to) in s.values.iter().zip(&voxels.bufs) {
            enc.copy_buffer_to_buffer(from, 0, to, 0, from.size().min(statics as u64 * 4));
        }
        ctx.queue.submit([enc.finish()]);
        b.touched = Some(voxels);
        vox.add_mesh(&mut b, dynamic, progress)?;
        let voxels = b.touched.take().expect("given above");
        let tiles = b.tile_count();
        let Some(leaves) = octree.leaves.as_ref().filter(|_| tiles <= up.capacity) else {
            up.voxels = voxels;
            vox.recycle(b);
            return Ok(false);
        };
        let [color, nx, ny, nz] = [0, 1, 2, 3].map(|i| &voxels.bufs[i]);
        // Where the leaves change: where the dynamic parts were and where they are.
        let changed = joined(up.regions.iter().chain(now).copied().collect());
        let count = [changed.len() as u32, 0, 0, 0];
        ctx.queue.write_buffer(&up.regions_buf, 0, bytemuck::cast_slice(&count));
        if !changed.is_empty() {
            ctx.queue
                .write_buffer(&up.regions_buf, 16, bytemuck::cast_slice(&changed));
        }
        let layout = BrickLayout {
            count: tiles,
            ..octree.layout
        };
        ctx.queue
            .write_buffer(&octree.layout_buf, 0, bytemuck::bytes_of(&layout));
        let p = &*self.pipes;
        let [count_dirty, scatter_dirty, update_bricks, stage_words, apply_words] = p.update_pipelines(ctx);
        let meta = b.pools.nodes.meta.bufs[0].clone();
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        for lists in [&leaves.lists, &up.dirty] {
            enc.clear_buffer(&lists.info, 0, None);
        }
        enc.copy_buffer_to_buffer(&meta, 0, &leaves.lists.meta, 0, tiles as u64 * 8);
        // Every tile by level (the light pass's lists, and the nodes per level), then the
        // tiles to redo.
        let dirty = DirtyLists {
            count: count_dirty,
            scatter: scatter_dirty,
            regions: &up.regions_buf,
            marks: &up.marks,
            lists: &up.dirty,
        };
        encode_levels(
            ctx,
            &mut enc,
            &mut b.prof,
            p,
            &leaves.lists,
            (&meta, tiles),
            Some(dirty),
        );
        let values: &Values = &[
            (8, color.as_entire_binding()),
            (9, up.values[0].as_entire_binding()),
            (10, up.values[1].as_entire_binding()),
        ];
        let pass = ValuePass {
            pipe: &p.mipmap,
            lists: &up.dirty,
            values,
            nodes: b.pools.nodes.read_group(),
            timing: "mipmap",
        };
        encode_mipmap(ctx, &mut enc, &mut b.prof, &pass, s.levels, &|l| vox.level_buffer(l));
        let view = octree.bricks.create_view(&Default::default());
        let mut entries = vec![
            (0, octree.layout_buf.as_entire_binding()),
            (2, meta.as_entire_binding()),
            (4, up.dirty.info.as_entire_binding()),
            (5, up.dirty.level_tiles.as_entire_binding()),
            (6, wgpu::BindingResource::TextureView(&view)),
        ];
        entries.extend(values.iter().cloned());
        let g = bind(ctx, update_bricks, "svo.bricks_update", &entries);
        let t = b.prof.compute("bricks");
        compute_pass(
            &mut enc,
            "svo.bricks_update",
            t,
            update_bricks,
            &[(0, &g), (1, b.pools.nodes.read_group())],
            Size::Indirect(&up.dirty.args, ALL_LEVELS_ARGS),
        );
        // The redone tiles' node words: the build's, leaves turned into normals and their
        // colours copied out, staged and then written into the octree's pool (every other
        // tile's words are as the last update left them).
        let entries = [
            (0, octree.layout_buf.as_entire_binding()),
            (2, meta.as_entire_binding()),
            (3, nx.as_entire_binding()),
            (4, ny.as_entire_binding()),
            (5, nz.as_entire_binding()),
            (6, color.as_entire_binding()),
            (7, leaves.colors.as_entire_binding()),
            (8, up.dirty.info.as_entire_binding()),
            (9, up.dirty.level_tiles.as_entire_binding()),
            (10, up.staged.as_entire_binding()),
        ];
        let g = bind(ctx, stage_words, "svo.octree_leaf_normals", &entries);
        let t = b.prof.compute("leaf_normals");
        let all_listed = Size::Indirect(&up.dirty.args, ALL_LEVELS_ARGS);
        let build_pool = b.pools.nodes.write_group();
        compute_pass(
            &mut enc,
            "svo.octree_leaf_normals",
            t,
            stage_words,
            &[(0, &g), (1, build_pool)],
            all_listed,
        );
        let g = bind(ctx, apply_words, "svo.octree_leaf_normals", &entries[7..]);
        let t = b.prof.compute("leaf_normals");
        compute_pass(
            &mut enc,
            "svo.octree_leaf_normals",
            t,
            apply_words,
            &[(0, &g), (1, &up.pool)],
            all_listed,
        );
        enc.copy_buffer_to_buffer(&leaves.lists.info, 0, &up.info_staging, 0, LEVEL_INFO_BYTES);
        b.prof.resolve(&mut enc);
        let start = std::time::Instant::now();
        ctx.queue.submit([enc.finish()]);
        let counts: Vec<u32> =
            ctx.map_read_with(&up.info_staging, |bytes| bytemuck::pod_collect_to_vec(&bytes[..64]))?;
        let values_wall = start.elapsed().as_secs_f64() * 1e3;
        ctx.check()?;
        b.prof.collect(ctx)?;
        progress("bricks", 1.0);
        ctx.trace(b.wall, "updated in place");
        let mut level_nodes: Vec<u64> = counts[..s.levels as usize].iter().map(|&c| c as u64).collect();
        level_nodes.push(b.voxel_count() as u64);
        let mut timings = super::octree::seed_breakdown(&b.timings());
        timings.insert(timings.len() - 1, ("values_wall".into(), values_wall));
        octree.layout = layout;
        octree.level_nodes = level_nodes;
        octree.fragments = b.fragments;
        octree.timings = timings;
        up.voxels = voxels;
        vox.recycle(b);
        Ok(true)
    }
}

/// `regions`, joined into their bounding box where there are more than [`MAX_REGIONS`].
fn joined(regions: Vec<Region>) -> Vec<Region> {
    match regions.len() > MAX_REGIONS {
        true => vec![regions[1..].iter().fold(regions[0], |a, r| a.union(r))],
        false => regions,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_region_holds_the_voxels_around_its_box_and_misses_outside_the_grid() {
        let grid = Grid {
            origin: [0.0, 0.0, 0.0],
            size: 8.0,
            resolution: 8,
        };
        let r = Region::around(&grid, [2.5, 0.0, 3.0], [2.5, 7.9, 3.0]).expect("inside");
        assert_eq!((r.lo, r.hi), ([1, 0, 2, 0], [4, 8, 5, 0]));
        assert_eq!(Region::around(&grid, [9.5, 1.0, 1.0], [12.0, 2.0, 2.0]), None);
        assert_eq!(Region::around(&grid, [-5.0, 1.0, 1.0], [-2.5, 2.0, 2.0]), None);
        let many: Vec<Region> = (0..MAX_REGIONS as u32 + 1)
            .map(|i| Region {
                lo: [i, 0, 0, 0],
                hi: [i + 1, 1, 1, 0],
            })
            .collect();
        let j = joined(many);
        assert_eq!(
            j,
            vec![Region {
                lo: [0, 0, 0, 0],
                hi: [MAX_REGIONS as u32 + 1, 1, 1, 0]
            }]
        );
    }
}
