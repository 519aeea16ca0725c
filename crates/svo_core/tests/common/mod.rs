//! What the integration tests share.

use svo_core::Mesh;

/// A closed octahedron of radius `r` around `c`, with a colour per vertex (+x, -x, +y, -y, +z,
/// -z).
pub fn octahedron(c: [f32; 3], r: f32, colors: [[u8; 4]; 6]) -> Mesh {
    let v: Vec<[f32; 3]> = [
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0],
    ]
    .iter()
    .map(|p: &[f32; 3]| std::array::from_fn(|a| c[a] + r * p[a]))
    .collect();
    let t = vec![
        [0, 2, 4],
        [2, 1, 4],
        [1, 3, 4],
        [3, 0, 4],
        [2, 0, 5],
        [1, 2, 5],
        [3, 1, 5],
        [0, 3, 5],
    ];
    Mesh::new(v, t, Some(colors.to_vec())).unwrap()
}
