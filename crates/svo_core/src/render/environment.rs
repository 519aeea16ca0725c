//! The sky on the GPU (`common/cones.wgsl` samples it): its equirectangular map as an rgba16float
//! texture with a box-filtered mip chain, so that a cone reads the level as wide as its aperture
//! (a uniform sky is a 1x1 white map times its radiance).

use super::scene::{Environment, EnvironmentMap};
use crate::error::{Result, SvoError};
use crate::gpu::Context;

/// The sky's map and its sampler (repeating around, clamped at the poles).
#[derive(Clone)]
pub(crate) struct Sky {
    pub view: wgpu::TextureView,
    pub sampler: wgpu::Sampler,
}

/// One level of the mip chain: width, height, texels.
type Level = (u32, u32, Vec<[f32; 3]>);

/// The next level: each texel the mean of the (up to) 2x2 texels it covers, weighted by their
/// solid angle (a row's is as the sine of its polar angle), so that a coarse texel holds the
/// mean radiance of the directions it covers.
fn halved(&(w, h, ref t): &Level) -> Level {
    let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
    let at = |x: u32, y: u32| {
        let y = y.min(h - 1);
        let weight = (std::f64::consts::PI * (y as f64 + 0.5) / h as f64).sin();
        (t[(y * w + x.min(w - 1)) as usize], weight)
    };
    let texels = (0..nh)
        .flat_map(|y| (0..nw).map(move |x| (x, y)))
        .map(|(x, y)| {
            let (x0, y0) = (2 * x, 2 * y);
            let q = [at(x0, y0), at(x0 + 1, y0), at(x0, y0 + 1), at(x0 + 1, y0 + 1)];
            let total: f64 = q.iter().map(|v| v.1).sum();
            std::array::from_fn(|c| (q.iter().map(|v| v.0[c] as f64 * v.1).sum::<f64>() / total) as f32)
        })
        .collect();
    (nw, nh, texels)
}

/// The mip chain of `map` down to 1x1, from the largest level the device's 2D textures hold.
fn mip_chain(map: &EnvironmentMap, max_dim: u32) -> Vec<Level> {
    let mut levels = vec![(map.width, map.height, map.texels.clone())];
    while levels[0].0 > max_dim || levels[0].1 > max_dim {
        levels[0] = halved(&levels[0]);
    }
    while levels.last().is_some_and(|l| l.0 > 1 || l.1 > 1) {
        let next = halved(levels.last().expect("not empty"));
        levels.push(next);
    }
    levels
}

impl Sky {
    pub fn new(ctx: &Context, env: &Environment) -> Result<Sky> {
        let white = EnvironmentMap {
            width: 1,
            height: 1,
            texels: vec![[1.0; 3]],
            rotation: 0.0,
        };
        let levels = mip_chain(
            env.map.as_deref().unwrap_or(&white),
            ctx.limits.max_texture_dimension_2d,
        );
        let (w, h, _) = levels[0];
        let texture = ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("svo.render.sky"),
            size: wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
            mip_level_count: levels.len() as u32,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba16Float,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        for (mip, (lw, lh, texels)) in levels.iter().enumerate() {
            let halves: Vec<u16> = texels
                .iter()
                .flat_map(|t| [t[0], t[1], t[2], 1.0])
                .map(|v| half::f16::from_f32(v).to_bits())
                .collect();
            if halves.iter().any(|&v| half::f16::from_bits(v).is_infinite()) {
                return Err(SvoError::InvalidArgument(
                    "the environment map has texels brighter than 16-bit floats hold (65504): scale it down".into(),
                ));
            }
            ctx.queue.write_texture(
                wgpu::TexelCopyTextureInfo {
                    texture: &texture,
                    mip_level: mip as u32,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                bytemuck::cast_slice(&halves),
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(lw * 8),
                    rows_per_image: Some(*lh),
                },
                wgpu::Extent3d {
                    width: *lw,
                    height: *lh,
                    depth_or_array_layers: 1,
                },
            );
        }
        let sampler = ctx.device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("svo.render.sky"),
            address_mode_u: wgpu::AddressMode::Repeat,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            mipmap_filter: wgpu::MipmapFilterMode::Linear,
            ..Default::default()
        });
        Ok(Sky {
            view: texture.create_view(&Default::default()),
            sampler,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mip_chain_keeps_the_mean_radiance_over_the_sphere() {
        let texels: Vec<[f32; 3]> = (0..32).map(|i| [i as f32, 1.0, (i % 3) as f32]).collect();
        let map = EnvironmentMap {
            width: 8,
            height: 4,
            texels,
            rotation: 0.0,
        };
        let levels = mip_chain(&map, 8192);
        let dims: Vec<(u32, u32)> = levels.iter().map(|l| (l.0, l.1)).collect();
        assert_eq!(dims, [(8, 4), (4, 2), (2, 1), (1, 1)]);
        // Texels weighted by their solid angle (sin of the polar angle of their row's centre).
        let mean = |l: &Level| -> [f64; 3] {
            let weight = |i: usize| (std::f64::consts::PI * ((i as u32 / l.0) as f64 + 0.5) / l.1 as f64).sin();
            let total: f64 = (0..l.2.len()).map(weight).sum();
            std::array::from_fn(|c| {
                l.2.iter()
                    .enumerate()
                    .map(|(i, v)| v[c] as f64 * weight(i))
                    .sum::<f64>()
                    / total
            })
        };
        for l in &levels {
            let (m, m0) = (mean(l), mean(&levels[0]));
            assert!((0..3).all(|c| (m[c] - m0[c]).abs() < 1e-5), "{m:?} {m0:?}");
        }
        // A map larger than the device's textures starts from the level that fits.
        assert_eq!((mip_chain(&map, 4)[0].0, mip_chain(&map, 4)[0].1), (4, 2));
    }
}
