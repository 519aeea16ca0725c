//! What the examples share: a mesh from the command line or a unit cube.

use svo_core::{load_gltf, load_obj, Mesh};

/// The unit cube [0, 1]^3 as 12 triangles.
pub fn cube() -> Mesh {
    cube_at([0.0; 3], 1.0)
}

/// An axis-aligned cube of edge `size` with its lowest corner at `corner`.
pub fn cube_at(corner: [f32; 3], size: f32) -> Mesh {
    let p: Vec<[f32; 3]> = (0..8)
        .map(|i| [0, 1, 2].map(|a| corner[a] + size * ((i >> a) & 1) as f32))
        .collect();
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let tris = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    Mesh::new(p, tris, None).expect("valid cube")
}

/// The glTF / GLB / OBJ file `path` names, or the unit cube.
#[allow(dead_code)] // not every example takes a mesh
pub fn mesh_or_cube(path: Option<&String>) -> svo_core::Result<Mesh> {
    match path {
        Some(p) if p.ends_with(".glb") || p.ends_with(".gltf") => load_gltf(p),
        Some(p) if p.ends_with(".obj") => load_obj(p),
        _ => Ok(cube()),
    }
}
