//! Deterministic output order.

use super::Voxels;

/// Orders voxels by (x, y, z) so that results are deterministic: an LSD radix sort of the
/// indices by their keys, 16 bits a pass, linear in the voxel count.
pub fn sort(v: Voxels) -> Voxels {
    let top = v.coords.iter().flatten().copied().max().unwrap_or(0);
    let bits = 32 - top.leading_zeros();
    let keys: Vec<u64> = v
        .coords
        .iter()
        .map(|c| ((c[0] as u64) << (2 * bits)) | ((c[1] as u64) << bits) | c[2] as u64)
        .collect();
    let mut order: Vec<u32> = (0..keys.len() as u32).collect();
    let mut next = vec![0u32; keys.len()];
    let passes = (3 * bits).div_ceil(16).max(1);
    for shift in (0..passes).map(|p| p * 16) {
        let digit = |i: u32| ((keys[i as usize] >> shift) & 0xffff) as usize;
        let mut start = vec![0usize; 1 << 16];
        for &i in &order {
            start[digit(i)] += 1;
        }
        let mut sum = 0;
        for s in start.iter_mut() {
            let n = *s;
            *s = sum;
            sum += n;
        }
        for &i in &order {
            let d = digit(i);
            next[start[d]] = i;
            start[d] += 1;
        }
        std::mem::swap(&mut order, &mut next);
    }
    let pick = |i: &u32| *i as usize;
    Voxels {
        coords: order.iter().map(|i| v.coords[pick(i)]).collect(),
        colors: order.iter().map(|i| v.colors[pick(i)]).collect(),
        normals: order.iter().map(|i| v.normals[pick(i)]).collect(),
        coverage: order.iter().map(|i| v.coverage[pick(i)]).collect(),
        ..Voxels::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::voxelize::Voxels;

    #[test]
    fn sort_orders_by_x_then_y_then_z() {
        let coords = vec![
            [3, 0, 0],
            [0, 65535, 2],
            [0, 65535, 1],
            [1, 0, 0],
            [0, 0, 70000 & 0xffff],
        ];
        let v = Voxels {
            colors: (0..5u8).map(|i| [i; 4]).collect(),
            normals: vec![[0.0; 3]; 5],
            coverage: (0..5).map(|i| i as f32).collect(),
            coords,
            ..Voxels::default()
        };
        let s = sort(v);
        assert_eq!(
            s.coords,
            vec![[0, 0, 4464], [0, 65535, 1], [0, 65535, 2], [1, 0, 0], [3, 0, 0]]
        );
        assert_eq!(s.coverage, vec![4.0, 2.0, 1.0, 3.0, 0.0]);
        assert_eq!(s.colors[0], [4; 4]);
    }
}
