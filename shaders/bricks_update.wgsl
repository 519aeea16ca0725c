// Rewrites, in place, the bricks of the tiles a dynamic update listed (octree_levels.wgsl's
// `scatter_dirty`: every level's list, in one dispatch) through the brick texture bound as
// storage; every other brick keeps its texels. common/brick_block.wgsl writes each brick, exactly
// as bricks_write.wgsl does (the same sums; the texture's unorm conversion rounds to nearest).

@group(0) @binding(4) var<storage, read> info: array<u32, 48>;
@group(0) @binding(5) var<storage, read> level_tiles: array<u32>;
@group(0) @binding(6) var bricks_out: texture_storage_3d<rgba8unorm, write>;

fn brick_pools() -> u32 { return 1u; }

fn store_texel(x: vec3<u32>, v: vec4<f32>, k: u32) {
    textureStore(bricks_out, x, v * 0.125);
}

@compute @workgroup_size(256)
fn update_bricks(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                 @builtin(local_invocation_index) lid: u32) {
    let i = linear_id(wid, nwg, lid);
    // Every level's list, end to end: the last level's offset plus its count.
    if i >= info[31] + info[15] { return; }
    let t = level_tiles[i];
    write_brick(t, brick_origin(t, pool));
}
