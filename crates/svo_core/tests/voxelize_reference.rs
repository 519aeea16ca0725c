//! GPU voxelization against the exact double-precision CPU reference (`svo_core::reference`), on
//! random triangles.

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

/// Every voxel of an R^3 grid at (origin, size) whose closed box, grown by `grow` voxels, meets a
/// triangle of `mesh` (the crate's double-precision reference).
fn reference(mesh: &Mesh, origin: [f32; 3], size: f32, r: u32, grow: f64) -> BTreeSet<[u32; 3]> {
    let tris = svo_core::reference::to_voxel_space(&mesh.positions, &mesh.triangles, origin, size, r);
    svo_core::reference::conservative_voxels(&tris, r, grow)
        .into_iter()
        .collect()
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
    let want = reference(mesh, origin, size, r, 0.0);
    let missed: Vec<_> = want.difference(&got).collect();
    if !missed.is_empty() {
        return Err(format!("missed {missed:?}"));
    }
    let eps = 2.0 * svo_core::conservative_eps(r) as f64;
    let near = reference(mesh, origin, size, r, eps);
    let far: Vec<_> = got.difference(&near).collect();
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
        ..Mesh::default()
    };
    let err = voxelizer()
        .voxelize(&nan, &VoxelizeOptions::new(8, Mode::Thin), &mut |_, _| {})
        .unwrap_err();
    assert!(err.to_string().contains("not finite"), "{err}");
    let oob = Mesh {
        positions: vec![[0.0; 3]; 3],
        triangles: vec![[0, 1, 3]],
        ..Mesh::default()
    };
    assert!(matches!(oob.validate(), Err(svo_core::SvoError::InvalidMesh(_))));
    // Normals: one per vertex, finite.
    let mut normals = Mesh::new(vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]], None).unwrap();
    normals.normals = Some(vec![[0.0, 0.0, 1.0]; 2]);
    assert!(matches!(normals.validate(), Err(svo_core::SvoError::InvalidMesh(m)) if m.contains("2 normals for 3")));
    normals.normals = Some(vec![[0.0, 0.0, f32::INFINITY]; 3]);
    assert!(matches!(normals.validate(), Err(svo_core::SvoError::InvalidMesh(m)) if m.contains("not finite")));
    let ok = Mesh::new(vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]], None).unwrap();
    let err = voxelizer()
        .voxelize(&ok, &VoxelizeOptions::new(0, Mode::Thin), &mut |_, _| {})
        .unwrap_err();
    assert!(matches!(err, svo_core::SvoError::InvalidArgument(_)), "{err}");
}
