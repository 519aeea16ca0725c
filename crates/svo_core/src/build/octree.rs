//! The octree build: the voxelizer's build (fragment lists, top-down insertion, the leaves'
//! values), then the tile lists by level (`shaders/octree_levels.wgsl`), the bottom-up MIP-map
//! of node values and the brick pool written from them (`crate::octree::values`), and the leaves'
//! normals, all on the GPU.

use super::voxelizer::{Built, Snapshot, Voxelizer};
use crate::error::{Result, SvoError};
use crate::gpu::{bind, compute_pass, Profiler, Size};
use crate::mesh::Mesh;
use crate::octree::values::{
    brick_texture, encode_levels, encode_mipmap, write_bricks, BrickTarget, LevelLists, ValuePass, Values,
    LEVEL_INFO_BYTES,
};
use crate::octree::{node_pages, nodes_group, BrickLayout, Leaves, Octree, OctreeGroups, OctreePipelines, MAX_LEVELS};
use crate::shaders::NODES_WRITE_GROUP;
use crate::voxelize::{Grid, Mode, VoxelizeOptions, Voxels};
use std::sync::Arc;
use wgpu::BufferUsages as U;

/// What to build: `2^levels` voxels a side at the finest level, the voxelization mode, and
/// optionally the grid cube (default: the mesh's bounding cube with a margin).
#[derive(Clone, Debug)]
pub struct OctreeOptions {
    pub levels: u32,
    pub mode: Mode,
    pub origin: Option<[f32; 3]>,
    pub size: Option<f32>,
    /// Keep the leaves' colours and the level lists, which the renderer's light pass needs.
    pub keep_leaves: bool,
}

/// A static scene voxelized on a fixed grid, its state kept before its values are finished, so
/// that each update of a dynamic scene only voxelizes the parts that move
/// ([`Builder::build_over`]).
pub struct StaticOctree {
    pub(super) snapshot: Snapshot,
    /// The static voxels' colours and normals (x, y, z), from their sums: what an update in
    /// place starts from (`build::update`).
    pub(super) values: Vec<wgpu::Buffer>,
    pub(super) levels: u32,
    pub(super) keep_leaves: bool,
}

impl StaticOctree {
    pub fn grid(&self) -> Grid {
        self.snapshot.grid
    }
}

/// Builds octrees on one voxelizer's context; pipelines are compiled once.
#[derive(Clone)]
pub struct Builder {
    pub(super) voxelizer: Arc<Voxelizer>,
    pub(super) pipes: Arc<OctreePipelines>,
}

impl Builder {
    pub fn new(voxelizer: Arc<Voxelizer>) -> Builder {
        let ctx = voxelizer.context().clone();
        Builder {
            pipes: Arc::new(OctreePipelines::new(&ctx)),
            voxelizer,
        }
    }

    pub fn voxelizer(&self) -> &Arc<Voxelizer> {
        &self.voxelizer
    }

    /// Loads an octree saved with [`Octree::save`] or built tiled ([`Builder::build_tiled`]);
    /// a damaged file is a `Format` error. `max_levels` and `region` (a world-space box) load
    /// part of a tiled file ([`Builder::load_tiled`]).
    pub fn load(
        &self,
        path: &std::path::Path,
        max_levels: Option<u32>,
        region: Option<([f32; 3], [f32; 3])>,
    ) -> Result<Octree> {
        // Tiled files are versions 2 and up (read_info refuses the old ones with what to do).
        if crate::octree::file_version(path)? >= 2 {
            return self.load_tiled(path, max_levels, region, false);
        }
        if max_levels.is_some() || region.is_some() {
            return Err(SvoError::InvalidArgument(format!(
                "{} holds a whole octree (format 1): max_levels and region load part of a tiled file \
                 (svo.build_octree(..., out=...))",
                path.display()
            )));
        }
        Octree::load(self.voxelizer.context(), &self.pipes, path)
    }

    /// Most levels this device can build (its largest raster viewport).
    pub fn max_levels(&self) -> u32 {
        (31 - self.voxelizer.max_resolution().leading_zeros()).min(MAX_LEVELS)
    }

    /// Builds the octree of `mesh`. `progress(stage, fraction)` reports the voxelization.
    pub fn build(&self, mesh: &Mesh, opts: &OctreeOptions, progress: &mut dyn FnMut(&str, f64)) -> Result<Octree> {
        self.check_levels(opts.levels)?;
        let vopts = VoxelizeOptions {
            resolution: 1 << opts.levels,
            mode: opts.mode,
            origin: opts.origin,
            size: opts.size,
        };
        let b = self.voxelizer.build(mesh, &vopts, progress)?;
        self.finish(b, opts.levels, opts.keep_leaves, progress)
    }

    /// Builds the octree of given voxels (coordinates below 2^levels in `grid`, RGBA8 colours,
    /// normals, coverage in [0, 1]): each voxel becomes one fragment, merged as the rasterizer's are.
    pub fn build_from_voxels(&self, voxels: &Voxels, levels: u32) -> Result<Octree> {
        self.check_levels(levels)?;
        let g = &voxels.grid;
        if !(g.size.is_finite() && g.size > 0.0 && g.origin.iter().all(|o| o.is_finite())) {
            return Err(SvoError::InvalidArgument(format!(
                "the voxels' grid needs a finite origin and a positive finite size, not {:?} and {}",
                g.origin, g.size
            )));
        }
        let r = 1u32 << levels;
        if voxels.grid.resolution != r {
            return Err(SvoError::InvalidArgument(format!(
                "the voxels are a {0}^3 grid; {levels} levels need {r}^3: voxelize at resolution {r}",
                voxels.grid.resolution
            )));
        }
        let n = voxels.coords.len();
        if voxels.colors.len() != n || voxels.normals.len() != n || voxels.coverage.len() != n {
            return Err(SvoError::InvalidArgument(
                "coords, colors, normals and coverage must have one row per voxel".into(),
            ));
        }
        if let Some(c) = voxels.coords.iter().find(|c| c.iter().any(|&x| x >= r)) {
            return Err(SvoError::InvalidArgument(format!(
                "voxel {c:?} lies outside the {r}^3 grid"
            )));
        }
        if voxels
            .normals
            .iter()
            .flatten()
            .chain(&voxels.coverage)
            .any(|v| !v.is_finite())
        {
            return Err(SvoError::InvalidArgument("normals and coverage must be finite".into()));
        }
        let fragments: Vec<[u32; 4]> = (0..n)
            .map(|i| {
                let [x, y, z] = voxels.coords[i];
                let mask = (1u32 << (voxels.coverage[i].clamp(0.0, 1.0) * 4.0).round() as u32) - 1;
                let q = voxels.normals[i].map(|v| ((v.clamp(-1.0, 1.0) * 511.0).round() as i32 + 512) as u32);
                [
                    x | (y << 16),
                    z | (mask << 16),
                    u32::from_le_bytes(voxels.colors[i]),
                    q[0] | (q[1] << 10) | (q[2] << 20),
                ]
            })
            .collect();
        let b = self
            .voxelizer
            .build_from_fragments(voxels.grid, &fragments, &mut |_, _| {})?;
        self.finish(b, levels, false, &mut |_, _| {})
    }

    /// Voxelizes the static part of a dynamic scene (`mesh`, which may be empty) on `grid` and
    /// keeps it for [`Builder::build_over`].
    pub fn build_static(
        &self,
        mesh: &Mesh,
        grid: Grid,
        keep_leaves: bool,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<StaticOctree> {
        let levels = grid.levels();
        self.check_levels(levels)?;
        let vox = &self.voxelizer;
        let mut b = vox.begin(grid, Mode::Conservative)?;
        vox.add_mesh(&mut b, mesh, progress)?;
        let snapshot = vox.snapshot(&b)?;
        // What an update in place starts from; only an octree with its leaves kept is updated so.
        let bytes = match keep_leaves {
            true => b.voxel_count() as u64 * 4,
            false => 0,
        };
        if keep_leaves {
            vox.compact(&mut b)?;
        }
        let ctx = vox.context();
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        let [nx, ny, nz] = b.values.normals();
        let values = [b.values.colors(), nx, ny, nz].map(|from| {
            let to = ctx.buffer("svo.dynamic.static_values", bytes, U::COPY_SRC | U::COPY_DST)?;
            if bytes > 0 {
                enc.copy_buffer_to_buffer(from, 0, &to, 0, bytes);
            }
            Ok::<_, SvoError>(to)
        });
        let values = values.into_iter().collect::<Result<Vec<_>>>()?;
        ctx.queue.submit([enc.finish()]);
        ctx.check()?;
        vox.recycle(b);
        Ok(StaticOctree {
            snapshot,
            values,
            levels,
            keep_leaves,
        })
    }

    pub(crate) fn check_levels(&self, levels: u32) -> Result<()> {
        let max = self.max_levels();
        if levels < 1 || levels > max {
            return Err(SvoError::InvalidArgument(format!(
                "levels must be between 1 and {max} on this device, not {levels}"
            )));
        }
        Ok(())
    }

    /// MIP-maps a built tree's values and writes its bricks; with `keep_leaves`, the octree
    /// keeps what the renderer's light pass needs (leaf colours, level lists).
    fn finish(&self, b: Built, levels: u32, keep_leaves: bool, progress: &mut dyn FnMut(&str, f64)) -> Result<Octree> {
        self.finish_with(b, levels, keep_leaves, true, 0, progress)
            .map(|(o, _)| o)
    }

    /// [`Builder::finish`], the bricks written only `with_bricks` (a tile of a tiled build has
    /// none: its bricks need its neighbours'), with `room` tiles more than the tree holds in its
    /// pools (an updatable octree's: see `build::update`); also returns the interior nodes'
    /// values (RGBA16 by child tile).
    pub(crate) fn finish_with(
        &self,
        mut b: Built,
        levels: u32,
        keep_leaves: bool,
        with_bricks: bool,
        room: u32,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<(Octree, [wgpu::Buffer; 2])> {
        let ctx = self.voxelizer.context();
        let tiles = b.tile_count();
        let capacity = tiles.saturating_add(room);
        let meta = b.pools.nodes.meta.bufs[0].clone();
        let tree = Tree {
            tiles,
            capacity,
            levels,
            meta: &meta,
            nodes: b.pools.nodes.read_group(),
            colors: b.values.colors(),
            leaf_values: None,
        };
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        let v = self.value_passes(&tree, &mut enc, &mut b.prof, b.wall, with_bricks, progress)?;
        let nodes = node_pages(ctx, capacity)?;
        let leaf_colors = match keep_leaves {
            true => ctx.buffer("svo.octree.leaf_colors", capacity as u64 * 32, U::STORAGE | U::COPY_SRC)?,
            false => b.pools.nodes.dummy().clone(),
        };
        let bricks_start = std::time::Instant::now();
        // The octree keeps its own copy of the node pool; the build's pools are scratch.
        copy_pages(&mut enc, &b.pools.nodes.pages, &nodes, tiles);
        if keep_leaves {
            enc.copy_buffer_to_buffer(&meta, 0, &v.lists.meta, 0, tiles as u64 * 8);
        }
        let pool = nodes_group(ctx, &NODES_WRITE_GROUP, &nodes, b.pools.nodes.dummy());
        self.leaf_pass(&mut enc, &mut b, &v.lists.layout, tiles, &pool, &leaf_colors);
        b.prof.resolve(&mut enc);
        ctx.queue.submit([enc.finish()]);
        ctx.check()?;
        let bricks_wall = v.bricks_wall + bricks_start.elapsed().as_secs_f64() * 1e3;
        progress("bricks", 1.0);
        b.prof.collect(ctx)?;
        ctx.trace(b.wall, "bricks written");

        let mut level_nodes: Vec<u64> = v.counts[..levels as usize].iter().map(|&c| c as u64).collect();
        level_nodes.push(b.voxel_count() as u64);
        let mut timings = seed_breakdown(&b.timings());
        timings.insert(timings.len() - 1, ("mipmap_wall".into(), v.mipmap_wall));
        timings.insert(timings.len() - 1, ("bricks_wall".into(), bricks_wall));
        let layout_buf = v.lists.layout.clone();
        let leaves = keep_leaves.then(|| Leaves {
            colors: leaf_colors,
            lists: v.lists,
        });
        let dummy = b.pools.nodes.dummy().clone();
        let p = &*self.pipes;
        let groups = OctreeGroups::new(ctx, p, &layout_buf, &nodes, &dummy, &v.bricks);
        let octree = Octree {
            ctx: ctx.clone(),
            pipes: self.pipes.clone(),
            grid: b.grid,
            levels,
            level_nodes,
            fragments: b.fragments,
            timings,
            layout: v.layout,
            layout_buf,
            nodes,
            bricks: v.bricks,
            groups,
            leaves,
            updatable: None,
        };
        self.voxelizer.recycle(b);
        Ok((octree, v.values))
    }

    /// Records the leaves' pass over the first `tiles` tiles: each leaf's node word in `pool`
    /// (the octree's pages, a copy of the build's) becomes its voxel's normal, and its colour is
    /// copied out by node word into `leaf_colors` where that holds them.
    fn leaf_pass(
        &self,
        enc: &mut wgpu::CommandEncoder,
        b: &mut Built,
        layout: &wgpu::Buffer,
        tiles: u32,
        pool: &wgpu::BindGroup,
        leaf_colors: &wgpu::Buffer,
    ) {
        let ctx = self.voxelizer.context();
        let p = &*self.pipes;
        let [nx, ny, nz] = b.values.normals();
        let entries = [
            (0, layout.as_entire_binding()),
            (2, b.pools.nodes.meta.bufs[0].as_entire_binding()),
            (3, nx.as_entire_binding()),
            (4, ny.as_entire_binding()),
            (5, nz.as_entire_binding()),
            (6, b.values.colors().as_entire_binding()),
            (7, leaf_colors.as_entire_binding()),
        ];
        let g = bind(ctx, &p.leaf_normals, "svo.octree_leaf_normals", &entries);
        let t = b.prof.compute("leaf_normals");
        compute_pass(
            enc,
            "svo.octree_leaf_normals",
            t,
            &p.leaf_normals,
            &[(0, &g), (1, pool)],
            Size::Invocations(tiles),
        );
    }

    /// Records a tree's value passes into `enc`: the tile lists by level, the MIP-map (submitted,
    /// with the level counts read back) and, `with_bricks`, the brick pass (its last range left
    /// recorded in `enc`).
    pub(crate) fn value_passes(
        &self,
        tree: &Tree<'_>,
        enc: &mut wgpu::CommandEncoder,
        prof: &mut Profiler,
        wall: std::time::Instant,
        with_bricks: bool,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<TreeValues> {
        let ctx = self.voxelizer.context();
        let Tree {
            tiles,
            capacity,
            levels,
            ..
        } = *tree;
        let max_dim = ctx.limits.max_texture_dimension_3d;
        let layout = match with_bricks {
            true => BrickLayout::with_room(tiles, capacity, levels, max_dim)?,
            false => BrickLayout {
                cols: tiles.max(1),
                rows: 1,
                count: tiles,
                levels,
            },
        };
        let layout_buf = ctx.buffer("svo.octree.layout", 16, U::STORAGE | U::COPY_DST)?;
        ctx.queue.write_buffer(&layout_buf, 0, bytemuck::bytes_of(&layout));
        let texture_layout = match with_bricks {
            true => layout.holding(capacity),
            false => BrickLayout {
                cols: 1,
                rows: 1,
                count: 1,
                levels,
            },
        };
        // Room for more tiles: an updatable octree's, whose bricks are rewritten in place.
        let storage = capacity > tiles;
        let bricks = brick_texture(ctx, &texture_layout, wgpu::TextureFormat::Rgba8Unorm, storage);
        // Leaf-valued trees (no room) keep their leaves' values after the interior ones'.
        let leaves = tree.leaf_values.map_or(0, |v| v.len() as u64);
        let usage = U::STORAGE | U::COPY_SRC | U::COPY_DST;
        let values = [
            ctx.buffer("svo.octree.values", (capacity as u64 + leaves) * 4, usage)?,
            ctx.buffer("svo.octree.values", (capacity as u64 + leaves) * 4, usage)?,
        ];
        if let Some(v) = tree.leaf_values {
            for (c, buf) in values.iter().enumerate() {
                let words: Vec<u32> = v.iter().map(|w| w[c]).collect();
                ctx.queue
                    .write_buffer(buf, tiles as u64 * 4, bytemuck::cast_slice(&words));
            }
        }
        let lists = LevelLists::new(ctx, layout_buf, capacity)?;
        let info_staging = ctx.buffer(
            "svo.octree.level_info.readback",
            LEVEL_INFO_BYTES,
            U::MAP_READ | U::COPY_DST,
        )?;
        let p = &*self.pipes;
        ctx.trace(wall, "octree buffers created");
        encode_levels(ctx, enc, prof, p, &lists, (tree.meta, tiles), None);
        let bindings: &Values = &[
            (8, tree.colors.as_entire_binding()),
            (9, values[0].as_entire_binding()),
            (10, values[1].as_entire_binding()),
        ];
        let build_lists = LevelLists {
            meta: tree.meta.clone(),
            ..lists.clone()
        };
        let vox = &self.voxelizer;
        let level = |l: u32| vox.level_buffer(l);
        let [mipmap, bricks_pipe] = p.value_pipelines(ctx, tree.leaf_values.is_some());
        let pass = |pipe, timing| ValuePass {
            pipe,
            lists: &build_lists,
            values: bindings,
            nodes: tree.nodes,
            timing,
        };
        encode_mipmap(ctx, enc, prof, &pass(mipmap, "mipmap"), levels, &level);
        // Both value stages are timed by the wall clock around their own submission as well:
        // lavapipe's timestamps under-report the brick pass several times over.
        enc.copy_buffer_to_buffer(&lists.info, 0, &info_staging, 0, LEVEL_INFO_BYTES);
        prof.resolve(enc);
        let e = std::mem::replace(enc, ctx.device.create_command_encoder(&Default::default()));
        let t0 = std::time::Instant::now();
        ctx.queue.submit([e.finish()]);
        let counts: Vec<u32> = ctx.map_read_with(&info_staging, |bytes| bytemuck::pod_collect_to_vec(&bytes[..64]))?;
        let mipmap_wall = t0.elapsed().as_secs_f64() * 1e3;
        prof.collect(ctx)?;
        ctx.trace(wall, "mipmap done");
        let bricks_start = std::time::Instant::now();
        if with_bricks {
            let target = BrickTarget {
                layout: &layout,
                textures: &[&bricks],
                texel_bytes: 4,
                staging: None,
            };
            write_bricks(ctx, enc, prof, &pass(bricks_pipe, "bricks"), &target, progress)?;
        }
        Ok(TreeValues {
            layout,
            lists,
            bricks,
            values,
            counts,
            mipmap_wall,
            bricks_wall: bricks_start.elapsed().as_secs_f64() * 1e3,
        })
    }
}

/// A tree the value passes run over: its node pool's read-only group and tile metadata, and
/// its leaves' values (`colors` by leaf index; or, `leaf_values`, RGBA16 in the value buffers
/// after the interior nodes').
pub(crate) struct Tree<'a> {
    pub tiles: u32,
    /// Tiles the octree made from it has room for (at least `tiles`).
    pub capacity: u32,
    pub levels: u32,
    pub meta: &'a wgpu::Buffer,
    pub nodes: &'a wgpu::BindGroup,
    pub colors: &'a wgpu::Buffer,
    pub leaf_values: Option<&'a [[u32; 2]]>,
}

/// What the value passes made: the brick layout and texture, the level lists, the nodes'
/// values (RGBA16 by child tile: red-green, blue-alpha), the nodes per level, wall times.
pub(crate) struct TreeValues {
    pub layout: BrickLayout,
    pub lists: LevelLists,
    pub bricks: wgpu::Texture,
    pub values: [wgpu::Buffer; 2],
    pub counts: Vec<u32>,
    pub mipmap_wall: f64,
    pub bricks_wall: f64,
}

/// Records copies of the first `tiles` tiles of the node pages `from` into `to` (pages of the
/// same size, `to`'s possibly fewer or shorter).
fn copy_pages(enc: &mut wgpu::CommandEncoder, from: &[wgpu::Buffer], to: &[wgpu::Buffer], tiles: u32) {
    let mut left = tiles as u64 * 32;
    for (f, t) in from.iter().zip(to) {
        let n = left.min(f.size()).min(t.size());
        if n > 0 {
            enc.copy_buffer_to_buffer(f, 0, t, 0, n);
        }
        left -= n;
    }
}

/// The seed's table from the stage times: fragment list (setup, compute and raster), flag (with
/// the unique step before the levels and the resolve step after them), create, init,
/// octree (their sum), write (the leaves' values: merge, compact, leaf normals; and the bricks),
/// mipmap (the tile lists by level and the MIP-map), total; then wall.
pub(super) fn seed_breakdown(stages: &[(String, f64)]) -> Vec<(String, f64)> {
    let get = |names: &[&str]| -> f64 {
        stages
            .iter()
            .filter(|(n, _)| names.contains(&n.as_str()))
            .map(|(_, t)| t)
            .sum()
    };
    let fragment_list = get(&["setup", "compute", "raster"]);
    let (flag, create, init) = (get(&["unique", "flag", "resolve"]), get(&["create"]), get(&["init"]));
    let write = get(&["merge", "compact", "leaf_normals", "bricks"]);
    let mipmap = get(&["levels", "mipmap"]);
    let octree = flag + create + init;
    vec![
        ("fragment_list".into(), fragment_list),
        ("flag".into(), flag),
        ("create".into(), create),
        ("init".into(), init),
        ("octree".into(), octree),
        ("write".into(), write),
        ("mipmap".into(), mipmap),
        ("total".into(), fragment_list + octree + write + mipmap),
        ("wall".into(), get(&["wall"])),
    ]
}
