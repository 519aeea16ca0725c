// Material textures (crate::render::textures): every texture's mip levels are rectangles of one
// RGBA8 2D-array atlas, read with textureLoad; the texture's sampler (wrap modes, nearest or
// bilinear filters, mipmaps) is applied here, texel by texel, so textures with different
// samplers share the atlas and never bleed into their neighbours. Colour textures decode sRGB per
// texel, before filtering.

@group(1) @binding(0) var atlas: texture_2d_array<f32>;
// Per level: x, y, layer, width | height << 16.
@group(1) @binding(1) var<storage, read> atlas_levels: array<vec4<u32>>;
// Per texture entry: first level, level count, flags (TEX_* below).
@group(1) @binding(2) var<storage, read> atlas_entries: array<vec4<u32>>;

// Flags: wrap along u (bits 0-1) and v (2-3), as WRAP_*; bilinear magnification (4) and
// minification (5); mipmaps (6-7: 0 none, 1 nearest, 2 linear); sRGB colour (8).
const WRAP_CLAMP: u32 = 1u;
const WRAP_MIRROR: u32 = 2u;
const TEX_SRGB: u32 = 256u;

// One of a material's maps (crate::render::geometry::GpuMapSlot): UV = rows x (u, v, 1).
struct MapSlot {
    row0: vec3<f32>,
    entry: u32,            // NO_TEXTURE: the material has no such map
    row1: vec3<f32>,
    uv_set: u32,
}

const NO_TEXTURE: u32 = 0xffffffffu;

fn wrap_texel(i: i32, n: i32, mode: u32) -> i32 {
    if mode == WRAP_CLAMP { return clamp(i, 0, n - 1); }
    if mode == WRAP_MIRROR {
        let p = 2 * n;
        let m = ((i % p) + p) % p;
        return select(m, p - 1 - m, m >= n);
    }
    return ((i % n) + n) % n;
}

fn srgb_decode(c: vec3<f32>) -> vec3<f32> {
    return select(pow((c + vec3<f32>(0.055)) / 1.055, vec3<f32>(2.4)), c / 12.92, c <= vec3<f32>(0.04045));
}

fn level_size(level: vec4<u32>) -> vec2<i32> {
    return vec2<i32>(i32(level.w & 0xffffu), i32(level.w >> 16u));
}

fn atlas_texel(level: vec4<u32>, xy: vec2<i32>, flags: u32) -> vec4<f32> {
    let size = level_size(level);
    let p = vec2<i32>(wrap_texel(xy.x, size.x, flags & 3u), wrap_texel(xy.y, size.y, (flags >> 2u) & 3u));
    let c = textureLoad(atlas, vec2<i32>(level.xy) + p, i32(level.z), 0);
    if (flags & TEX_SRGB) != 0u { return vec4<f32>(srgb_decode(c.rgb), c.a); }
    return c;
}

// One level at `uv` (0..1 over the level), nearest or bilinear.
fn sample_level(level: vec4<u32>, uv: vec2<f32>, bilinear: bool, flags: u32) -> vec4<f32> {
    let size = vec2<f32>(level_size(level));
    if !bilinear { return atlas_texel(level, vec2<i32>(floor(uv * size)), flags); }
    let st = uv * size - vec2<f32>(0.5);
    let i = vec2<i32>(floor(st));
    let f = st - floor(st);
    let a = mix(atlas_texel(level, i, flags), atlas_texel(level, i + vec2<i32>(1, 0), flags), f.x);
    let b = mix(atlas_texel(level, i + vec2<i32>(0, 1), flags), atlas_texel(level, i + vec2<i32>(1, 1), flags), f.x);
    return mix(a, b, f.y);
}

// Taps along a footprint's long side at most (anisotropic filtering, 8x as the common default).
const MAX_ANISO: u32 = 8u;

// Texture entry `e` at `uv`, whose screen derivatives are `dx` and `dy`, anisotropically: a
// footprint whose long side is n times its short one (n up to MAX_ANISO) takes n trilinear taps
// spread along the long side, each at the level of the long side / n in texels (the hardware's
// rule); a round or magnified footprint takes one tap, the isotropic lookup. Seen at
// grazing angles, a texture (a checker floor, a normal map's ridges) then keeps the detail across
// the footprint that one tap at the long side's level blurs away.
fn sample_entry(e: u32, uv: vec2<f32>, dx: vec2<f32>, dy: vec2<f32>) -> vec4<f32> {
    let entry = atlas_entries[e];
    let size = vec2<f32>(level_size(atlas_levels[entry.x]));
    let ax = length(dx * size);
    let ay = length(dy * size);
    let major = max(ax, ay);
    // The tolerance keeps a round footprint (sides equal to rounding) at one tap, and a
    // magnified one (under a texel) takes one bilinear tap, as the sampler says.
    let ratio = major / max(min(ax, ay), 1e-12);
    let n = select(1u, u32(clamp(ceil(ratio - 1e-3), 1.0, f32(MAX_ANISO))), major > 1.0);
    let axis = select(dy, dx, ax >= ay);
    var sum = vec4<f32>(0.0);
    for (var i = 0u; i < n; i++) {
        let at = uv + axis * ((f32(i) + 0.5) / f32(n) - 0.5);
        sum += sample_lod(entry, at, major / f32(n));
    }
    return sum / f32(n);
}

// Texture entry `entry` at `uv` over a footprint of `rho` texels of its first level: trilinear
// between the levels about it, as the sampler's filters and mipmaps say.
fn sample_lod(entry: vec4<u32>, uv: vec2<f32>, rho: f32) -> vec4<f32> {
    let flags = entry.z;
    let base = atlas_levels[entry.x];
    let lod = log2(max(rho, 1e-12));
    if lod <= 0.0 || !(lod < 64.0) {
        return sample_level(base, uv, (flags & 16u) != 0u, flags);
    }
    let bilinear = (flags & 32u) != 0u;
    let mips = (flags >> 6u) & 3u;
    let last = f32(entry.y - 1u);
    if mips == 0u || entry.y == 1u { return sample_level(base, uv, bilinear, flags); }
    if mips == 1u {
        return sample_level(atlas_levels[entry.x + u32(min(round(lod), last))], uv, bilinear, flags);
    }
    let l = min(lod, last);
    let l0 = u32(floor(l));
    let l1 = min(l0 + 1u, entry.y - 1u);
    let a = sample_level(atlas_levels[entry.x + l0], uv, bilinear, flags);
    let b = sample_level(atlas_levels[entry.x + l1], uv, bilinear, flags);
    return mix(a, b, l - floor(l));
}

// The UV a map reads and its derivatives, from both sets' (uv: set 0 in xy, set 1 in zw).
struct MapUv {
    uv: vec2<f32>,
    dx: vec2<f32>,
    dy: vec2<f32>,
}

fn map_uv(m: MapSlot, uv: vec4<f32>, dx: vec4<f32>, dy: vec4<f32>) -> MapUv {
    let s = select(uv.xy, uv.zw, m.uv_set == 1u);
    let sx = select(dx.xy, dx.zw, m.uv_set == 1u);
    let sy = select(dy.xy, dy.zw, m.uv_set == 1u);
    let lin = mat2x2<f32>(vec2<f32>(m.row0.x, m.row1.x), vec2<f32>(m.row0.y, m.row1.y));
    return MapUv(lin * s + vec2<f32>(m.row0.z, m.row1.z), lin * sx, lin * sy);
}

// Which maps any material of the scene has (bit k: slot k), set when the pipeline is made: a
// pipeline without one leaves its lookups out (lavapipe runs both sides of a branch).
override MAPS_USED: u32 = 31u;

// Map `m` (slot `slot`) at the fragment, or `none` where the material has no such map.
fn sample_map(m: MapSlot, slot: u32, uv: vec4<f32>, dx: vec4<f32>, dy: vec4<f32>, none: vec4<f32>) -> vec4<f32> {
    if (MAPS_USED & (1u << slot)) == 0u || m.entry == NO_TEXTURE { return none; }
    let u = map_uv(m, uv, dx, dy);
    return sample_entry(m.entry, u.uv, u.dx, u.dy);
}
