//! Dynamic scenes through the Rust API: a static scene's kept voxelization with moving parts
//! added ([`Builder::build_over`]) is the octree a build of the whole scene in its final pose
//! gives, whatever poses came before; and the renderer's updates match a new renderer.

use proptest::prelude::*;
use std::collections::BTreeMap;
use std::sync::Arc;
use svo_core::build::Region;
use svo_core::render::{PartKey, IDENTITY};
use svo_core::{Builder, Context, Material, Mesh, Mode, OctreeOptions, RenderOptions, Renderer, Scene, Voxelizer};

mod common;

/// A closed octahedron of radius `r` at `c`, one colour.
fn octahedron(c: [f32; 3], r: f32, rgba: [u8; 4]) -> Mesh {
    common::octahedron(c, r, [rgba; 6])
}

fn builder() -> Builder {
    Builder::new(Arc::new(Voxelizer::new(
        Context::shared().expect("a GPU adapter (lavapipe in CI)"),
    )))
}

/// Every occupied node by (level, coordinates), with its word where it is a leaf (its packed
/// normal; interior words point at tiles, whose order the allocator's atomics choose).
fn nodes_by_place(o: &svo_core::Octree) -> BTreeMap<(u32, [u32; 3]), u32> {
    let words = o.read_nodes().unwrap();
    let mut out = BTreeMap::new();
    let root_occupied = words[0] & 0x8000_0000 != 0;
    let mut stack: Vec<(usize, u32, [u32; 3])> = root_occupied.then_some((0, 0, [0; 3])).into_iter().collect();
    while let Some((n, l, c)) = stack.pop() {
        out.insert((l, c), if l == o.levels { words[n] } else { 0 });
        if l == o.levels {
            continue;
        }
        let child = (words[n] & 0x7fff_ffff) as usize;
        for k in 0..8usize {
            if words[child * 8 + k] & 0x8000_0000 != 0 {
                let cc = [0, 1, 2].map(|a| 2 * c[a] + ((k >> a) & 1) as u32);
                stack.push((child * 8 + k, l + 1, cc));
            }
        }
    }
    out
}

/// The octree's values at the centre of every occupied node, each level at its own lod.
fn values_by_place(o: &svo_core::Octree, places: &BTreeMap<(u32, [u32; 3]), u32>) -> Vec<[f32; 4]> {
    let g = &o.grid;
    let mut out = Vec::new();
    for level in 1..=o.levels {
        let cell = g.size / (1u32 << level) as f32;
        let pts: Vec<[f32; 3]> = places
            .keys()
            .filter(|(l, _)| *l == level)
            .map(|(_, c)| std::array::from_fn(|a| g.origin[a] + (c[a] as f32 + 0.5) * cell))
            .collect();
        out.extend(o.sample(&pts, (o.levels - level) as f32).unwrap());
    }
    out
}

fn assert_same_octree(a: &svo_core::Octree, b: &svo_core::Octree) {
    assert_eq!(a.level_nodes, b.level_nodes);
    assert_eq!(a.tile_count(), b.tile_count());
    let (pa, pb) = (nodes_by_place(a), nodes_by_place(b));
    assert_eq!(pa, pb, "occupied nodes or leaf normals differ");
    let (va, vb) = (values_by_place(a, &pa), values_by_place(b, &pb));
    for (i, (x, y)) in va.iter().zip(&vb).enumerate() {
        // The same texels through the hardware filter, from bricks at other places in the pool.
        assert!(
            x.iter().zip(y).all(|(p, q)| (p - q).abs() <= 1e-6),
            "value {i}: {x:?} != {y:?}"
        );
    }
}

/// Every brick's texels by the place of its node (level and coordinates): bricks sit where their
/// tiles' indices put them, which the allocator's order chooses.
fn bricks_by_place(o: &svo_core::Octree) -> BTreeMap<(u32, [u32; 3]), Vec<[u8; 4]>> {
    let words = o.read_nodes().unwrap();
    let texels = o.read_bricks().unwrap();
    let l = o.layout();
    let [w, h, _] = l.extent();
    let mut out = BTreeMap::new();
    let mut stack: Vec<(usize, u32, [u32; 3])> = vec![(0, 0, [0; 3])];
    while let Some((n, lv, c)) = stack.pop() {
        if lv == o.levels || words[n] & 0x8000_0000 == 0 {
            continue;
        }
        let t = words[n] & 0x7fff_ffff;
        let base = [t % l.cols, (t / l.cols) % l.rows, t / (l.cols * l.rows)].map(|v| 3 * v);
        let mut brick = Vec::with_capacity(27);
        for z in 0..3 {
            for y in 0..3 {
                for x in 0..3 {
                    let i = (((base[2] + z) * h + base[1] + y) * w + base[0] + x) as usize * 4;
                    brick.push(texels[i..i + 4].try_into().unwrap());
                }
            }
        }
        out.insert((lv, c), brick);
        for k in 0..8usize {
            let m = t as usize * 8 + k;
            if words[m] & 0x8000_0000 != 0 {
                stack.push((m, lv + 1, [0, 1, 2].map(|a| 2 * c[a] + ((k >> a) & 1) as u32)));
            }
        }
    }
    out
}

/// The conservative octree of `meshes` together on `grid`, built from scratch.
fn build_of(b: &Builder, meshes: &[&Mesh], grid: &svo_core::Grid, keep_leaves: bool) -> svo_core::Octree {
    let mut all = Mesh::default();
    for m in meshes {
        all.append(m);
    }
    let opts = OctreeOptions {
        levels: grid.levels(),
        mode: Mode::Conservative,
        origin: Some(grid.origin),
        size: Some(grid.size),
        keep_leaves,
    };
    b.build(&all, &opts, &mut |_, _| {}).unwrap()
}

/// The boxes of voxels of `grid` that `mesh` can mark (one box: the tests move one part).
fn regions(grid: &svo_core::Grid, mesh: &Mesh) -> Vec<Region> {
    match mesh.positions.is_empty() {
        true => Vec::new(),
        false => {
            let (lo, hi) = mesh.bounds();
            Region::around(grid, lo, hi).into_iter().collect()
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 8, ..ProptestConfig::default() })]

    /// Updates in place: after any sequence of poses (some with the part gone) the octree is the
    /// from-scratch build of the last, every node, leaf normal, value and brick texel, though
    /// only the tiles around where the part was and is were redone.
    #[test]
    fn updates_in_place_give_the_build_of_the_last(
        poses in prop::collection::vec((-0.6f32..0.6, -0.6f32..0.6, 0.05f32..0.5, 0u8..4), 1..5)
    ) {
        let b = builder();
        let levels = 5;
        let statics = octahedron([0.0; 3], 0.7, [200, 40, 40, 255]);
        let grid = svo_core::Grid { origin: [-1.2; 3], size: 2.4, resolution: 1 << levels };
        let kept = b.build_static(&statics, grid, true, &mut |_, _| {}).unwrap();
        let first = octahedron([0.5, 0.5, 0.3], 0.2, [40, 40, 220, 255]);
        let mut o = b.build_over(&kept, &first, &regions(&grid, &first), &mut |_, _| {}).unwrap();
        let mut moving = first;
        for &(x, y, r, gone) in &poses {
            moving = match gone {
                0 => Mesh::default(),
                _ => octahedron([x, y, 0.3], r, [40, 40, 220, 255]),
            };
            let done = b.update_over(&kept, &moving, &mut o, &regions(&grid, &moving), &mut |_, _| {}).unwrap();
            prop_assert!(done, "the octree had room for the part");
        }
        let fresh = build_of(&b, &[&statics, &moving], &grid, true);
        assert_same_octree(&o, &fresh);
        prop_assert_eq!(bricks_by_place(&o), bricks_by_place(&fresh));
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, ..ProptestConfig::default() })]

    /// Static and dynamic octahedra overlap (they share leaves, whose fragments merge); after
    /// any sequence of poses the result equals a from-scratch build of the final pose.
    #[test]
    fn any_sequence_of_poses_gives_the_build_of_the_last(
        poses in prop::collection::vec((-0.6f32..0.6, -0.6f32..0.6, 0.05f32..0.5), 1..4)
    ) {
        let b = builder();
        let levels = 5;
        let statics = octahedron([0.0; 3], 0.7, [200, 40, 40, 255]);
        let grid = svo_core::Grid { origin: [-1.2; 3], size: 2.4, resolution: 1 << levels };
        let kept = b.build_static(&statics, grid, false, &mut |_, _| {}).unwrap();
        let mut last = None;
        for &(x, y, r) in &poses {
            let moving = octahedron([x, y, 0.3], r, [40, 40, 220, 255]);
            last = Some((b.build_over(&kept, &moving, &[], &mut |_, _| {}).unwrap(), moving));
        }
        let (updated, moving) = last.unwrap();
        let fresh = build_of(&b, &[&statics, &moving], &grid, false);
        assert_same_octree(&updated, &fresh);
    }
}

/// A part moved away returns the static voxels exactly; removing it as well.
#[test]
fn a_part_that_leaves_leaves_the_static_octree() {
    let b = builder();
    let statics = octahedron([0.0; 3], 0.7, [200, 200, 200, 255]);
    let grid = svo_core::Grid {
        origin: [-1.2; 3],
        size: 2.4,
        resolution: 32,
    };
    let kept = b.build_static(&statics, grid, false, &mut |_, _| {}).unwrap();
    let near = octahedron([0.3, 0.0, 0.0], 0.5, [0, 0, 255, 255]);
    let with = b.build_over(&kept, &near, &[], &mut |_, _| {}).unwrap();
    let gone = b.build_over(&kept, &Mesh::default(), &[], &mut |_, _| {}).unwrap();
    let alone = build_of(&b, &[&statics], &grid, false);
    assert!(with.node_count() > alone.node_count());
    assert_same_octree(&gone, &alone);
}

/// The renderer's updates: moved, added and removed parts give the octree and the frame a new
/// renderer of the final scene (on the same grid) gives.
#[test]
fn renderer_updates_match_a_new_renderer() {
    let b = builder();
    let mut scene = Scene::default();
    scene
        .add(&octahedron([0.0, -0.5, 0.0], 0.8, [220; 4]), Material::default())
        .unwrap();
    let mut at = IDENTITY;
    at[0][3] = 0.4;
    scene
        .add_part(
            &octahedron([0.0; 3], 0.25, [255, 255, 255, 255]),
            &at,
            Material::default(),
            true,
            Some("ball"),
        )
        .unwrap();
    scene
        .add_light(svo_core::Light {
            position: [0.0, 1.5, 0.5],
            ..svo_core::Light::new(svo_core::LightKind::Point, 3.0, [1.0; 3]).unwrap()
        })
        .unwrap();
    let opts = RenderOptions {
        levels: 5,
        shadow_size: 128,
        origin: Some([-1.5; 3]),
        size: Some(3.0),
        ..RenderOptions::default()
    };
    let mut r = Renderer::new(&b, scene, opts.clone(), &mut |_, _| {}).unwrap();
    at[0][3] = -0.5;
    at[1][3] = 0.2;
    r.set_transform(PartKey::Name("ball"), &at).unwrap();
    let cube = octahedron([0.0; 3], 0.2, [255, 0, 0, 255]);
    r.add_part(&cube, &IDENTITY, Material::default(), Some("cube")).unwrap();
    r.update(&mut |_, _| {}).unwrap();
    r.remove_part(PartKey::Index(1)).unwrap();
    let frame = r.render(48, 48, None).unwrap();
    let mut fresh = Renderer::new(&b, r.scene().clone(), opts, &mut |_, _| {}).unwrap();
    assert_same_octree(r.octree(), fresh.octree());
    let expected = fresh.render(48, 48, None).unwrap();
    let (a, e) = (frame.output("color").unwrap(), expected.output("color").unwrap());
    let worst = a
        .iter()
        .flatten()
        .zip(e.iter().flatten())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0f32, f32::max);
    // Radiance is rgba16float: runs differ by a step where tiles land in another order.
    assert!(worst <= 2e-3, "largest difference {worst}");
    assert_eq!(
        r.scene().parts.iter().map(|p| p.name.as_str()).collect::<Vec<_>>(),
        ["part0", "cube"]
    );
}

/// A part that needs more tiles than the octree has room for is refused in place (false, the
/// octree as it was), and a new build over the static scene takes it.
#[test]
fn an_update_beyond_the_room_changes_nothing_and_a_build_takes_it() {
    let b = builder();
    let levels = 5;
    let grid = svo_core::Grid {
        origin: [-1.2; 3],
        size: 2.4,
        resolution: 1 << levels,
    };
    let kept = b
        .build_static(&octahedron([0.0; 3], 0.7, [200; 4]), grid, true, &mut |_, _| {})
        .unwrap();
    let small = octahedron([0.5, 0.5, 0.5], 0.05, [0, 0, 255, 255]);
    let mut o = b
        .build_over(&kept, &small, &regions(&grid, &small), &mut |_, _| {})
        .unwrap();
    let before = (nodes_by_place(&o), bricks_by_place(&o), o.level_nodes.clone());
    // Small triangles all through the grid: a tile for nearly every node of every level.
    let mut big = Mesh::default();
    for i in 0..4096u32 {
        let c = [i % 16, (i / 16) % 16, i / 256].map(|v| -1.1 + (v as f32 + 0.5) * 2.2 / 16.0);
        big.append(&octahedron(c, 0.02, [0, 255, 0, 255]));
    }
    let refused = b.update_over(&kept, &big, &mut o, &regions(&grid, &big), &mut |_, _| {});
    assert!(!refused.unwrap(), "the part needs more tiles than the room");
    assert_eq!((nodes_by_place(&o), bricks_by_place(&o), o.level_nodes.clone()), before);
    let rebuilt = b
        .build_over(&kept, &big, &regions(&grid, &big), &mut |_, _| {})
        .unwrap();
    assert!(rebuilt.tile_count() > o.tile_count() + 1024);
}
