//! Material textures on the GPU: every texture's mip levels packed into one RGBA8 2D-array atlas
//! (every level its own rectangle, placed by etagere's shelf allocator) and sampled by
//! `shaders/common/textures.wgsl`, which applies each texture's wrap modes and filters itself: an
//! atlas cannot use the hardware's wrapping, and glTF's samplers differ per texture. Mip levels are
//! 2x2 box filters, of linear light for colour (sRGB) textures, of the values for data ones. The
//! camera pass's G-buffer and the voxelizer's raster pass read it.

use super::Context;
use crate::error::{Result, SvoError};
use crate::mesh::texture::{linear_to_srgb, srgb_to_linear};
use crate::mesh::{Image, Texture};
use std::collections::HashMap;
use std::sync::Arc;

/// The next mip level of a `w` x `h` RGBA8 level: each texel the mean of the 2x2 it covers (2x3
/// or 3x3 where a side is odd, so every texel counts), colour channels averaged as linear light where `srgb`.
fn half(level: &[u8], w: u32, h: u32, srgb: bool, decode: &[f32; 256]) -> (Vec<u8>, u32, u32) {
    let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
    let mut out = vec![0u8; (nw * nh * 4) as usize];
    for y in 0..nh {
        for x in 0..nw {
            let mut sum = [0.0f32; 4];
            let mut n = 0.0;
            for sy in (y * h / nh)..((y + 1) * h / nh) {
                for sx in (x * w / nw)..((x + 1) * w / nw) {
                    let p = ((sy * w + sx) * 4) as usize;
                    for c in 0..4 {
                        let v = level[p + c];
                        sum[c] += if srgb && c < 3 {
                            decode[v as usize]
                        } else {
                            v as f32 / 255.0
                        };
                    }
                    n += 1.0;
                }
            }
            let q = ((y * nw + x) * 4) as usize;
            for c in 0..4 {
                let m = sum[c] / n;
                out[q + c] = if srgb && c < 3 {
                    linear_to_srgb(m)
                } else {
                    (m.clamp(0.0, 1.0) * 255.0).round() as u8
                };
            }
        }
    }
    (out, nw, nh)
}

/// The textures' atlas on the GPU: the RGBA8 array, every level's rectangle
/// (x, y, layer, width | height << 16) and every (texture, colour or data) entry's first level,
/// level count and flags.
pub(crate) struct TextureAtlas {
    pub view: wgpu::TextureView,
    pub levels: wgpu::Buffer,
    pub entries: wgpu::Buffer,
    /// The entry of texture t read as data (index 2t) and as colour (2t + 1).
    pub entry_of: Vec<u32>,
    /// Texel bytes on the GPU.
    pub bytes: u64,
    /// What it was made of: the textures and the ways each is read.
    made_of: (Vec<Texture>, Vec<[bool; 2]>),
}

/// The largest atlas layer side.
const MAX_LAYER: u32 = 8192;
/// Where a texture entry's flags say it holds sRGB colour.
const SRGB_FLAG: u32 = 1 << 8;

impl TextureAtlas {
    /// The atlas of `textures`, each entry mip-mapped as the slots that read it (colour or data)
    /// need; images shared by textures are stored once per way they are read.
    pub fn new(ctx: &Context, textures: &[Texture], srgb_use: &[[bool; 2]]) -> Result<TextureAtlas> {
        let max_side = ctx.limits.max_texture_dimension_2d.min(MAX_LAYER);
        let largest = textures
            .iter()
            .map(|t| t.image.width.max(t.image.height))
            .max()
            .unwrap_or(1);
        let side = largest.next_power_of_two().clamp(256, max_side);
        let mut decode = [0.0f32; 256];
        for (v, d) in decode.iter_mut().enumerate() {
            *d = srgb_to_linear(v as u8);
        }
        // Each (image, way) is mip-mapped once; its levels at or below `side`.
        let mut chains: HashMap<(*const Image, bool), usize> = HashMap::new();
        let mut stored: Vec<Vec<(Vec<u8>, u32, u32)>> = Vec::new();
        let mut entry_chain = Vec::new();
        for (t, used) in textures.iter().zip(srgb_use) {
            for srgb in [false, true] {
                if !used[srgb as usize] {
                    entry_chain.push((None, t.sampler));
                    continue;
                }
                let key = (Arc::as_ptr(&t.image), srgb);
                let chain = *chains.entry(key).or_insert_with(|| {
                    let img = &t.image;
                    let mut levels = vec![(img.pixels.clone(), img.width, img.height)];
                    while let Some((px, w, h)) = levels.last().filter(|l| l.1 > 1 || l.2 > 1) {
                        let next = half(px, *w, *h, srgb, &decode);
                        levels.push(next);
                    }
                    levels.retain(|l| l.1 <= side && l.2 <= side);
                    stored.push(levels);
                    stored.len() - 1
                });
                entry_chain.push((Some(chain), t.sampler));
            }
        }
        // Place every level.
        let mut layers: Vec<etagere::AtlasAllocator> = Vec::new();
        let mut placed: Vec<Vec<[u32; 4]>> = Vec::new();
        for chain in &stored {
            let mut rects = Vec::new();
            for &(_, w, h) in chain {
                let size = etagere::size2(w as i32, h as i32);
                let found = layers
                    .iter_mut()
                    .enumerate()
                    .find_map(|(k, a)| a.allocate(size).map(|r| (k, r)));
                let (k, alloc) = match found {
                    Some(f) => f,
                    None => {
                        let mut a = etagere::AtlasAllocator::new(etagere::size2(side as i32, side as i32));
                        let r = a.allocate(size).expect("a level fits an empty layer");
                        layers.push(a);
                        (layers.len() - 1, r)
                    }
                };
                let min = alloc.rectangle.min;
                rects.push([min.x as u32, min.y as u32, k as u32, w | h << 16]);
            }
            placed.push(rects);
        }
        let layer_count = layers.len().max(1) as u32;
        if layer_count > ctx.limits.max_texture_array_layers {
            return Err(SvoError::OutOfMemory(format!(
                "the scene's textures need {layer_count} atlas layers of {side}x{side}, more than this device's {}: \
                 use fewer or smaller textures",
                ctx.limits.max_texture_array_layers
            )));
        }
        let tex_side = if layers.is_empty() { 1 } else { side };
        let bytes = tex_side as u64 * tex_side as u64 * 4 * layer_count as u64;
        let texture = ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("svo.render.textures"),
            size: wgpu::Extent3d {
                width: tex_side,
                height: tex_side,
                depth_or_array_layers: layer_count,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba8Unorm,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        let mut level_words: Vec<[u32; 4]> = Vec::new();
        let mut chain_first = Vec::new();
        for (chain, rects) in stored.iter().zip(&placed) {
            chain_first.push(level_words.len() as u32);
            for ((px, w, h), r) in chain.iter().zip(rects) {
                ctx.queue.write_texture(
                    wgpu::TexelCopyTextureInfo {
                        texture: &texture,
                        mip_level: 0,
                        origin: wgpu::Origin3d {
                            x: r[0],
                            y: r[1],
                            z: r[2],
                        },
                        aspect: wgpu::TextureAspect::All,
                    },
                    px,
                    wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(w * 4),
                        rows_per_image: Some(*h),
                    },
                    wgpu::Extent3d {
                        width: *w,
                        height: *h,
                        depth_or_array_layers: 1,
                    },
                );
                level_words.push(*r);
            }
        }
        let mut entries: Vec<[u32; 4]> = Vec::new();
        let mut entry_of = Vec::new();
        for (k, (chain, sampler)) in entry_chain.iter().enumerate() {
            entry_of.push(entries.len() as u32);
            let srgb = k % 2 == 1;
            entries.push(match chain {
                Some(c) => [
                    chain_first[*c],
                    stored[*c].len() as u32,
                    sampler.flags() | if srgb { SRGB_FLAG } else { 0 },
                    0,
                ],
                None => [0; 4],
            });
        }
        level_words.push([0; 4]);
        entries.push([0; 4]);
        let view = texture.create_view(&wgpu::TextureViewDescriptor {
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            ..Default::default()
        });
        Ok(TextureAtlas {
            view,
            levels: ctx.storage_with(
                "svo.render.texture_levels",
                bytemuck::cast_slice(&level_words),
                wgpu::BufferUsages::empty(),
            )?,
            entries: ctx.storage_with(
                "svo.render.texture_entries",
                bytemuck::cast_slice(&entries),
                wgpu::BufferUsages::empty(),
            )?,
            entry_of,
            bytes,
            made_of: (textures.to_vec(), srgb_use.to_vec()),
        })
    }

    /// Its bind group for `layout` (`textures.wgsl`'s group 1).
    pub fn bind_group(&self, ctx: &Context, layout: &wgpu::BindGroupLayout) -> wgpu::BindGroup {
        let entries = [
            (0, wgpu::BindingResource::TextureView(&self.view)),
            (1, self.levels.as_entire_binding()),
            (2, self.entries.as_entire_binding()),
        ];
        ctx.bind_group(layout, "svo.render.textures", &entries)
    }

    /// Whether it holds `textures` read the ways `srgb_use` says (images compared by identity).
    pub fn holds(&self, textures: &[Texture], srgb_use: &[[bool; 2]]) -> bool {
        let (mine, ways) = &self.made_of;
        ways == srgb_use
            && mine.len() == textures.len()
            && mine
                .iter()
                .zip(textures)
                .all(|(a, b)| Arc::ptr_eq(&a.image, &b.image) && a.sampler == b.sampler)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mip_levels_average_linear_light_for_colour() {
        let mut decode = [0.0f32; 256];
        for (v, d) in decode.iter_mut().enumerate() {
            *d = srgb_to_linear(v as u8);
        }
        // Black and white texels: the colour mean is half the light (sRGB 188), the data mean 128.
        let px = [0, 0, 0, 255, 255, 255, 255, 255];
        let (c, w, h) = half(&px, 2, 1, true, &decode);
        assert_eq!((w, h), (1, 1));
        assert_eq!(c, vec![188, 188, 188, 255]);
        let (d, _, _) = half(&px, 2, 1, false, &decode);
        assert_eq!(d, vec![128, 128, 128, 255]);
        // An odd side keeps its last column's share.
        let (o, w, _) = half(&[10, 0, 0, 0, 20, 0, 0, 0, 40, 0, 0, 0], 3, 1, false, &decode);
        assert_eq!((w, o[0]), (1, 23));
    }
}
