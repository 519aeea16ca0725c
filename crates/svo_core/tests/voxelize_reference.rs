//! GPU voxelization against an exact double-precision CPU reference, on random triangles.

use proptest::prelude::*;
use std::collections::BTreeSet;
use std::sync::{Arc, OnceLock};
use svo_core::{Context, Mesh, Mode, VoxelizeOptions, Voxelizer};

fn voxelizer() -> Arc<Voxelizer> {
    static V: OnceLock<Arc<Voxelizer>> = OnceLock::new();
    V.get_or_init(|| {
        Arc::new(Voxelizer::new(
            Context::shared().expect("a GPU adapter (lavapipe in CI)"),
        ))
    })
    .clone()
}

type V3 = [f64; 3];

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Separating-axis test of a triangle (relative to a unit box's centre) with the closed box.
fn overlaps(t: [V3; 3]) -> bool {
    overlaps_within(t, 0.0)
}

/// As [`overlaps`], for the box grown by `eps` on every side.
fn overlaps_within(t: [V3; 3], eps: f64) -> bool {
    let e = [sub(t[1], t[0]), sub(t[2], t[1]), sub(t[0], t[2])];
    let mut axes = vec![[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], cross(e[0], e[1])];
    for f in e {
        for u in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
            axes.push(cross(f, u));
        }
    }
    axes.iter().all(|a| {
        let p = t.map(|v| dot(*a, v));
        let r = (0.5 + eps) * (a[0].abs() + a[1].abs() + a[2].abs());
        p.iter().cloned().fold(f64::INFINITY, f64::min) <= r
            && p.iter().cloned().fold(f64::NEG_INFINITY, f64::max) >= -r
    })
}

/// Every voxel of an R^3 grid at (origin, size) whose closed box meets a triangle of `mesh`.
fn reference(mesh: &Mesh, origin: [f32; 3], size: f32, r: u32) -> BTreeSet<[u32; 3]> {
    let mut out = BTreeSet::new();
    let scale = r as f64 / size as f64;
    for tri in &mesh.triangles {
        let t = tri.map(|i| {
            let p = mesh.positions[i as usize];
            std::array::from_fn(|a| (p[a] as f64 - origin[a] as f64) * scale)
        });
        let span = |a: usize| {
            let lo = t.iter().map(|v: &V3| v[a]).fold(f64::INFINITY, f64::min);
            let hi = t.iter().map(|v: &V3| v[a]).fold(f64::NEG_INFINITY, f64::max);
            ((lo.ceil() - 1.0).max(0.0) as u32)..=(hi.floor().min(r as f64 - 1.0) as u32)
        };
        for i in span(0) {
            for j in span(1) {
                for k in span(2) {
                    let c = [i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5];
                    if overlaps(t.map(|v| sub(v, c))) {
                        out.insert([i, j, k]);
                    }
                }
            }
        }
    }
    out
}

/// Whether voxel c, grown by `eps` voxels, meets a triangle of `mesh`.
fn near(mesh: &Mesh, origin: [f32; 3], size: f32, r: u32, c: [u32; 3], eps: f64) -> bool {
    let scale = r as f64 / size as f64;
    let centre = c.map(|v| v as f64 + 0.5);
    mesh.triangles.iter().any(|tri| {
        let t = tri.map(|i| {
            let p = mesh.positions[i as usize];
            let q: V3 = std::array::from_fn(|a| (p[a] as f64 - origin[a] as f64) * scale);
            sub(q, centre)
        });
        overlaps_within(t, eps)
    })
}

fn gpu(mesh: &Mesh, r: u32, mode: Mode) -> (BTreeSet<[u32; 3]>, [f32; 3], f32) {
    let v = voxelizer()
        .voxelize(mesh, &VoxelizeOptions::new(r, mode), &mut |_, _| {})
        .expect("voxelize");
    (v.coords.iter().copied().collect(), v.grid.origin, v.grid.size)
}

/// Conservative voxelization of `mesh` at r^3: every reference voxel, and extra ones only within
/// float32 rounding of a triangle (the README's tolerance).
fn check_conservative(mesh: &Mesh, r: u32) -> Result<(), String> {
    let (got, origin, size) = gpu(mesh, r, Mode::Conservative);
    let want = reference(mesh, origin, size, r);
    let missed: Vec<_> = want.difference(&got).collect();
    if !missed.is_empty() {
        return Err(format!("missed {missed:?}"));
    }
    let eps = 2.0 * svo_core::conservative_eps(r) as f64;
    let far: Vec<_> = got
        .difference(&want)
        .filter(|c| !near(mesh, origin, size, r, **c, eps))
        .collect();
    if !far.is_empty() {
        return Err(format!(
            "{} extra voxels farther than {eps} voxels from a triangle: {far:?}",
            far.len()
        ));
    }
    Ok(())
}

/// A thin triangle proptest once found with 3 extra voxels of 30 (all within rounding).
#[test]
fn conservative_sliver_regression() {
    let mesh = Mesh::new(
        vec![
            [-0.9403104, 0.0, 0.39616683],
            [0.0, 0.29850972, 0.5054889],
            [-0.5800542, 0.18852712, 0.4450384],
        ],
        vec![[0, 1, 2]],
        None,
    )
    .expect("valid");
    check_conservative(&mesh, 18).unwrap();
}

fn triangles() -> impl Strategy<Value = Mesh> {
    let p = prop::array::uniform3(-1.0f32..1.0);
    prop::collection::vec(prop::array::uniform3(p), 1..12).prop_map(|tris| {
        let positions: Vec<[f32; 3]> = tris.iter().flatten().copied().collect();
        let triangles = (0..tris.len() as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
        Mesh::new(positions, triangles, None).expect("valid")
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn conservative_contains_every_reference_voxel(mesh in triangles(), r in 1u32..48) {
        if let Err(e) = check_conservative(&mesh, r) {
            prop_assert!(false, "{}", e);
        }
    }

    #[test]
    fn thin_is_a_subset_of_conservative(mesh in triangles(), r in 1u32..48) {
        let (thin, _, _) = gpu(&mesh, r, Mode::Thin);
        let (cons, _, _) = gpu(&mesh, r, Mode::Conservative);
        prop_assert!(thin.is_subset(&cons));
    }
}

#[test]
fn bad_meshes_are_refused_with_a_reason() {
    let nan = Mesh {
        positions: vec![[0.0, f32::NAN, 0.0], [1.0; 3], [0.0; 3]],
        triangles: vec![[0, 1, 2]],
        colors: None,
    };
    let err = voxelizer()
        .voxelize(&nan, &VoxelizeOptions::new(8, Mode::Thin), &mut |_, _| {})
        .unwrap_err();
    assert!(err.to_string().contains("not finite"), "{err}");
    let oob = Mesh {
        positions: vec![[0.0; 3]; 3],
        triangles: vec![[0, 1, 3]],
        colors: None,
    };
    assert!(matches!(oob.validate(), Err(svo_core::SvoError::InvalidMesh(_))));
    let ok = Mesh::new(vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]], None).unwrap();
    let err = voxelizer()
        .voxelize(&ok, &VoxelizeOptions::new(0, Mode::Thin), &mut |_, _| {})
        .unwrap_err();
    assert!(matches!(err, svo_core::SvoError::InvalidArgument(_)), "{err}");
}
