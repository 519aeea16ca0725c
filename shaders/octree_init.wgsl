// Octree build, step 3 of 3 at each level: clears the node words of the tiles the create step
// allocated (pools are reused across builds, so new tiles may hold old words).

@group(0) @binding(0) var<storage, read> grid: GridParams;
@group(0) @binding(2) var<storage, read_write> counters: array<atomic<u32>>;

@compute @workgroup_size(256)
fn init(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = linear_id(wid, nwg, lid);
    let start = atomicLoad(&counters[C_TILES_BEFORE]);
    let end = min(atomicLoad(&counters[C_NODE_TILES]), grid.node_capacity);
    // Eight invocations a tile, one word each.
    let w = start * 8u + i;
    if w >= end * 8u { return; }
    node_set(w, 0u);
}
