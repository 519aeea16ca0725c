// Ray-casts the octree for a quick look: one primary ray per pixel walks the node pool, skipping
// each empty node's whole cube, to the first occupied leaf (or node of `cam.level`, drawn as its
// cube with its MIP-mapped value). Shading: the leaf's colour from the
// brick pool (lod 0, un-premultiplied), its normal from its node word (turned towards the viewer:
// thin surfaces are seen from both sides; the entry face where the voxel has none), one
// directional light with a shadow ray, and a sky term.

struct Camera {
    eye: vec3<f32>,        // in finest-voxel units
    tan_half_fov: f32,
    forward: vec3<f32>,
    aspect: f32,
    right: vec3<f32>,
    width: u32,
    up: vec3<f32>,
    height: u32,
    light: vec3<f32>,      // towards the light
    level: u32,            // the level whose occupied nodes are drawn (pool.levels: the leaves)
}

@group(0) @binding(0) var<storage, read> cam: Camera;
@group(0) @binding(1) var<storage, read_write> image: array<vec4<f32>>;

const MAX_STEPS: u32 = 2048u;
const BACKGROUND_TOP: vec3<f32> = vec3<f32>(0.32, 0.36, 0.42);
const BACKGROUND_BOTTOM: vec3<f32> = vec3<f32>(0.08, 0.085, 0.1);

fn safe_inv(d: vec3<f32>) -> vec3<f32> {
    return 1.0 / select(d, vec3<f32>(1e-20), abs(d) < vec3<f32>(1e-20));
}

struct Hit {
    voxel: vec3<f32>,  // the node's cube: its lowest corner and edge, in finest voxels
    size: f32,
    t: f32,          // negative: no node
    word: u32,       // the node's word
}

// The first occupied node of cam.level along o + t d.
fn trace_level(o: vec3<f32>, d: vec3<f32>) -> Hit {
    let levels = pool.levels;
    let level = min(cam.level, levels);
    let r = f32(1u << levels);
    let inv = safe_inv(d);
    let ta = (vec3<f32>(0.0) - o) * inv;
    let tb = (vec3<f32>(r) - o) * inv;
    let t0 = max(max(min(ta.x, tb.x), min(ta.y, tb.y)), max(min(ta.z, tb.z), 0.0));
    let t1 = min(min(max(ta.x, tb.x), max(ta.y, tb.y)), max(ta.z, tb.z));
    var t = t0;
    for (var step = 0u; step < MAX_STEPS; step++) {
        if t > t1 { break; }
        let p = clamp(o + d * t, vec3<f32>(0.0), vec3<f32>(r - 1e-3));
        let c = vec3<u32>(p);
        // descend() walks a grid of 2^level cells: c in that level's cells.
        let stop = descend(c >> vec3<u32>(levels - level), level);
        let k = stop.y;
        let s = f32(1u << (levels - k));
        let lo = floor(p / s) * s;
        if k == level && (stop.z & NODE_FLAG) != 0u { return Hit(lo, s, t, stop.z); }
        // Empty node of level k: jump to where the ray leaves its cube.
        let exits = (lo + select(vec3<f32>(0.0), vec3<f32>(s), d > vec3<f32>(0.0)) - o) * inv;
        t = max(min(min(exits.x, exits.y), exits.z), t) + 1e-3;
    }
    return Hit(vec3<f32>(0.0), 0.0, -1.0, 0u);
}

@compute @workgroup_size(256)
fn raycast(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
           @builtin(local_invocation_index) lid: u32) {
    let i = linear_id(wid, nwg, lid);
    if i >= cam.width * cam.height { return; }
    let px = vec2<f32>(f32(i % cam.width) + 0.5, f32(i / cam.width) + 0.5);
    let ndc = vec2<f32>(px.x / f32(cam.width) * 2.0 - 1.0, 1.0 - px.y / f32(cam.height) * 2.0);
    let d = normalize(cam.forward + cam.right * (ndc.x * cam.tan_half_fov * cam.aspect)
                      + cam.up * (ndc.y * cam.tan_half_fov));
    let hit = trace_level(cam.eye, d);
    if hit.t < 0.0 {
        image[i] = vec4<f32>(mix(BACKGROUND_BOTTOM, BACKGROUND_TOP, 0.5 + 0.5 * ndc.y), 0.0);
        return;
    }
    let c = hit.voxel;
    let centre = c + vec3<f32>(0.5 * hit.size);
    let value = sample_lod(centre, f32(pool.levels - min(cam.level, pool.levels)));
    let albedo = value.rgb / max(value.a, 1e-4);
    // The face the ray entered through.
    let inv = safe_inv(d);
    let tn = min((c - cam.eye) * inv, (c + vec3<f32>(hit.size) - cam.eye) * inv);
    var face = vec3<f32>(0.0);
    if tn.x >= tn.y && tn.x >= tn.z { face.x = -sign(d.x); }
    else if tn.y >= tn.z { face.y = -sign(d.y); }
    else { face.z = -sign(d.z); }
    // A leaf's word holds its normal; an interior node's its children.
    var n = face;
    if cam.level >= pool.levels { n = decode_normal(hit.word); }
    if dot(n, n) < 0.5 { n = face; }
    if dot(n, d) > 0.0 { n = -n; }
    var diffuse = max(dot(n, cam.light), 0.0);
    // Shadow: a second ray towards the light, from just off the surface.
    if diffuse > 0.0 && trace_level(centre + n * (0.5 * hit.size + 1.25), cam.light).t >= 0.0 { diffuse = 0.0; }
    let sky = 0.5 + 0.5 * n.y;
    let shade = 0.75 * diffuse + 0.3 * sky;
    image[i] = vec4<f32>(albedo * shade, 1.0);
}
