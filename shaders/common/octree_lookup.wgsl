// Octree lookups shared by the stages that read a built octree: its layout, brick pool and sampler
// at bindings 12-14 (the node pool at 16-19, common/nodes_read.wgsl). Sampling descends from the
// root to the node of level d - 1 holding the point and filters its brick with the hardware
// trilinear sampler.

@group(0) @binding(12) var<uniform> pool: BrickLayout;
@group(0) @binding(13) var bricks: texture_3d<f32>;
@group(0) @binding(14) var trilinear: sampler;

// Premultiplied RGBA of level d (1 ..= L) at u, in finest-voxel units.
fn sample_level(u: vec3<f32>, d: u32) -> vec4<f32> {
    let r = f32(1u << pool.levels);
    if any(u < vec3<f32>(0.0)) || any(u >= vec3<f32>(r)) { return vec4<f32>(0.0); }
    let c = vec3<u32>(u);
    var n = 0u;
    for (var k = 0u; k < d; k++) {
        let w = node_get(n);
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

// Premultiplied RGBA at u (finest-voxel units) at a level of detail: 0 = level L, blending
// linearly between levels for fractional values; clamped to 0 ..= L - 1.
fn sample_lod(u: vec3<f32>, lod_in: f32) -> vec4<f32> {
    let lod = clamp(lod_in, 0.0, f32(pool.levels - 1u));
    let d = pool.levels - u32(floor(lod));
    let f = lod - floor(lod);
    var v = sample_level(u, d);
    if f > 0.0 { v = mix(v, sample_level(u, d - 1u), f); }
    return v;
}
