// Samples the octree at points: descends from the root to the node of level d - 1 holding the
// point and filters its brick with the hardware trilinear sampler (level d values). lod 0 reads
// the finest level L; a fractional lod blends the two levels around it (quadrilinear).

struct SampleParams {
    origin: vec3<f32>,
    inv_h: f32,        // finest voxels per world unit
    count: u32,
    lod: f32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> pool: BrickLayout;
@group(0) @binding(1) var<uniform> params: SampleParams;
@group(0) @binding(2) var<storage, read> nodes: array<u32>;
@group(0) @binding(3) var bricks: texture_3d<f32>;
@group(0) @binding(4) var trilinear: sampler;
@group(0) @binding(5) var<storage, read> points: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> values: array<vec4<f32>>;

// Premultiplied RGBA of level d (1 ..= L) at u, in finest-voxel units.
fn sample_level(u: vec3<f32>, d: u32) -> vec4<f32> {
    let r = f32(1u << pool.levels);
    if any(u < vec3<f32>(0.0)) || any(u >= vec3<f32>(r)) { return vec4<f32>(0.0); }
    let c = vec3<u32>(u);
    var n = 0u;
    for (var k = 0u; k < d; k++) {
        let w = nodes[n];
        let child = w & NODE_CHILD;
        if (w & NODE_FLAG) == 0u || child == 0u { return vec4<f32>(0.0); }
        if k == d - 1u {
            // n is the node of level d - 1 holding u; its child tile's brick covers its cube.
            let s = f32(1u << (pool.levels - k));
            let p = (u - floor(u / s) * s) / s;
            let dims = vec3<f32>(textureDimensions(bricks));
            let tc = vec3<f32>(brick_origin(child, pool)) + 0.5 + 2.0 * p;
            return textureSampleLevel(bricks, trilinear, tc / dims, 0.0);
        }
        n = child * 8u + octant_at(c, k, pool.levels);
    }
    return vec4<f32>(0.0);
}

@compute @workgroup_size(256)
fn sample(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
          @builtin(local_invocation_index) lid: u32) {
    let i = linear_id(wid, nwg, lid);
    if i >= params.count { return; }
    let u = (points[i].xyz - params.origin) * params.inv_h;
    let lod = clamp(params.lod, 0.0, f32(pool.levels - 1u));
    let d = pool.levels - u32(floor(lod));
    let f = lod - floor(lod);
    var v = sample_level(u, d);
    if f > 0.0 { v = mix(v, sample_level(u, d - 1u), f); }
    values[i] = v;
}
