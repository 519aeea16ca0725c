//! The voxel grid: a cube of edge `size` at `origin` split into `resolution`^3 voxels.

use crate::error::{Result, SvoError};
use crate::mesh::Mesh;

/// Voxel (i, j, k) is the closed box origin + h * [i, i+1] x [j, j+1] x [k, k+1], h = size / resolution.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Grid {
    pub origin: [f32; 3],
    pub size: f32,
    pub resolution: u32,
}

/// Largest resolution the 16-bit packed fragment coordinates hold.
pub const MAX_RESOLUTION: u32 = 65535;

impl Grid {
    pub fn voxel_size(&self) -> f32 {
        self.size / self.resolution as f32
    }

    /// Octree depth L with 2^L >= resolution (at least 1).
    pub fn levels(&self) -> u32 {
        (32 - (self.resolution.max(2) - 1).leading_zeros()).max(1)
    }

    /// The grid for `mesh`: the given cube, or the bounding cube with 1.5 voxels of margin.
    pub fn resolve(
        mesh: &Mesh,
        resolution: u32,
        origin: Option<[f32; 3]>,
        size: Option<f32>,
        max_resolution: u32,
    ) -> Result<Grid> {
        if resolution == 0 || resolution > max_resolution {
            return Err(SvoError::InvalidArgument(format!(
                "resolution must be between 1 and {max_resolution} on this device, not {resolution}"
            )));
        }
        let (lo, hi) = mesh.bounds();
        let r = resolution as f64;
        let size = match size {
            Some(s) if s.is_finite() && s > 0.0 => s,
            Some(s) => {
                return Err(SvoError::InvalidArgument(format!(
                    "size must be a positive finite number, not {s}"
                )))
            }
            None => {
                let extent = (0..3).map(|a| (hi[a] - lo[a]) as f64).fold(0.0, f64::max);
                if extent <= 0.0 {
                    return Err(SvoError::InvalidMesh(
                        "the mesh has zero extent (all vertices coincide): pass origin and size for its grid".into(),
                    ));
                }
                // 1.5 empty voxels on each side (fewer on tiny grids): the outermost layer stays empty.
                let margin = (r / 4.0).min(1.5);
                (extent * r / (r - 2.0 * margin)) as f32
            }
        };
        let origin = match origin {
            Some(o) if o.iter().all(|c| c.is_finite()) => o,
            Some(o) => return Err(SvoError::InvalidArgument(format!("origin must be finite, not {o:?}"))),
            None => std::array::from_fn(|a| ((lo[a] as f64 + hi[a] as f64) * 0.5 - size as f64 * 0.5) as f32),
        };
        if !(resolution as f32 / size).is_finite() {
            return Err(SvoError::InvalidArgument(format!(
                "a grid of size {size} is too small for float32 voxel coordinates at resolution \
                 {resolution}: scale the mesh up or pass a larger size"
            )));
        }
        Ok(Grid {
            origin,
            size,
            resolution,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_cover_the_resolution() {
        for (r, l) in [
            (1, 1),
            (2, 1),
            (3, 2),
            (4, 2),
            (5, 3),
            (512, 9),
            (513, 10),
            (2048, 11),
            (4096, 12),
        ] {
            let g = Grid {
                origin: [0.0; 3],
                size: 1.0,
                resolution: r,
            };
            assert_eq!(g.levels(), l, "resolution {r}");
            assert!(1u64 << g.levels() >= r as u64);
        }
    }

    #[test]
    fn default_grid_has_a_margin() {
        let mesh = Mesh::new(vec![[0.0; 3], [2.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]], None).unwrap();
        let g = Grid::resolve(&mesh, 64, None, None, 4096).unwrap();
        let h = g.voxel_size();
        assert!((g.origin[0] + h * 1.5).abs() < h * 1e-3, "{g:?}");
        assert!((g.origin[0] + g.size - 2.0 - 1.5 * h).abs() < h * 1e-3);
        assert!(Grid::resolve(&mesh, 0, None, None, 4096).is_err());
        assert!(Grid::resolve(&mesh, 5000, None, None, 4096).is_err());
        assert!(Grid::resolve(&mesh, 8, None, Some(-1.0), 4096).is_err());
    }
}
