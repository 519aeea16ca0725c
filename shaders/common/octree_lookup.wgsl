// Octree lookups shared by the stages that read a built octree, through the octree's bind group
// (group 2: its layout and sampler here, its bricks from binding 2) and the node pool's (group 1,
// common/nodes_read.wgsl). Sampling level d descends from the root to the node of level d - 1
// holding the point and filters its brick with the hardware trilinear sampler through
// `fetch_brick` (texel coordinates), which the including stage takes from common/brick_fetch.wgsl
// (the albedo bricks) or common/radiance_fetch.wgsl.

@group(2) @binding(0) var<storage, read> pool: BrickLayout;
@group(2) @binding(1) var trilinear: sampler;

// The brick of `child` (the tile of the level-k node holding u) sampled at u: the level k + 1
// field, hardware trilinear.
fn brick_sample(child: u32, u: vec3<f32>, k: u32) -> vec4<f32> {
    let s = f32(1u << (pool.levels - k));
    let p = (u - floor(u / s) * s) / s;
    return fetch_brick(vec3<f32>(brick_origin(child, pool)) + 0.5 + 2.0 * p);
}

// The node a lookup passed LOOKUP_CACHE_UP levels above the level it sampled, its level and its
// cell at that level: consecutive samples along a cone mostly fall in the same cell, so their
// descents start there instead of at the root. Level 0 (nothing cached) is the root.
var<private> cached_node: u32;
var<private> cached_level: u32;
var<private> cached_cell: vec3<u32>;
const LOOKUP_CACHE_UP: u32 = 3u;

// Premultiplied RGBA at u (finest-voxel units) at a level of detail: 0 = level L, blending
// linearly between levels for fractional values; clamped to 0 ..= L - 1. One descent serves both
// levels: the coarser level's brick hangs one node above the finer one's.
fn sample_lod(u: vec3<f32>, lod_in: f32) -> vec4<f32> {
    let r = f32(1u << pool.levels);
    if any(u < vec3<f32>(0.0)) || any(u >= vec3<f32>(r)) { return vec4<f32>(0.0); }
    let lod = clamp(lod_in, 0.0, f32(pool.levels - 1u));
    let d = pool.levels - u32(floor(lod));
    let f = lod - floor(lod);
    let c = vec3<u32>(u);
    var n = 0u;
    var k = 0u;
    // The descent may start below the root where the cached node holds u and lies above the
    // levels sampled (both bricks when blending).
    let deepest = select(d - 1u, d - min(d, 2u), f > 0.0);
    if cached_level > 0u && cached_level <= deepest
        && all((c >> vec3<u32>(pool.levels - cached_level)) == cached_cell) {
        n = cached_node;
        k = cached_level;
    }
    // The descent only finds the bricks; they are filtered after it, once each: lavapipe runs
    // divergent code under a mask, so a filter inside the loop cost every level it descends
    // (3.7x the diffuse pass's time).
    var coarse_tile = 0u;
    var fine_tile = 0u;
    for (; k < d; k++) {
        let w = node_get(n);
        let child = w & NODE_CHILD;
        if (w & NODE_FLAG) == 0u || child == 0u { break; }
        if k + 2u == d { coarse_tile = child; }
        if k + 1u == d {
            fine_tile = child;
            break;
        }
        n = child * 8u + octant_at(c, k, pool.levels);
        if k + 1u + LOOKUP_CACHE_UP == d {
            cached_node = n;
            cached_level = k + 1u;
            cached_cell = c >> vec3<u32>(pool.levels - cached_level);
        }
    }
    // Where the descent stops early the finer level is empty there (0) and the coarser one, when
    // blending, may still hold something.
    var coarse = vec4<f32>(0.0);
    if coarse_tile != 0u && f > 0.0 { coarse = brick_sample(coarse_tile, u, d - 2u); }
    var fine = vec4<f32>(0.0);
    if fine_tile != 0u { fine = brick_sample(fine_tile, u, d - 1u); }
    return mix(fine, coarse, f);
}
