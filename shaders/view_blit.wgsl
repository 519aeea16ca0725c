// The viewer's present pass: the renderer's packed frame, read where the camera pass left it on
// the GPU (no read-back), one output decoded as `Frame::output` does, or the mean of the frames
// accumulated while the view rests (`accumulate`, below), enlarged where it was rendered smaller
// than the window (while the view moves), tone-mapped with Narkowicz's ACES fit (as
// `svo.save_image`; other outputs as `svo render` writes them), drawn over the window by one
// full-screen triangle; encoded to sRGB here unless the surface's format encodes it
// (SURFACE_SRGB).

// The frame: eight words a pixel (`render_shade.wgsl`'s packing: direct + AO, indirect diffuse,
// indirect specular as f16 pairs, albedo RGBA8, the octahedral normal: two vec4s, read whole, as
// lavapipe gathers each load), or where LINEAR one vec4 of linear RGB f32 a pixel, times
// `shown.scale` (the octree's voxels, cast on their own; the accumulated frames' sum).
@group(0) @binding(0) var<storage, read> frame: array<vec4<u32>>;

// Which output: an index of `OUTPUTS` (color, direct, indirect diffuse, indirect specular, ao,
// albedo, normal), or VOXELS (always LINEAR). A constant, one pipeline an output: lavapipe runs every case of a
// switch on a runtime value (the decode took 20 of a 640x360 blit's 27 ms).
override OUTPUT: u32 = 0u;
override LINEAR: bool = false;

struct Shown {
    // The frame's size in pixels.
    width: u32,
    height: u32,
    // How many frames `accumulate` has summed before this one (0: it starts the sum).
    summed: u32,
    // The window's size in pixels.
    window_w: u32,
    window_h: u32,
    // What a LINEAR frame's values are multiplied by (1 / the frames summed).
    scale: f32,
    _pad0: u32,
    _pad1: u32,
}
@group(0) @binding(1) var<storage, read> shown: Shown;

override SURFACE_SRGB: bool = false;
const AO: u32 = 4u;
const ALBEDO: u32 = 5u;
const NORMAL: u32 = 6u;
const VOXELS: u32 = 7u;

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

// RGB from two words of f16 pairs: the first word's two halves, then the second's low half.
fn half_rgb(a: u32, b: u32) -> vec3<f32> {
    let x = unpack2x16float(a);
    return vec3<f32>(x, unpack2x16float(b).x);
}

// The octahedral normal of `render_shade.wgsl` (15 bits an axis, 0: no surface).
fn decode_normal(w: u32) -> vec3<f32> {
    let qx = w & 0x7fffu;
    let qy = (w >> 15u) & 0x7fffu;
    if qx == 0u { return vec3<f32>(0.0); }
    let p = vec2<f32>(f32(qx - 1u), f32(qy - 1u)) / 32766.0 * 2.0 - vec2<f32>(1.0);
    var n = vec3<f32>(p, 1.0 - abs(p.x) - abs(p.y));
    if n.z < 0.0 {
        let s = select(vec2<f32>(-1.0), vec2<f32>(1.0), n.xy >= vec2<f32>(0.0));
        n = vec3<f32>((vec2<f32>(1.0) - abs(n.yx)) * s, n.z);
    }
    return normalize(n);
}

// One sample of the frame's output.
fn sample(i: u32) -> vec3<f32> {
    if LINEAR {
        return bitcast<vec3<f32>>(frame[i].xyz) * shown.scale;
    }
    switch OUTPUT {
        case 0u: {
            let a = frame[2u * i];
            let b = frame[2u * i + 1u];
            return half_rgb(a.x, a.y) + half_rgb(a.z, a.w) + half_rgb(b.x, b.y);
        }
        case 1u: { return half_rgb(frame[2u * i].x, frame[2u * i].y); }
        case 2u: { return half_rgb(frame[2u * i].z, frame[2u * i].w); }
        case 3u: { return half_rgb(frame[2u * i + 1u].x, frame[2u * i + 1u].y); }
        case 4u: { return vec3<f32>(unpack2x16float(frame[2u * i].y).y); }
        case 5u: { return unpack4x8unorm(frame[2u * i + 1u].z).rgb; }
        default: { return decode_normal(frame[2u * i + 1u].w); }
    }
}

// Adds the frame's output to the sum of those rendered since the view came to rest, each at its
// own sub-pixel jitter: k x k of them on a grid make the frame of k x k samples a pixel (the mean
// of the normals is renormalised when shown).
@group(0) @binding(2) var<storage, read_write> sum: array<vec4<f32>>;

@compute @workgroup_size(256)
fn accumulate(@builtin(global_invocation_id) id: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = id.x + id.y * groups.x * 256u;
    if i >= shown.width * shown.height { return; }
    let s = vec4<f32>(sample(i), 0.0);
    sum[i] = select(sum[i] + s, s, shown.summed == 0u);
}

@fragment
fn fs(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {
    let size = vec2<u32>(shown.width, shown.height);
    let window = vec2<f32>(f32(shown.window_w), f32(shown.window_h));
    let pixel = min(vec2<u32>(p.xy * vec2<f32>(size) / window), size - vec2<u32>(1u));
    var x = sample(pixel.y * size.x + pixel.x);
    if OUTPUT == NORMAL && LINEAR {
        x = select(vec3<f32>(0.0), normalize(x), length(x) > 1e-6);
    }
    // As `svo render` writes each output: radiance tone-mapped, ao, albedo and the voxels' colours
    // clipped to [0, 1], a normal as x 0.5 + 0.5.
    var c = aces(max(x, vec3<f32>(0.0)));
    if OUTPUT == AO || OUTPUT == ALBEDO || OUTPUT == VOXELS { c = clamp(x, vec3<f32>(0.0), vec3<f32>(1.0)); }
    if OUTPUT == NORMAL { c = clamp(x * 0.5 + vec3<f32>(0.5), vec3<f32>(0.0), vec3<f32>(1.0)); }
    if SURFACE_SRGB { return vec4<f32>(c, 1.0); }
    return vec4<f32>(srgb_encode(c), 1.0);
}
