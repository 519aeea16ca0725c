// Writes every brick of the brick pools, a range of slabs of tiles at a time, into a staging buffer
// in the texture's layout (common/brick_block.wgsl writes each brick).

struct Slabs {
    first_tile: u32,   // first tile of the first slab of this range
    end_tile: u32,
    row_words: u32,    // texture row pitch in the buffer, in texels (256-byte aligned)
    height: u32,       // texture height in texels
    pools: u32,        // brick pools written (the renderer's radiance pools share the descent)
    pool_texels: u32,  // texels of one pool's range in the buffer
}
@group(0) @binding(6) var<storage, read> slabs: Slabs;

fn brick_pools() -> u32 { return slabs.pools; }

fn store_texel(x: vec3<u32>, v: vec4<f32>, k: u32) {
    store_texel_sum(k * slabs.pool_texels + (x.z * slabs.height + x.y) * slabs.row_words + x.x, v);
}

@compute @workgroup_size(256)
fn write_bricks(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                @builtin(local_invocation_index) lid: u32) {
    let t = slabs.first_tile + linear_id(wid, nwg, lid);
    if t < 1u || t >= slabs.end_tile { return; }
    let base = brick_origin(t, pool) - vec3<u32>(0u, 0u, 3u * (slabs.first_tile / (pool.cols * pool.rows)));
    write_brick(t, base);
}
