// Lists the node tiles by the level of their parent node (a counting sort in three passes), so
// that the MIP-map can run level by level from the bottom with indirect dispatches.
// info: [0..16) tiles per level, [16..32) first list entry per level, [32..48) scatter cursors.
// `count_dirty` and `scatter_dirty` also list, apart, the tiles a dynamic update may change (below).

@group(0) @binding(0) var<storage, read> pool: BrickLayout;
@group(0) @binding(1) var<storage, read> tile_meta: array<vec2<u32>>;
@group(0) @binding(2) var<storage, read_write> info: array<atomic<u32>, 48>;
@group(0) @binding(3) var<storage, read_write> level_tiles: array<u32>;
@group(0) @binding(4) var<storage, read_write> args: array<u32>;
// Boxes of finest voxels [lo, hi) where the leaves changed (a dynamic update's parts, where they
// were and where they are).
struct Region {
    lo: vec4<u32>,
    hi: vec4<u32>,
}
const MAX_REGIONS: u32 = 64u;
struct Regions {
    count: vec4<u32>,    // x: boxes in use
    boxes: array<Region, MAX_REGIONS>,
}
@group(0) @binding(5) var<storage, read> regions: Regions;
// Each tile's test, made once by count_dirty for scatter_dirty (1: listed), and the lists of
// the tiles it marks (as info and level_tiles).
@group(0) @binding(6) var<storage, read_write> marks: array<u32>;
@group(0) @binding(7) var<storage, read_write> dirty_info: array<atomic<u32>, 48>;
@group(0) @binding(8) var<storage, read_write> dirty_tiles: array<u32>;

var<workgroup> local_count: array<atomic<u32>, 32>;
var<workgroup> local_base: array<u32, 32>;

fn tile_level(t: u32) -> u32 {
    return min(tile_meta_level(tile_meta[t]), 15u);
}

// Whether tile t's brick reads a node over a changed leaf: its 4x4x4 child values (level l + 1,
// from 2p - 1 to 2p + 2 about its parent p) cover finest voxels [(2p - 1) 2^s, (2p + 3) 2^s),
// s = levels - l - 1. That holds every tile whose value (its parent's) changes too.
fn dirty(t: u32) -> bool {
    let m = tile_meta[t];
    let l = tile_meta_level(m);
    let s = pool.levels - min(l + 1u, pool.levels);
    let p = vec3<i32>(tile_meta_coords(m));
    let lo = (2 * p - vec3<i32>(1)) << vec3<u32>(s);
    let hi = (2 * p + vec3<i32>(3)) << vec3<u32>(s);
    var hit = false;
    for (var r = 0u; r < regions.count.x; r++) {
        let b = regions.boxes[r];
        hit = hit || (all(lo < vec3<i32>(b.hi.xyz)) && all(hi > vec3<i32>(b.lo.xyz)));
    }
    return hit;
}

// Counts tile t by level where `live` (into info) and where `marked` (into dirty_info): local
// counters 0..16 and 16..32, one workgroup's sums added at once.
fn count_if(t: u32, live: bool, marked: bool, lid: u32) {
    if lid < 32u { atomicStore(&local_count[lid], 0u); }
    workgroupBarrier();
    let l = select(0u, tile_level(t), live);
    if live { atomicAdd(&local_count[l], 1u); }
    if marked { atomicAdd(&local_count[16u + l], 1u); }
    workgroupBarrier();
    if lid < 16u {
        let n = atomicLoad(&local_count[lid]);
        if n > 0u { atomicAdd(&info[lid], n); }
    } else if lid < 32u {
        let n = atomicLoad(&local_count[lid]);
        if n > 0u { atomicAdd(&dirty_info[lid - 16u], n); }
    }
}

@compute @workgroup_size(256)
fn count(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
         @builtin(local_invocation_index) lid: u32) {
    let t = linear_id(wid, nwg, lid);
    count_if(t, t >= 1u && t < pool.count, false, lid);
}

// Every tile, and the tiles an update redoes (marked for scatter_dirty).
@compute @workgroup_size(256)
fn count_dirty(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
               @builtin(local_invocation_index) lid: u32) {
    let t = linear_id(wid, nwg, lid);
    let live = t >= 1u && t < pool.count;
    var marked = false;
    if live {
        marked = dirty(t);
        marks[t] = u32(marked);
    }
    count_if(t, live, marked, lid);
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
    // All levels' entries at once (bricks_update.wgsl).
    let a = dispatch_args(sum);
    args[64] = a.x;
    args[65] = a.y;
    args[66] = a.z;
}

// Lists tile t in level_tiles where `live` and in dirty_tiles where `marked` (info's and
// dirty_info's cursors).
fn scatter_if(t: u32, live: bool, marked: bool, lid: u32) {
    if lid < 32u { atomicStore(&local_count[lid], 0u); }
    workgroupBarrier();
    let l = select(0u, tile_level(t), live);
    var slot = 0u;
    var dirty_slot = 0u;
    if live { slot = atomicAdd(&local_count[l], 1u); }
    if marked { dirty_slot = atomicAdd(&local_count[16u + l], 1u); }
    workgroupBarrier();
    if lid < 16u {
        let n = atomicLoad(&local_count[lid]);
        if n > 0u { local_base[lid] = atomicAdd(&info[32u + lid], n); }
    } else if lid < 32u {
        let n = atomicLoad(&local_count[lid]);
        if n > 0u { local_base[lid] = atomicAdd(&dirty_info[32u + lid - 16u], n); }
    }
    workgroupBarrier();
    if live { level_tiles[local_base[l] + slot] = t; }
    if marked { dirty_tiles[local_base[16u + l] + dirty_slot] = t; }
}

@compute @workgroup_size(256)
fn scatter(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
           @builtin(local_invocation_index) lid: u32) {
    let t = linear_id(wid, nwg, lid);
    scatter_if(t, t >= 1u && t < pool.count, false, lid);
}

@compute @workgroup_size(256)
fn scatter_dirty(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                 @builtin(local_invocation_index) lid: u32) {
    let t = linear_id(wid, nwg, lid);
    let live = t >= 1u && t < pool.count;
    scatter_if(t, live, live && marks[min(t, pool.count - 1u)] != 0u, lid);
}
