// Cone tracing through the radiance octree (common/octree_lookup.wgsl with
// common/radiance_fetch.wgsl), shared by the camera pass and the light pass's second bounce.
//
// The radiance pools hold radiance times density and the density (common/radiance_values.wgsl).
// Density times the cone's diameter reads as the share of the cone's cross-section that surfaces
// cover (OPAQUE_DEPTH): a step of length dt lets (1 - share)^(dt / diameter) of what is left
// through and adds the sample's radiance times what it blocks. Reading optical depth as fog instead
// (1 - exp(-depth)) would let a coarse voxel a surface crosses in part block far more of the cone
// than the surface covers (2x at a third covered). Cone stepping is normalised by the cone's
// diameter: a sample at distance t reads the level whose voxels are as wide as the cone there
// (quadrilinear between levels) and the step is a fixed fraction of that width, so the result
// does not depend on the octree's resolution beyond the finest voxel.

struct Cones {
    origin: vec3<f32>,     // the grid's corner
    voxel: f32,            // finest voxel edge, world units
    _pad0: u32,
    diffuse_tan: f32,      // tan of the diffuse cones' half-angle
    step: f32,             // step, as a fraction of the cone's diameter
    max_distance: f32,     // in finest voxels
    offset: f32,           // start of a cone along the normal, in finest voxels
    ao_distance: f32,      // in finest voxels
    resolution: f32,       // finest voxels a side
    lod_bias: f32,         // added to log2(diameter) to pick the level a sample reads
    sky: vec3<f32>,        // the sky's radiance (times its map), gathered where a cone leaves the cube
    sky_turn: f32,         // added to the map's u: its rotation about +y, in turns
    // The diffuse cones: direction in the normal's frame (z along the normal) and weight, their
    // share of the cosine-weighted hemisphere; LAYOUTS interleaved variants of 32 slots each
    // (render/cone_set.rs).
    diffuse: array<vec4<f32>, 128>,
}

// Bound with the radiance pools (group 2, one bind group per light pass).
@group(2) @binding(8) var<storage, read> cones: Cones;
// The sky's equirectangular map (render/environment.rs), box-filtered down a mip chain.
@group(2) @binding(9) var sky_map: texture_2d<f32>;
@group(2) @binding(10) var sky_sampler: sampler;

// How far sky_radiance follows a column's narrowing towards the poles: further blurs the sky
// about them (measured against Mitsuba on a sun-and-sky map: 0.5 best of 1, 0.5, 0.2 and 0.05).
const SKY_MIN_SINE: f32 = 0.5;

// The sky's radiance along world direction d, averaged over a cone of half-angle tan_half: the
// map's level whose texels are as wide as the cone (row 0 looks up, column 0 along -z), across
// the rows too, where a column spans less than its angle by the sine of the polar angle.
fn sky_radiance(d: vec3<f32>, tan_half: f32) -> vec3<f32> {
    let polar = acos(clamp(d.y, -1.0, 1.0));
    let uv = vec2<f32>(atan2(d.x, -d.z) * (0.5 / PI) + cones.sky_turn, polar / PI);
    let rows = f32(textureDimensions(sky_map, 0).y);
    let lod = log2(max(1.0, 2.0 * atan(tan_half) * rows / (PI * max(sin(polar), SKY_MIN_SINE))));
    return cones.sky * textureSampleLevel(sky_map, sky_sampler, uv, lod).rgb;
}

// Where cones from world point x with normal n start, in finest-voxel units.
fn cone_origin(x: vec3<f32>, n: vec3<f32>) -> vec3<f32> {
    return (x - cones.origin) / cones.voxel + n * cones.offset;
}

// The depth across a cone's diameter that covers its whole cross-section: 3/4 of a leaf's
// LEAF_DENSITY, as a surface's trilinear tent (peak LEAF_DENSITY, one voxel each side) then
// makes one of the samples half a diameter apart opaque, however they fall about it (measured
// best also with the default 0.7: 2.0 and 2.5 each lose on one of four box variants).
const OPAQUE_DEPTH: f32 = 2.25;

struct Cone {
    radiance: vec3<f32>,
    occlusion: f32,
}

// Front-to-back accumulation along the cone from u (finest-voxel units) in direction d, the
// first sample `start` finest voxels out.
fn trace_cone_from(u: vec3<f32>, d: vec3<f32>, tan_half: f32, start: f32) -> Cone {
    cone_dir = d;
    var c = vec3<f32>(0.0);
    var a = 0.0;
    var occ = 0.0;
    var t = start;
    let k = cones.step;
    var escaped = false;
    loop {
        if t > cones.max_distance || a > 0.97 { break; }
        let p = u + d * t;
        // Past the octree's cube there is only the sky, and a ray that left the cube does not
        // return: what the cone did not meet sees the sky. (A cone that ends inside the cube, at
        // its maximum distance, sees nothing more.)
        if any(p < vec3<f32>(0.0)) || any(p >= vec3<f32>(cones.resolution)) {
            escaped = true;
            break;
        }
        let dia = max(1.0, 2.0 * tan_half * t);
        let s = sample_lod(p, log2(dia) + cones.lod_bias);
        if s.a > 1e-6 {
            let covered = min(s.a * dia / OPAQUE_DEPTH, 0.999);
            let sa = 1.0 - pow(1.0 - covered, k);
            let w = (1.0 - a) * sa;
            c += w * s.rgb / s.a;
            // Ambient occlusion: what the cone meets, the nearer the more (linear falloff).
            occ += w * max(0.0, 1.0 - t / cones.ao_distance);
            a += w;
        }
        t += k * dia;
    }
    // Looked up once, after the loop: lavapipe would run a lookup in the loop at every step.
    if escaped { c += (1.0 - a) * sky_radiance(d, tan_half); }
    return Cone(c, occ);
}

// The same from one finest voxel out.
fn trace_cone(u: vec3<f32>, d: vec3<f32>, tan_half: f32) -> Cone {
    return trace_cone_from(u, d, tan_half, 1.0);
}

fn orthonormal(n: vec3<f32>) -> mat3x3<f32> {
    let s = select(-1.0, 1.0, n.z >= 0.0);
    let a = -1.0 / (s + n.z);
    let b = n.x * n.y * a;
    let t = vec3<f32>(1.0 + s * n.x * n.x * a, s * b, -s * n.x);
    let bt = vec3<f32>(b, s + n.y * n.y * a, -n.y);
    return mat3x3<f32>(t, bt, n);
}

// render/cone_set.rs's LAYOUTS and MAX_DIFFUSE_CONES (Cones.diffuse holds their product).
const LAYOUTS: u32 = 4u;
const MAX_DIFFUSE_CONES: u32 = 32u;
// The diffuse cones traced, 1 to MAX_DIFFUSE_CONES (a pipeline constant: a loop bound lavapipe
// can unroll).
override DIFFUSE_CONES: u32 = 12u;

// Which layout the sample at 2D cell c traces: the four variants over each 2x2 block, diagonal
// neighbours farthest apart in turn.
fn interleaved_layout(c: vec2<u32>) -> u32 {
    return array<u32, 4>(0u, 2u, 3u, 1u)[(c.x & 1u) + 2u * (c.y & 1u)];
}

// The cosine-weighted mean radiance arriving at x (normal n) from the diffuse cones of layout
// `variant` (below LAYOUTS), and the occlusion they met.
fn diffuse_cones(x: vec3<f32>, n: vec3<f32>, variant: u32) -> vec4<f32> {
    let u = cone_origin(x, n);
    let basis = orthonormal(n);
    // Where the cone is wider than a voxel its steps grow by a factor 1 + 2 step tan: each
    // variant starts another 1/LAYOUTS of that growth out, so the variants' samples also
    // interleave along the cones (evenly once the steps grow) and a long step does not alias with
    // the walls.
    let start = pow(1.0 + 2.0 * cones.step * cones.diffuse_tan, f32(variant) / f32(LAYOUTS));
    var sum = vec4<f32>(0.0);
    for (var k = 0u; k < DIFFUSE_CONES; k++) {
        let c = cones.diffuse[variant * MAX_DIFFUSE_CONES + k];
        let cone = trace_cone_from(u, basis * c.xyz, cones.diffuse_tan, start);
        sum += c.w * vec4<f32>(cone.radiance, cone.occlusion);
    }
    return sum;
}
