//! Material textures: RGBA8 images with their glTF samplers, packed on the GPU into one 2D-array
//! atlas (every mip level its own rectangle, placed by etagere's shelf allocator) and sampled
//! by `shaders/common/textures.wgsl`, which applies each texture's wrap modes and filters itself:
//! an atlas cannot use the hardware's wrapping, and glTF's samplers differ per texture. Mip levels
//! are 2x2 box filters, of linear light for colour (sRGB) textures, of the values for data ones.

use crate::error::{Result, SvoError};
use crate::gpu::Context;
use std::collections::HashMap;
use std::sync::Arc;

/// How texture coordinates outside [0, 1] wrap (glTF's wrapS / wrapT).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Wrap {
    #[default]
    Repeat = 0,
    Clamp = 1,
    Mirror = 2,
}

/// Which mip levels a minified lookup reads (glTF's minFilter's `_MIPMAP_` part).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Mipmaps {
    /// Level 0 only.
    None = 0,
    Nearest = 1,
    #[default]
    Linear = 2,
}

/// A texture's sampler: wrap modes along u and v, bilinear (or nearest) magnification and
/// minification, and the mipmaps minification reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sampler {
    pub wrap: [Wrap; 2],
    pub mag_linear: bool,
    pub min_linear: bool,
    pub mipmaps: Mipmaps,
}

impl Default for Sampler {
    /// glTF's default: repeat, linear, trilinear.
    fn default() -> Sampler {
        Sampler {
            wrap: [Wrap::Repeat; 2],
            mag_linear: true,
            min_linear: true,
            mipmaps: Mipmaps::Linear,
        }
    }
}

impl Sampler {
    const NAMES: [(&'static str, Wrap); 3] = [
        ("repeat", Wrap::Repeat),
        ("clamp", Wrap::Clamp),
        ("mirror", Wrap::Mirror),
    ];
    const MIPS: [(&'static str, Mipmaps); 3] = [
        ("none", Mipmaps::None),
        ("nearest", Mipmaps::Nearest),
        ("linear", Mipmaps::Linear),
    ];

    /// A sampler from its names: wrap modes (repeat, clamp, mirror), filters (nearest, linear) and
    /// mipmaps (none, nearest, linear).
    pub fn from_names(wrap: [&str; 2], mag: &str, min: &str, mipmaps: &str) -> Result<Sampler> {
        let bad = |what: &str, v: &str, names: &[&str]| {
            SvoError::InvalidArgument(format!(
                "a texture's {what} must be one of {}, not {v:?}",
                names.join(", ")
            ))
        };
        let wraps: Vec<&str> = Self::NAMES.iter().map(|n| n.0).collect();
        let wrap_of = |v: &str| {
            Self::NAMES
                .iter()
                .find(|n| n.0 == v)
                .map(|n| n.1)
                .ok_or_else(|| bad("wrap", v, &wraps))
        };
        let linear = |what: &str, v: &str| match v {
            "linear" => Ok(true),
            "nearest" => Ok(false),
            _ => Err(bad(what, v, &["nearest", "linear"])),
        };
        let mips: Vec<&str> = Self::MIPS.iter().map(|n| n.0).collect();
        Ok(Sampler {
            wrap: [wrap_of(wrap[0])?, wrap_of(wrap[1])?],
            mag_linear: linear("mag_filter", mag)?,
            min_linear: linear("min_filter", min)?,
            mipmaps: Self::MIPS
                .iter()
                .find(|n| n.0 == mipmaps)
                .map(|n| n.1)
                .ok_or_else(|| bad("mipmaps", mipmaps, &mips))?,
        })
    }

    /// The names [`Sampler::from_names`] takes: (wrap, mag, min, mipmaps).
    pub fn names(&self) -> ([&'static str; 2], &'static str, &'static str, &'static str) {
        let wrap = |w: Wrap| Self::NAMES.iter().find(|n| n.1 == w).map_or("repeat", |n| n.0);
        let filter = |l: bool| if l { "linear" } else { "nearest" };
        let mips = Self::MIPS
            .iter()
            .find(|n| n.1 == self.mipmaps)
            .map_or("linear", |n| n.0);
        (
            [wrap(self.wrap[0]), wrap(self.wrap[1])],
            filter(self.mag_linear),
            filter(self.min_linear),
            mips,
        )
    }

    /// The sampler's bits in `textures.wgsl`'s texture flags.
    fn flags(&self) -> u32 {
        self.wrap[0] as u32
            | (self.wrap[1] as u32) << 2
            | (self.mag_linear as u32) << 4
            | (self.min_linear as u32) << 5
            | (self.mipmaps as u32) << 6
    }
}

/// An RGBA8 image, rows from the top; colour textures hold sRGB-encoded values, data textures
/// (metallic-roughness, normal, occlusion) linear ones; alpha is linear.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Where it came from, for messages.
    pub name: String,
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<u8>,
}

impl Image {
    /// An image checked: at least 1x1, four bytes a texel.
    pub fn new(name: String, width: u32, height: u32, pixels: Vec<u8>) -> Result<Image> {
        if width == 0 || height == 0 || pixels.len() as u64 != width as u64 * height as u64 * 4 {
            return Err(SvoError::InvalidArgument(format!(
                "texture image {name:?}: {width}x{height} RGBA8 needs {} bytes, not {}: give an (H, W, 4) uint8 image",
                width as u64 * height as u64 * 4,
                pixels.len()
            )));
        }
        Ok(Image {
            name,
            width,
            height,
            pixels,
        })
    }

    /// The CPU's nearest-texel view of it (the loaders' per-vertex samples).
    pub(crate) fn view(&self) -> crate::mesh::Texture<'_> {
        crate::mesh::Texture {
            width: self.width as usize,
            height: self.height as usize,
            channels: 4,
            pixels: &self.pixels,
        }
    }
}

/// An image and how it is sampled (glTF's texture).
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    pub image: Arc<Image>,
    pub sampler: Sampler,
}

/// Where a material reads a texture: [`Scene::textures`](super::Scene) index, UV set (0 or 1)
/// and the UV transform (KHR_texture_transform's matrix, 2x3, rows).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TextureSlot {
    pub texture: u32,
    pub uv_set: u32,
    pub transform: [[f32; 3]; 2],
}

impl TextureSlot {
    pub const IDENTITY: [[f32; 3]; 2] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];

    /// Texture `texture` on UV set 0, untransformed.
    pub fn new(texture: u32) -> TextureSlot {
        TextureSlot {
            texture,
            uv_set: 0,
            transform: Self::IDENTITY,
        }
    }

    /// `uv` through the transform.
    pub fn map(&self, uv: [f32; 2]) -> [f32; 2] {
        let t = &self.transform;
        [0, 1].map(|r| t[r][0] * uv[0] + t[r][1] * uv[1] + t[r][2])
    }
}

/// The five maps of glTF's metallic-roughness material, in `textures.wgsl`'s slot order.
pub const SLOTS: [&str; 5] = ["base_color", "metallic_roughness", "normal", "occlusion", "emissive"];
/// Whether a slot's texture holds colour (sRGB-encoded): base colour and emission.
pub const SRGB_SLOTS: [bool; 5] = [true, false, false, false, true];

fn srgb_to_linear(v: u8) -> f32 {
    let s = v as f32 / 255.0;
    if s <= 0.04045 {
        s / 12.92
    } else {
        ((s + 0.055) / 1.055).powf(2.4)
    }
}

fn linear_to_srgb(l: f32) -> u8 {
    let s = if l <= 0.0031308 {
        l * 12.92
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    };
    (s.clamp(0.0, 1.0) * 255.0).round() as u8
}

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

    #[test]
    fn sampler_names_round_trip() {
        let s = Sampler::from_names(["mirror", "clamp"], "nearest", "linear", "nearest").unwrap();
        assert_eq!(s.names(), (["mirror", "clamp"], "nearest", "linear", "nearest"));
        assert!(Sampler::from_names(["wrap", "clamp"], "linear", "linear", "none").is_err());
    }
}
