// Lists the node tiles by the level of their parent node (a counting sort in three passes), so
// that the MIP-map can run level by level from the bottom with indirect dispatches.
// info: [0..16) tiles per level, [16..32) first list entry per level, [32..48) scatter cursors.

@group(0) @binding(0) var<storage, read> pool: BrickLayout;
@group(0) @binding(1) var<storage, read> tile_meta: array<vec2<u32>>;
@group(0) @binding(2) var<storage, read_write> info: array<atomic<u32>, 48>;
@group(0) @binding(3) var<storage, read_write> level_tiles: array<u32>;
@group(0) @binding(4) var<storage, read_write> args: array<u32>;

var<workgroup> local_count: array<atomic<u32>, 16>;
var<workgroup> local_base: array<u32, 16>;

fn tile_level(t: u32) -> u32 {
    return min(tile_meta_level(tile_meta[t]), 15u);
}

@compute @workgroup_size(256)
fn count(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
         @builtin(local_invocation_index) lid: u32) {
    let t = linear_id(wid, nwg, lid);
    if lid < 16u { atomicStore(&local_count[lid], 0u); }
    workgroupBarrier();
    if t >= 1u && t < pool.count { atomicAdd(&local_count[tile_level(t)], 1u); }
    workgroupBarrier();
    if lid < 16u {
        let n = atomicLoad(&local_count[lid]);
        if n > 0u { atomicAdd(&info[lid], n); }
    }
}

@compute @workgroup_size(1)
fn offsets() {
    var sum = 0u;
    for (var l = 0u; l < 16u; l++) {
        let n = atomicLoad(&info[l]);
        atomicStore(&info[16u + l], sum);
        atomicStore(&info[32u + l], sum);
        sum += n;
        let a = dispatch_args(n);
        args[l * 4u] = a.x;
        args[l * 4u + 1u] = a.y;
        args[l * 4u + 2u] = a.z;
    }
}

@compute @workgroup_size(256)
fn scatter(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
           @builtin(local_invocation_index) lid: u32) {
    let t = linear_id(wid, nwg, lid);
    if lid < 16u { atomicStore(&local_count[lid], 0u); }
    workgroupBarrier();
    let live = t >= 1u && t < pool.count;
    var l = 0u;
    var slot = 0u;
    if live {
        l = tile_level(t);
        slot = atomicAdd(&local_count[l], 1u);
    }
    workgroupBarrier();
    if lid < 16u {
        let n = atomicLoad(&local_count[lid]);
        if n > 0u { local_base[lid] = atomicAdd(&info[32u + lid], n); }
    }
    workgroupBarrier();
    if live { level_tiles[local_base[l] + slot] = t; }
}
