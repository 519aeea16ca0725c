//! The specular lobe's directional albedo, for the one cone that stands for the whole lobe: the
//! cosine-weighted integral over the hemisphere of the GGX lobe `render_shade.wgsl`'s `ggx` uses
//! (height-correlated Smith visibility, Schlick's Fresnel), split as `f0 * a + b` (Karis's split
//! sum) and tabulated by the view angle's cosine and the roughness. Schlick's Fresnel at the view
//! angle alone, which the cone was weighted by before, holds only for a mirror: at grazing angles
//! it reflects nearly everything whatever the roughness, where a rough lobe's visibility and
//! spread leave a few percent.

use std::sync::OnceLock;

/// Rows (roughness) and columns (cos of the view angle) of the table, sampled at cell centres.
pub const SPECULAR_TABLE: u32 = 32;
/// GGX half vectors per entry, on a Hammersley set.
const SAMPLES: u32 = 2048;

/// `(a, b)` per entry, row `r` at roughness `(r + 0.5) / SPECULAR_TABLE`, column `c` at
/// cos(view) `(c + 0.5) / SPECULAR_TABLE`, integrated once per process in double precision.
pub fn specular_albedo_table() -> &'static [[f32; 2]] {
    static TABLE: OnceLock<Vec<[f32; 2]>> = OnceLock::new();
    TABLE.get_or_init(|| {
        let n = SPECULAR_TABLE;
        let at = |i: u32| (i as f64 + 0.5) / n as f64;
        (0..n)
            .flat_map(|r| (0..n).map(move |c| (r, c)))
            .map(|(r, c)| specular_albedo(at(c), at(r)).map(|v| v as f32))
            .collect()
    })
}

/// `(a, b)` of the lobe of `roughness` (alpha = roughness^2, as the shader's) seen at cos(view)
/// `nv`: the lobe's albedo is `f0 * a + b`. The half vectors are drawn from D(h) (h.n), so each
/// sample weighs F G_vis 4 (v.h) (n.l) / (n.h).
pub fn specular_albedo(nv: f64, roughness: f64) -> [f64; 2] {
    let a2 = (roughness * roughness).powi(2).max(1e-6);
    let v = [(1.0 - nv * nv).max(0.0).sqrt(), 0.0, nv];
    let (mut a, mut b) = (0.0, 0.0);
    for i in 0..SAMPLES {
        let u1 = (i as f64 + 0.5) / SAMPLES as f64;
        let u2 = (i.reverse_bits() as f64) / 2f64.powi(32);
        let cos_h = ((1.0 - u1) / (1.0 + (a2 - 1.0) * u1)).sqrt();
        let sin_h = (1.0 - cos_h * cos_h).max(0.0).sqrt();
        let phi = std::f64::consts::TAU * u2;
        let h = [sin_h * phi.cos(), sin_h * phi.sin(), cos_h];
        let vh = v[0] * h[0] + v[1] * h[1] + v[2] * h[2];
        let nl = 2.0 * vh * h[2] - v[2];
        if nl <= 0.0 || vh <= 0.0 {
            continue;
        }
        // The shader's visibility: 0.5 / (n.l sqrt(n.v^2 (1 - a2) + a2) + n.v sqrt(n.l^2 (1 - a2) + a2)).
        let gv = nl * (nv * nv * (1.0 - a2) + a2).sqrt();
        let gl = nv * (nl * nl * (1.0 - a2) + a2).sqrt();
        let vis = 0.5 / (gv + gl).max(1e-12);
        let weight = vis * 4.0 * vh * nl / cos_h;
        let fc = (1.0 - vh).powi(5);
        a += (1.0 - fc) * weight;
        b += fc * weight;
    }
    [a / SAMPLES as f64, b / SAMPLES as f64]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Schlick's Fresnel at cos(view) nv.
    fn schlick(f0: f64, nv: f64) -> f64 {
        f0 + (1.0 - f0) * (1.0 - nv).powi(5)
    }

    #[test]
    fn a_smooth_lobe_reflects_schlicks_fresnel_and_a_rough_one_less() {
        for nv in [0.2, 0.5, 0.9] {
            for f0 in [0.04, 0.9] {
                let [a, b] = specular_albedo(nv, 0.02);
                assert!(
                    ((f0 * a + b) / schlick(f0, nv) - 1.0).abs() < 0.01,
                    "nv {nv} f0 {f0}: {a} {b}"
                );
            }
            // Rougher lobes lose more to visibility, most at grazing angles.
            let albedo = |r: f64| {
                let [a, b] = specular_albedo(nv, r);
                a + b
            };
            assert!(albedo(0.3) < albedo(0.02) && albedo(1.0) < albedo(0.3));
            assert!(albedo(0.02) <= 1.0 + 1e-3);
        }
        // A rough dielectric at a grazing angle: a few percent, where Schlick says about 0.34.
        let [a, b] = specular_albedo(0.2, 1.0);
        assert!(0.04 * a + b < 0.1 && schlick(0.04, 0.2) > 0.3);
    }

    #[test]
    fn the_table_holds_the_integral_at_its_cell_centres() {
        let t = specular_albedo_table();
        let n = SPECULAR_TABLE as usize;
        assert_eq!(t.len(), n * n);
        let (r, c) = (20, 5);
        let want = specular_albedo((c as f64 + 0.5) / n as f64, (r as f64 + 0.5) / n as f64);
        assert_eq!(t[r * n + c], want.map(|v| v as f32));
    }
}
