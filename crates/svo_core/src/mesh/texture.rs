//! Textures on the CPU: RGBA8 images with their glTF samplers, the material maps' slots, and the
//! nearest-texel lookups the loaders' per-vertex samples use (linear RGBA, decoded from sRGB for
//! colour, as is for data such as roughness). The GPU's copy is `gpu::textures`.

use crate::error::{Result, SvoError};
use glam::Vec4;
use std::sync::Arc;

/// A borrowed 8-bit image, 1-4 channels, rows top to bottom (colour sRGB-encoded, alpha linear),
/// for nearest-texel lookups.
pub struct Texel<'a> {
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    pub pixels: &'a [u8],
}

pub(crate) fn srgb_to_linear(v: u8) -> f32 {
    let s = v as f32 / 255.0;
    if s <= 0.04045 {
        s / 12.92
    } else {
        ((s + 0.055) / 1.055).powf(2.4)
    }
}

/// Linear light in [0, 1] to an sRGB-encoded byte (rounded in the encoded space).
pub(crate) fn linear_to_srgb(l: f32) -> u8 {
    let s = if l <= 0.0031308 {
        l * 12.92
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    };
    (s.clamp(0.0, 1.0) * 255.0).round() as u8
}

impl Texel<'_> {
    /// The nearest texel's bytes at `uv` (v = 0 at the top row), wrapping; None where the image
    /// is empty or has an unknown layout.
    fn texel(&self, uv: [f32; 2]) -> Option<&[u8]> {
        let (w, h, c) = (self.width, self.height, self.channels);
        if w == 0
            || h == 0
            || !(1..=4).contains(&c)
            || self.pixels.len() < w * h * c
            || !uv.iter().all(|x| x.is_finite())
        {
            return None;
        }
        let x = ((uv[0] - uv[0].floor()) * w as f32) as usize % w;
        let y = ((uv[1] - uv[1].floor()) * h as f32) as usize % h;
        Some(&self.pixels[(y * w + x) * c..(y * w + x + 1) * c])
    }

    /// The texel's RGBA as stored, in [0, 1] (grey and grey-alpha images spread to RGB); white
    /// where there is none.
    pub fn sample_data(&self, uv: [f32; 2]) -> Vec4 {
        self.decoded(uv, |v| v as f32 / 255.0)
    }

    /// Linear RGBA of the nearest texel of an sRGB colour image at `uv`; white where there is
    /// none.
    pub fn sample(&self, uv: [f32; 2]) -> Vec4 {
        self.decoded(uv, srgb_to_linear)
    }

    fn decoded(&self, uv: [f32; 2], l: fn(u8) -> f32) -> Vec4 {
        let Some(px) = self.texel(uv) else {
            return Vec4::ONE;
        };
        match self.channels {
            1 => Vec4::new(l(px[0]), l(px[0]), l(px[0]), 1.0),
            2 => Vec4::new(l(px[0]), l(px[0]), l(px[0]), px[1] as f32 / 255.0),
            3 => Vec4::new(l(px[0]), l(px[1]), l(px[2]), 1.0),
            _ => Vec4::new(l(px[0]), l(px[1]), l(px[2]), px[3] as f32 / 255.0),
        }
    }
}

/// Linear RGBA in [0, 1] to RGBA8.
pub fn to_rgba8(c: Vec4) -> [u8; 4] {
    (c.clamp(Vec4::ZERO, Vec4::ONE) * 255.0)
        .round()
        .to_array()
        .map(|x| x as u8)
}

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
    pub(crate) fn flags(&self) -> u32 {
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
    pub(crate) fn view(&self) -> Texel<'_> {
        Texel {
            width: self.width as usize,
            height: self.height as usize,
            channels: 4,
            pixels: &self.pixels,
        }
    }
}

impl Image {
    /// The diffuse albedo of a metallic-roughness material as one colour map, texel by texel:
    /// `base` (sRGB, white where there is none) x (1 - `metallic` x the metallic map's blue, its
    /// nearest texel at each texel's centre), sRGB-encoded, alpha the base's. The voxelizer filters
    /// it per fragment as it does a base-colour map (the product filtered, where two maps would
    /// multiply filtered values). At the base map's size, else the metallic map's.
    pub(crate) fn diffuse_of(base: Option<&Image>, metal: &Image, metallic: f32) -> Image {
        let (w, h) = base.map_or((metal.width, metal.height), |b| (b.width, b.height));
        // Encoding by the byte thresholds (the linear values at which rounding in sRGB flips)
        // equals linear_to_srgb, without a power per channel.
        let decode: Vec<f32> = (0..=255u8).map(srgb_to_linear).collect();
        let flips: Vec<f32> = (0..255)
            .map(|i| {
                let s = (i as f32 + 0.5) / 255.0;
                if s <= 0.04045 {
                    s / 12.92
                } else {
                    ((s + 0.055) / 1.055).powf(2.4)
                }
            })
            .collect();
        let view = metal.view();
        let mut pixels = vec![0u8; (w as usize) * (h as usize) * 4];
        for y in 0..h as usize {
            for x in 0..w as usize {
                let uv = [(x as f32 + 0.5) / w as f32, (y as f32 + 0.5) / h as f32];
                let keep = 1.0 - (metallic * view.sample_data(uv).z).clamp(0.0, 1.0);
                let i = (y * w as usize + x) * 4;
                let texel = base.map_or([255; 4], |b| b.pixels[i..i + 4].try_into().unwrap());
                for c in 0..3 {
                    let l = decode[texel[c] as usize] * keep;
                    pixels[i + c] = flips.partition_point(|&f| f <= l) as u8;
                }
                pixels[i + 3] = texel[3];
            }
        }
        let name = match base {
            Some(b) => format!("{} x (1 - metallic of {})", b.name, metal.name),
            None => format!("1 - metallic of {}", metal.name),
        };
        Image {
            name,
            width: w,
            height: h,
            pixels,
        }
    }
}

/// An image and how it is sampled (glTF's texture).
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    pub image: Arc<Image>,
    pub sampler: Sampler,
}

/// Where a material reads a texture: [`Scene::textures`](crate::render::Scene::textures) index, UV set (0 or 1)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diffuse_maps_darken_the_base_by_the_metallic_map() {
        let base = Image::new("b".into(), 2, 1, vec![200, 100, 0, 128, 255, 255, 255, 255]).unwrap();
        // The metallic map at half the size: both texels read its one texel, blue 0.5.
        let metal = Image::new("m".into(), 1, 1, vec![0, 255, 128, 255]).unwrap();
        let d = Image::diffuse_of(Some(&base), &metal, 0.8);
        assert_eq!((d.width, d.height), (2, 1));
        let keep = 1.0 - 0.8 * 128.0 / 255.0;
        for (i, &v) in d.pixels.iter().enumerate() {
            let want = match i % 4 {
                3 => base.pixels[i],
                _ => linear_to_srgb(srgb_to_linear(base.pixels[i]) * keep),
            };
            assert_eq!(v, want, "byte {i}");
        }
        let grey = Image::diffuse_of(None, &metal, 1.0);
        assert_eq!(
            grey.pixels,
            vec![linear_to_srgb(1.0 - 128.0 / 255.0); 3]
                .into_iter()
                .chain([255])
                .collect::<Vec<u8>>()
        );
        // Every byte encodes as linear_to_srgb rounds.
        let all: Vec<u8> = (0..=255u8).flat_map(|v| [v, v, v, 255]).collect();
        let ramp = Image::new("r".into(), 256, 1, all).unwrap();
        let black = Image::new("k".into(), 1, 1, vec![0, 0, 0, 255]).unwrap();
        let same = Image::diffuse_of(Some(&ramp), &black, 1.0);
        assert_eq!(same.pixels, ramp.pixels);
    }

    #[test]
    fn sampler_names_round_trip() {
        let s = Sampler::from_names(["mirror", "clamp"], "nearest", "linear", "nearest").unwrap();
        assert_eq!(s.names(), (["mirror", "clamp"], "nearest", "linear", "nearest"));
        assert!(Sampler::from_names(["wrap", "clamp"], "linear", "linear", "none").is_err());
    }
}
