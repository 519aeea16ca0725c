// The viewer's present pass: the renderer's linear frame (one texel a pixel, or a block of pixels
// while the view moves and frames are rendered smaller) tone-mapped with
// Narkowicz's ACES fit (as `svo.save_image`; other outputs as `svo render` writes them), drawn
// over the window by one full-screen triangle;
// encoded to sRGB here unless the surface's format encodes it (SURFACE_SRGB).

@group(0) @binding(0) var frame: texture_2d<f32>;
// x: how the output is shown: 0 tone-mapped radiance, 1 clipped to [0, 1] (ao, albedo), 2 a
// normal (x 0.5 + 0.5), as `svo render` writes them; y, z: the window's size in pixels.
@group(0) @binding(1) var<storage, read> shown: vec4<u32>;

override SURFACE_SRGB: bool = false;

@vertex
fn vs(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4<f32> {
    let uv = vec2<f32>(f32((vi << 1u) & 2u), f32(vi & 2u));
    return vec4<f32>(uv * 2.0 - vec2<f32>(1.0), 0.0, 1.0);
}

fn aces(x: vec3<f32>) -> vec3<f32> {
    return clamp(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), vec3<f32>(0.0), vec3<f32>(1.0));
}

fn srgb_encode(c: vec3<f32>) -> vec3<f32> {
    return select(1.055 * pow(c, vec3<f32>(1.0 / 2.4)) - 0.055, 12.92 * c, c <= vec3<f32>(0.0031308));
}

@fragment
fn fs(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {
    let size = vec2<i32>(textureDimensions(frame));
    let texel = vec2<i32>(p.xy * vec2<f32>(size) / vec2<f32>(shown.yz));
    let x = textureLoad(frame, min(texel, size - vec2<i32>(1)), 0).rgb;
    var c = aces(max(x, vec3<f32>(0.0)));
    if shown.x == 1u { c = clamp(x, vec3<f32>(0.0), vec3<f32>(1.0)); }
    if shown.x == 2u { c = clamp(x * 0.5 + vec3<f32>(0.5), vec3<f32>(0.0), vec3<f32>(1.0)); }
    if SURFACE_SRGB { return vec4<f32>(c, 1.0); }
    return vec4<f32>(srgb_encode(c), 1.0);
}
