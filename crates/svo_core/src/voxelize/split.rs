//! Splits triangles too large for one fragment list into four at their edge midpoints, repeatedly.
//! A voxel meets a triangle iff it meets one of its parts, so conservative output is unchanged.

use super::Grid;
use crate::mesh::Mesh;
use std::borrow::Cow;

/// Upper bound of the voxel fragments a triangle emits (pixels of its box x 3 in depth).
fn fragment_bound(p: [[f32; 3]; 3], inv_h: f32) -> f64 {
    let mut ext = [0f64; 3];
    for (a, e) in ext.iter_mut().enumerate() {
        let lo = p.iter().map(|v| v[a]).fold(f32::INFINITY, f32::min);
        let hi = p.iter().map(|v| v[a]).fold(f32::NEG_INFINITY, f32::max);
        *e = ((hi - lo) * inv_h) as f64;
    }
    ext.sort_by(|a, b| b.total_cmp(a));
    (ext[0] + 2.0) * (ext[1] + 2.0) * 4.0
}

/// The mesh with every triangle whose bound exceeds `limit` fragments subdivided.
pub fn split_large<'a>(mesh: &'a Mesh, grid: &Grid, limit: u64) -> Cow<'a, Mesh> {
    let inv_h = grid.resolution as f32 / grid.size;
    let corners = |t: &[u32; 3]| t.map(|i| mesh.positions[i as usize]);
    if mesh
        .triangles
        .iter()
        .all(|t| fragment_bound(corners(t), inv_h) <= limit as f64)
    {
        return Cow::Borrowed(mesh);
    }
    // What the voxelizer reads: positions, colours and the textures' UVs, cutoffs and indices.
    let mut out = Mesh {
        positions: mesh.positions.clone(),
        triangles: Vec::new(),
        colors: mesh.colors.clone(),
        uvs: [mesh.uvs[0].clone(), None],
        textures: mesh.textures.clone(),
        texture_of: mesh.texture_of.clone(),
        alpha_cutoff: mesh.alpha_cutoff.clone(),
        ..Mesh::default()
    };
    let mut stack: Vec<[u32; 3]> = mesh.triangles.clone();
    while let Some(t) = stack.pop() {
        let p = t.map(|i| out.positions[i as usize]);
        if fragment_bound(p, inv_h) <= limit as f64 {
            out.triangles.push(t);
            continue;
        }
        let mid = |a: usize, b: usize, out: &mut Mesh| -> u32 {
            let (pa, pb) = (out.positions[t[a] as usize], out.positions[t[b] as usize]);
            out.positions.push(std::array::from_fn(|k| 0.5 * (pa[k] + pb[k])));
            let (ia, ib) = (t[a] as usize, t[b] as usize);
            if let Some(c) = &mut out.colors {
                let (ca, cb) = (c[ia], c[ib]);
                c.push(std::array::from_fn(|k| (ca[k] as u16 + cb[k] as u16).div_ceil(2) as u8));
            }
            if let Some(uv) = &mut out.uvs[0] {
                let (ua, ub) = (uv[ia], uv[ib]);
                uv.push([0.5 * (ua[0] + ub[0]), 0.5 * (ua[1] + ub[1])]);
            }
            // A triangle's corners read one texture (they are one part's); the midpoint the same.
            if let Some(k) = &mut out.texture_of {
                k.push(k[ia]);
            }
            if let Some(c) = &mut out.alpha_cutoff {
                c.push(c[ia]);
            }
            out.positions.len() as u32 - 1
        };
        let m01 = mid(0, 1, &mut out);
        let m12 = mid(1, 2, &mut out);
        let m20 = mid(2, 0, &mut out);
        stack.extend([[t[0], m01, m20], [m01, t[1], m12], [m20, m12, t[2]], [m01, m12, m20]]);
    }
    Cow::Owned(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn large_triangles_split_until_they_fit() {
        let mesh = Mesh::new(vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]], None).unwrap();
        let grid = Grid {
            origin: [0.0; 3],
            size: 1.0,
            resolution: 1024,
        };
        assert!(matches!(split_large(&mesh, &grid, u64::MAX), Cow::Borrowed(_)));
        let split = split_large(&mesh, &grid, 100_000);
        assert!(split.triangles.len() >= 16);
        let inv_h = 1024.0;
        assert!(split
            .triangles
            .iter()
            .all(|t| fragment_bound(t.map(|i| split.positions[i as usize]), inv_h) <= 100_000.0));
        // Area is preserved.
        let area: f64 = split
            .triangles
            .iter()
            .map(|t| {
                let p = t.map(|i| glam::DVec3::from(split.positions[i as usize].map(|c| c as f64)));
                0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length()
            })
            .sum();
        assert!((area - 0.5).abs() < 1e-9, "{area}");
    }
}
