//! The exact CPU reference of conservative voxelization, in double precision, for tests and
//! benchmarks (never used by the engine; Python's `svo.reference` calls it): every voxel whose
//! closed box, grown by `grow` voxels on every side, meets a triangle, found with the
//! separating-axis test (Akenine-Möller) on the candidate voxels near each triangle's plane.

/// A triangle's corners in voxel units (voxel (i, j, k) is the box [i, i+1] x [j, j+1] x [k, k+1]).
pub type Triangle = [[f64; 3]; 3];

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The triangles of a mesh (`positions`, `triangles`) in voxel units of the grid at `origin` of
/// edge `size` with `resolution` voxels a side.
pub fn to_voxel_space(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    origin: [f32; 3],
    size: f32,
    resolution: u32,
) -> Vec<Triangle> {
    let scale = resolution as f64 / size as f64;
    triangles
        .iter()
        .map(|t| {
            t.map(|i| {
                let p = positions[i as usize];
                std::array::from_fn(|a| (p[a] as f64 - origin[a] as f64) * scale)
            })
        })
        .collect()
}

/// Whether triangle `t` (corners relative to a box's centre) meets the closed box of half-size
/// `half`. Zero axes (degenerate triangles) never separate, which keeps the test exact for
/// segments and points.
pub fn overlaps(t: Triangle, half: f64) -> bool {
    let boxes_meet = (0..3).all(|a| {
        let lo = t[0][a].min(t[1][a]).min(t[2][a]);
        let hi = t[0][a].max(t[1][a]).max(t[2][a]);
        lo <= half && hi >= -half
    });
    if !boxes_meet {
        return false;
    }
    let e = [sub(t[1], t[0]), sub(t[2], t[1]), sub(t[0], t[2])];
    let mut axes = vec![cross(e[0], e[1])];
    for f in e {
        axes.extend([[0.0, -f[2], f[1]], [f[2], 0.0, -f[0]], [-f[1], f[0], 0.0]]);
    }
    axes.iter().all(|ax| {
        let p = t.map(|v| dot(*ax, v));
        let r = half * (ax[0].abs() + ax[1].abs() + ax[2].abs());
        p[0].min(p[1]).min(p[2]) <= r && p[0].max(p[1]).max(p[2]) >= -r
    })
}

/// First and last voxel index whose closed unit interval, grown by `grow`, meets [lo, hi],
/// clipped to the grid (first > last: none).
fn span(lo: f64, hi: f64, resolution: u32, grow: f64) -> (i64, i64) {
    let first = ((lo - grow).ceil() - 1.0).max(0.0);
    let last = (hi + grow).floor().min(resolution as f64 - 1.0);
    (first as i64, last as i64)
}

/// Sorted unique coordinates of every voxel of a `resolution`^3 grid whose box, grown by `grow`
/// voxels, meets a triangle of `tris` (voxel units; `grow` 0: the exact answer).
///
/// Candidates: for each triangle, the columns of its bounding box along its dominant axis, and in
/// each column only the voxels the triangle's plane can reach over that column (widened by a bound
/// of the depth error of a rounded normal, large only for slivers).
pub fn conservative_voxels(tris: &[Triangle], resolution: u32, grow: f64) -> Vec<[u32; 3]> {
    const PERM: [[usize; 3]; 3] = [[1, 2, 0], [2, 0, 1], [0, 1, 2]];
    let mut out = Vec::new();
    for t in tris {
        let n = cross(sub(t[1], t[0]), sub(t[2], t[0]));
        // No normal (or not a number): a segment or a point.
        let largest_n = n[0].abs().max(n[1].abs()).max(n[2].abs());
        let degenerate = largest_n.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater);
        let lo: [f64; 3] = std::array::from_fn(|a| t[0][a].min(t[1][a]).min(t[2][a]));
        let hi: [f64; 3] = std::array::from_fn(|a| t[0][a].max(t[1][a]).max(t[2][a]));
        let argmax = |v: [f64; 3]| (0..3).fold(0, |m, a| if v[a] > v[m] { a } else { m });
        let axis = match degenerate {
            true => (0..3).fold(0, |m, a| if hi[a] - lo[a] < hi[m] - lo[m] { a } else { m }),
            false => argmax(n.map(f64::abs)),
        };
        let [u, v, w] = PERM[axis];
        let emax2 = [sub(t[1], t[0]), sub(t[2], t[1]), sub(t[0], t[2])]
            .iter()
            .map(|e| dot(*e, *e))
            .fold(0.0, f64::max);
        let largest = t.iter().flatten().map(|c| c.abs()).fold(0.0, f64::max);
        let ulp = 8.0 * f64::EPSILON * (largest + 1.0);
        let depth_err = 6.0 * emax2 * ulp / dot(n, n).sqrt();
        let (u0, u1) = span(lo[u], hi[u], resolution, grow);
        let (v0, v1) = span(lo[v], hi[v], resolution, grow);
        for cu in u0..=u1 {
            for cv in v0..=v1 {
                let (a, b) = match degenerate {
                    true => (lo[w], hi[w]),
                    false => {
                        let p0 = t[0];
                        let wc = p0[w] - (n[u] * (cu as f64 + 0.5 - p0[u]) + n[v] * (cv as f64 + 0.5 - p0[v])) / n[w];
                        let halfw = (0.5 + grow) * (n[u].abs() + n[v].abs()) / n[w].abs() + depth_err;
                        (lo[w].max(wc - halfw), hi[w].min(wc + halfw))
                    }
                };
                let (k0, k1) = span(a, b, resolution, grow);
                for k in k0..=k1 {
                    let mut c = [0u32; 3];
                    (c[u], c[v], c[w]) = (cu as u32, cv as u32, k as u32);
                    let centre = c.map(|x| x as f64 + 0.5);
                    if overlaps(t.map(|p| sub(p, centre)), 0.5 + grow) {
                        out.push(c);
                    }
                }
            }
        }
    }
    out.sort_unstable();
    out.dedup();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The exact answer by brute force over the triangle's bounding box.
    fn brute(t: Triangle, r: u32, grow: f64) -> Vec<[u32; 3]> {
        let mut out = Vec::new();
        for i in 0..r {
            for j in 0..r {
                for k in 0..r {
                    let c = [i, j, k].map(|x| x as f64 + 0.5);
                    if overlaps(t.map(|p| sub(p, c)), 0.5 + grow) {
                        out.push([i, j, k]);
                    }
                }
            }
        }
        out
    }

    #[test]
    fn candidates_hold_every_voxel_the_box_test_finds() {
        let cases: [Triangle; 5] = [
            [[0.3, 0.2, 0.5], [5.7, 1.1, 2.5], [2.2, 6.4, 6.9]],
            // On voxel planes, axis-aligned: the closed boxes on both sides meet it.
            [[1.0, 1.0, 2.0], [6.0, 1.0, 2.0], [1.0, 6.0, 2.0]],
            // A sliver and a point.
            [[0.5, 0.5, 0.5], [7.5, 7.50001, 7.5], [4.0, 4.0, 4.0]],
            [[3.0, 3.0, 3.0], [3.0, 3.0, 3.0], [3.0, 3.0, 3.0]],
            // Partly outside the grid.
            [[-2.0, 1.5, 3.5], [9.0, 2.5, 4.0], [3.0, 9.5, 5.0]],
        ];
        for t in cases {
            for grow in [0.0, 1e-3] {
                assert_eq!(
                    conservative_voxels(&[t], 8, grow),
                    brute(t, 8, grow),
                    "{t:?} grow {grow}"
                );
            }
        }
    }
}
