//! Texture lookups shared by the mesh loaders: nearest texel of an image at a UV, wrapping,
//! returned as linear RGBA (decoded from sRGB for colour, as is for data such as roughness).

use glam::Vec4;

/// 8-bit image, 1-4 channels, rows top to bottom (colour sRGB-encoded, alpha linear).
pub struct Texture<'a> {
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    pub pixels: &'a [u8],
}

fn srgb_to_linear(v: u8) -> f32 {
    let s = v as f32 / 255.0;
    if s <= 0.04045 {
        s / 12.92
    } else {
        ((s + 0.055) / 1.055).powf(2.4)
    }
}

impl Texture<'_> {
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
