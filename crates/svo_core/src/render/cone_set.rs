//! The diffuse cones' layout over the hemisphere: one cone along the normal and the rest on rings
//! around it, each weighted by its share of the cosine-weighted hemisphere, so that their weighted
//! mean radiance estimates the irradiance / pi.

use super::{Environment, RenderOptions};
use crate::octree::Octree;
use std::f64::consts::{FRAC_PI_2, PI};

/// The most diffuse cones a layout holds (`Cones.diffuse` in `shaders/common/cones.wgsl`).
pub const MAX_DIFFUSE_CONES: usize = 32;

/// What share of the hemisphere's solid angle `count` cones of the default aperture cover
/// together: 6 cones of 30 degrees, the paper's practice, cover this much (80%).
fn coverage() -> f64 {
    6.0 * (1.0 - 30f64.to_radians().cos())
}

/// The default half-angle, degrees, of `count` diffuse cones: together they cover as much of the
/// hemisphere as 6 cones of 30 degrees do (16 cones: 18 degrees).
pub fn default_aperture(count: u32) -> f32 {
    (1.0 - coverage() / count.max(1) as f64)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
        .min(80.0) as f32
}

/// The most a cone's axis leans from the normal, degrees: a surface's radiance lobe is zero for
/// directions leaving it at 72.5 degrees and more (`LOBE_ZERO` 0.3 in
/// `shaders/common/radiance_values.wgsl`), so such a cone never meets the surface it leaves.
const MAX_TILT: f64 = 72.0;

/// Interleaved layouts: neighbouring cone samples (2x2 pixels of the diffuse grid, or leaves)
/// trace different turns of the layout, and the upsampling filter averages them, so a small
/// bright source between one layout's cones is still seen by another's.
pub const LAYOUTS: usize = 4;

/// Layout `variant`'s turn of every ring, as a fraction of its cones' spacing, and its rings'
/// shift in elevation, as a fraction of their width (at most two apertures, as a few narrow cones
/// may leave one wide ring): stratified in both (a rook pattern).
const VARIANTS: [(f64, f64); LAYOUTS] = [(0.0, -0.375), (0.5, -0.125), (0.25, 0.125), (0.75, 0.375)];

/// `count` cones of half-angle `aperture` (degrees) as (x, y, z, weight) in the normal's frame
/// (z along the normal); the weights sum to 1. The centre cone covers the cap up to the aperture;
/// the band from there to the horizon is split into rings about two apertures wide (two from 8
/// cones on), each at its middle angle (at most `MAX_TILT`, 72 degrees), holding cones in proportion to
/// its circumference (at least 3; alternate rings turned half a step) and weighted by its share
/// sin^2(outer) - sin^2(inner) of the cosine-weighted hemisphere. `variant` (below
/// [`LAYOUTS`]) turns the rings and shifts the boundaries between them (the horizon stays), so
/// that the variants together sample the directions that fall between one layout's cones.
/// 6 cones of 30 degrees, unshifted: the centre (weight 1/4) and a ring of 5 at 60 degrees.
pub fn diffuse_cones(count: u32, aperture: f32, variant: usize) -> Vec<[f32; 4]> {
    let (turn, shift) = VARIANTS[variant % LAYOUTS];
    ring_layout(count, aperture, turn, shift)
}

fn ring_layout(count: u32, aperture: f32, turn: f64, shift: f64) -> Vec<[f32; 4]> {
    let count = count.clamp(1, MAX_DIFFUSE_CONES as u32) as usize;
    if count == 1 {
        return vec![[0.0, 0.0, 1.0, 1.0]];
    }
    let cap = (aperture as f64).to_radians().clamp(1e-3, FRAC_PI_2 - 1e-3);
    let ring_cones = count - 1;
    // At least 3 cones a ring, so that each ring is symmetric about the normal, and two rings
    // from 8 cones on (one ring of 7 or more narrow cones leaves wide gaps in elevation: 8 and 10
    // cones scored worse than 6 against Mitsuba before).
    let least = if ring_cones >= 7 { 2 } else { 1 };
    let rings = (((FRAC_PI_2 - cap) / (2.0 * cap)).round() as usize)
        .max(least)
        .clamp(1, (ring_cones / 3).max(1));
    let width = (FRAC_PI_2 - cap) / rings as f64;
    let shift = shift * width.min(2.0 * cap);
    // Boundary r between the centre (r = 0) or ring r - 1 and ring r; the horizon stays put.
    let boundary = |r: usize| {
        if r == rings {
            FRAC_PI_2
        } else {
            cap + width * r as f64 + shift
        }
    };
    let middle = |r: usize| 0.5 * (boundary(r) + boundary(r + 1));
    let per_ring = apportion(ring_cones, &(0..rings).map(|r| middle(r).sin()).collect::<Vec<_>>());
    let mut cones = vec![[0.0, 0.0, 1.0, boundary(0).sin().powi(2) as f32]];
    for (r, &m) in per_ring.iter().enumerate() {
        let weight = (boundary(r + 1).sin().powi(2) - boundary(r).sin().powi(2)) / m as f64;
        let theta = middle(r).min(MAX_TILT.to_radians());
        for k in 0..m {
            let phi = 2.0 * PI * (k as f64 + turn + if r % 2 == 0 { 0.5 } else { 0.0 }) / m as f64;
            let d = [theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()];
            cones.push([d[0] as f32, d[1] as f32, d[2] as f32, weight as f32]);
        }
    }
    cones
}

/// `total` split in proportion to `shares` (largest remainders), at least 1 each.
fn apportion(total: usize, shares: &[f64]) -> Vec<usize> {
    let sum: f64 = shares.iter().sum();
    let spare = total - shares.len();
    let exact: Vec<f64> = shares.iter().map(|s| s / sum * spare as f64).collect();
    let mut counts: Vec<usize> = exact.iter().map(|e| 1 + e.floor() as usize).collect();
    let mut order: Vec<usize> = (0..shares.len()).collect();
    order.sort_by(|&a, &b| (exact[b] - exact[b].floor()).total_cmp(&(exact[a] - exact[a].floor())));
    for &i in order.iter().take(total - counts.iter().sum::<usize>()) {
        counts[i] += 1;
    }
    counts
}

// The cone settings on the GPU and the pipeline constants of the stages that trace cones.

/// Mirrors `Cones` in `shaders/common/cones.wgsl` (its `diffuse` array: LAYOUTS x
/// MAX_DIFFUSE_CONES, both repeated there as WGSL constants).
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct GpuCones {
    origin: [f32; 3],
    voxel: f32,
    _pad0: u32,
    diffuse_tan: f32,
    step: f32,
    max_distance: f32,
    offset: f32,
    ao_distance: f32,
    resolution: f32,
    lod_bias: f32,
    sky: [f32; 3],
    sky_turn: f32,
    diffuse: [[f32; 4]; MAX_DIFFUSE_CONES * LAYOUTS],
}

// 64 bytes of settings, then the WGSL `array<vec4<f32>, 128>`.
const _: () = assert!(std::mem::size_of::<GpuCones>() == 64 + 16 * 128 && LAYOUTS * MAX_DIFFUSE_CONES == 128);

impl GpuCones {
    /// Distances in finest voxels; the diffuse cones' layout from [`diffuse_cones`]; the sky what
    /// cones gather where they leave the octree's cube.
    pub(crate) fn new(octree: &Octree, opts: &RenderOptions, sky: &Environment) -> GpuCones {
        let size = octree.grid.size;
        let h = size / octree.resolution() as f32;
        let aperture = opts
            .diffuse_aperture
            .unwrap_or_else(|| default_aperture(opts.diffuse_cones));
        let mut diffuse = [[0.0; 4]; MAX_DIFFUSE_CONES * LAYOUTS];
        for (variant, slots) in diffuse.chunks_mut(MAX_DIFFUSE_CONES).enumerate() {
            for (slot, cone) in slots
                .iter_mut()
                .zip(diffuse_cones(opts.diffuse_cones, aperture, variant))
            {
                *slot = cone;
            }
        }
        GpuCones {
            origin: octree.grid.origin,
            voxel: h,
            _pad0: 0,
            diffuse_tan: aperture.to_radians().tan(),
            step: opts.step,
            max_distance: opts.max_distance.unwrap_or(size * 3f32.sqrt()) / h,
            offset: opts.offset,
            ao_distance: opts.ao_distance.unwrap_or(size * 0.25) / h,
            resolution: octree.resolution() as f32,
            lod_bias: opts.lod_bias,
            sky: sky.radiance,
            // A sky turned r degrees about +y (right-handed) shows at azimuth phi what its map
            // holds at phi + r.
            sky_turn: sky.map.as_ref().map_or(0.0, |m| m.rotation) / 360.0,
            diffuse,
        }
    }
}

#[cfg(test)]
pub(super) fn mirrors() -> Vec<crate::shaders::Mirror> {
    use crate::shaders::{mirror, RENDER_SHADE};
    vec![mirror!(GpuCones => "Cones" in RENDER_SHADE;
        origin, voxel, diffuse_tan, step, max_distance, offset, ao_distance, resolution, lod_bias, sky, sky_turn, diffuse)]
}

/// The pipeline constants of a stage that traces cones through `octree` as `opts` say: the node
/// pages, the pools' filter and the diffuse cone count (`DIFFUSE_CONES` of `common/cones.wgsl`: a
/// constant loop bound lavapipe can unroll).
pub(crate) fn cone_constants(octree: &Octree, opts: &RenderOptions) -> [(&'static str, f64); 3] {
    let ([pages], [code]) = (octree.node_constants(), opts.filter.fetch_constants());
    [pages, code, ("DIFFUSE_CONES", opts.diffuse_cones as f64)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn six_cones_of_30_degrees_are_the_centre_and_a_ring_at_60() {
        let c = ring_layout(6, 30.0, 0.0, 0.0);
        assert_eq!(c.len(), 6);
        assert!((c[0][3] - 0.25).abs() < 1e-6 && c[0][2] == 1.0);
        for d in &c[1..] {
            assert!((d[2] - 0.5).abs() < 1e-6, "{d:?}");
            assert!((d[3] - 0.15).abs() < 1e-6, "{d:?}");
        }
        assert!((default_aperture(6) - 30.0).abs() < 1e-4);
    }

    #[test]
    fn sixteen_cones_fill_two_rings() {
        let c = ring_layout(16, 20.0, 0.0, 0.0);
        // The outer ring's middle, 72.5 degrees, leans MAX_TILT at most.
        let rings: Vec<usize> = [37.5f32, 72.0]
            .iter()
            .map(|t| c.iter().filter(|d| (d[2] - t.to_radians().cos()).abs() < 1e-4).count())
            .collect();
        assert_eq!(rings, vec![6, 9]);
    }

    #[test]
    fn the_default_twelve_cones_keep_two_rings_in_every_variant() {
        for v in 0..LAYOUTS {
            let c = diffuse_cones(12, default_aperture(12), v);
            assert!(c[0][3] > 0.01 && c[0][2] == 1.0, "variant {v}: centre {:?}", c[0]);
            let mut tilts: Vec<i32> = c[1..].iter().map(|d| d[2].acos().to_degrees().round() as i32).collect();
            tilts.dedup();
            assert_eq!(tilts.len(), 2, "variant {v}: {tilts:?}");
            assert!(
                tilts.iter().all(|&t| t > 20 && t <= MAX_TILT as i32),
                "variant {v}: {tilts:?}"
            );
        }
    }

    /// The largest angle, degrees, from a direction of the hemisphere (up to 85 degrees from the
    /// normal) to the nearest of `cones`' axes.
    fn widest_gap(cones: &[[f32; 4]]) -> f64 {
        let mut widest = 0.0f64;
        for i in 0..=85 {
            for j in 0..360 {
                let (t, p) = ((i as f64).to_radians(), (j as f64).to_radians());
                let v = [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()];
                let nearest = cones
                    .iter()
                    .map(|c| {
                        (v[0] * c[0] as f64 + v[1] * c[1] as f64 + v[2] * c[2] as f64)
                            .min(1.0)
                            .acos()
                    })
                    .fold(f64::MAX, f64::min);
                widest = widest.max(nearest.to_degrees());
            }
        }
        widest
    }

    #[test]
    fn interleaved_layouts_fill_each_others_gaps() {
        for (count, aperture) in [(6, 30.0), (16, 18.0)] {
            let one = widest_gap(&diffuse_cones(count, aperture, 0));
            let all: Vec<_> = (0..LAYOUTS).flat_map(|v| diffuse_cones(count, aperture, v)).collect();
            let together = widest_gap(&all);
            assert!(together < 0.8 * one, "{count} cones: {together} vs {one} degrees");
        }
    }

    proptest! {
        /// Any count, aperture and variant: that many unit directions in the hemisphere and
        /// positive weights summing to 1; from 4 cones on, a weighted mean direction along the
        /// normal; from 6 cones of at most 35 degrees, a cosine-weighted mean of cos(theta) within
        /// 20% of the exact 2/3 for each variant and within 12% over the variants together.
        #[test]
        fn layouts_estimate_the_cosine_weighted_hemisphere(count in 1u32..=32, aperture in 8f32..60.0) {
            let mut cos_all = 0.0f64;
            for variant in 0..LAYOUTS {
                let c = diffuse_cones(count, aperture, variant);
                prop_assert_eq!(c.len(), count as usize);
                let (mut sum, mut mean, mut cos) = (0.0f64, [0.0f64; 3], 0.0f64);
                for d in &c {
                    let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                    prop_assert!((len - 1.0).abs() < 1e-5 && d[2] > 0.0 && d[3] > 0.0, "{:?}", d);
                    sum += d[3] as f64;
                    for i in 0..3 {
                        mean[i] += (d[i] * d[3]) as f64;
                    }
                    cos += (d[2] * d[3]) as f64;
                }
                prop_assert!((sum - 1.0).abs() < 1e-5);
                if count == 1 || count >= 4 {
                    prop_assert!(mean[0].abs() < 1e-5 && mean[1].abs() < 1e-5, "{:?}", mean);
                }
                if count >= 6 && aperture <= 35.0 {
                    prop_assert!((cos / (2.0 / 3.0) - 1.0).abs() < 0.2, "variant {}: {}", variant, cos);
                }
                cos_all += cos / LAYOUTS as f64;
            }
            if count >= 6 && aperture <= 35.0 {
                prop_assert!((cos_all / (2.0 / 3.0) - 1.0).abs() < 0.12, "{}", cos_all);
            }
        }
    }
}
