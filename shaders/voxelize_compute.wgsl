// The compute half of the hybrid voxelizer (Rauwendaal & Bailey 2013), run before each chunk's
// raster pass: one invocation per triangle of the chunk. A triangle whose pixel footprint in its
// dominant-axis projection is at most grid.small_pixels (and whose fragment bound is at most
// LOOP_BOUND) is voxelized here, pixel by pixel, by
// the raster pass's own per-pixel code (common/voxel_fragments.wgsl), so it emits exactly the
// fragments the rasterizer would. The rest are listed for the raster pass, and counted into its
// indirect draw's vertex count: the rasterizer's cost per triangle is what small ones cannot
// amortise over their few pixels.

@group(0) @binding(4) var<storage, read_write> large: array<u32>;
// The raster pass's draw: vertex count (six a listed triangle), instances, first vertex and
// instance.
@group(0) @binding(5) var<storage, read_write> draw: array<atomic<u32>>;
// Each triangle's fragment bound (voxelize_setup.wgsl).
@group(0) @binding(6) var<storage, read> bounds: array<u32>;

// lavapipe cuts a long-running invocation's loops short: one flat triangle walked here lost
// fragments from about 9000 on (measured, tests/test_hybrid.py). So a triangle whose fragment
// bound or pixel box passes these goes to the rasterizer whatever the threshold.
const LOOP_BOUND: u32 = 2048u;
const LOOP_PIXELS: f32 = 4096.0;

@compute @workgroup_size(256)
fn voxelize_small(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                  @builtin(local_invocation_index) lid: u32) {
    let t = grid.chunk_start + linear_id(wid, nwg, lid);
    if t >= grid.chunk_end { return; }
    let tri = tris[t];
    let l = local(tri);
    let b = pixel_box(l);
    let size = max(b.zw - b.xy + vec2<f32>(1.0), vec2<f32>(0.0));
    let pixels = size.x * size.y;
    // Beyond the dilation's reach the rasterizer would miss pixels this pass walks: every
    // triangle is drawn then, as before the compute pass, so both paths stay the same.
    if pixels > min(f32(grid.small_pixels), LOOP_PIXELS) || bounds[t] > LOOP_BOUND || !within_dilation(grid.eps) {
        large[atomicAdd(&draw[0], 6u) / 6u] = t;
        return;
    }
    for (var v = b.y; v <= b.w; v += 1.0) {
        for (var u = b.x; u <= b.z; u += 1.0) {
            voxelize_pixel(tri, l, vec2<f32>(u, v));
        }
    }
}
