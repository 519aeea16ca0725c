// Replaces each leaf's node word (its voxel index, which only the build needs) with the voxel's
// mean normal, octahedral-encoded (common/octree.wgsl), so the octree keeps normals at no cost;
// where the renderer asked for them (a leaf_color array of a word per node), the voxels' colours
// are copied out by node word too. `leaf_normals` does it in place over a build's copy of the
// pool; an update in place (build/update.rs) stages the words of the tiles it redoes from the
// build's pool (`stage_words`) and then writes them into the octree's (`apply_words`).

@group(0) @binding(0) var<storage, read> pool: BrickLayout;
@group(0) @binding(2) var<storage, read> tile_meta: array<vec2<u32>>;
@group(0) @binding(3) var<storage, read> normal_x: array<f32>;
@group(0) @binding(4) var<storage, read> normal_y: array<f32>;
@group(0) @binding(5) var<storage, read> normal_z: array<f32>;
@group(0) @binding(6) var<storage, read> voxel_color: array<u32>;
@group(0) @binding(7) var<storage, read_write> leaf_color: array<u32>;
// An update's tiles (octree_levels.wgsl's dirty lists, every level end to end) and their words.
@group(0) @binding(8) var<storage, read> info: array<u32, 48>;
@group(0) @binding(9) var<storage, read> level_tiles: array<u32>;
@group(0) @binding(10) var<storage, read_write> staged: array<u32>;

fn is_leaf_tile(t: u32) -> bool {
    return tile_meta_level(tile_meta[t]) == pool.levels - 1u;
}

// The finished word of node n, a leaf's (word w in the pool), its colour copied out where kept.
fn leaf_word(n: u32, w: u32, keep: bool) -> u32 {
    if keep { leaf_color[n] = select(0u, voxel_color[w & NODE_CHILD], (w & NODE_FLAG) != 0u); }
    if (w & NODE_FLAG) == 0u { return w; }
    let id = w & NODE_CHILD;
    return NODE_FLAG | encode_normal(vec3<f32>(normal_x[id], normal_y[id], normal_z[id]));
}

@compute @workgroup_size(256)
fn leaf_normals(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                @builtin(local_invocation_index) lid: u32) {
    let t = linear_id(wid, nwg, lid);
    if t < 1u || t >= pool.count || !is_leaf_tile(t) { return; }
    let keep = arrayLength(&leaf_color) >= pool.count * 8u;
    for (var o = 0u; o < 8u; o++) {
        let w = node_get(t * 8u + o);
        let v = leaf_word(t * 8u + o, w, keep);
        if (w & NODE_FLAG) != 0u { node_set(t * 8u + o, v); }
    }
}

// Entries of the update's lists: the last level's offset plus its count.
fn listed() -> u32 {
    return info[31] + info[15];
}

// Group 1: the build's pool (read).
@compute @workgroup_size(256)
fn stage_words(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
               @builtin(local_invocation_index) lid: u32) {
    let i = linear_id(wid, nwg, lid);
    if i >= listed() { return; }
    let t = level_tiles[i];
    let leaf = is_leaf_tile(t);
    let keep = arrayLength(&leaf_color) >= pool.count * 8u;
    for (var o = 0u; o < 8u; o++) {
        var w = node_get(t * 8u + o);
        if leaf { w = leaf_word(t * 8u + o, w, keep); }
        staged[i * 8u + o] = w;
    }
}

// Group 1: the octree's pool (written).
@compute @workgroup_size(256)
fn apply_words(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
               @builtin(local_invocation_index) lid: u32) {
    let i = linear_id(wid, nwg, lid);
    if i >= listed() { return; }
    let t = level_tiles[i];
    for (var o = 0u; o < 8u; o++) { node_set(t * 8u + o, staged[i * 8u + o]); }
}
