// Octree build, step 1 of 3 at each level (Crassin & Green): every voxel fragment (one per voxel
// of the chunk: octree_unique.wgsl) descends one
// level through the child pointer written by the previous level's create step and flags the node
// it falls into. The first fragment to flag a node appends it to the create list.
// The tree persists across chunks: a node flagged earlier keeps its children and is not listed.

@group(0) @binding(0) var<storage, read> grid: GridParams;
@group(0) @binding(1) var<storage, read> level: vec4<u32>;   // x: the level being flagged
@group(0) @binding(2) var<storage, read> frags: array<vec4<u32>>;
@group(0) @binding(3) var<storage, read_write> frag_node: array<u32>;
@group(0) @binding(5) var<storage, read_write> counters: array<atomic<u32>>;
@group(0) @binding(6) var<storage, read_write> flagged: array<vec2<u32>>;  // (node, fragment)

@compute @workgroup_size(256)
fn flag(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let f = linear_id(wid, nwg, lid);
    if f >= min(atomicLoad(&counters[C_UNIQUE]), grid.frag_capacity) { return; }
    let lvl = level.x;
    var n = 0u;
    if lvl > 0u {
        let child = node_load(frag_node[f]) & NODE_CHILD;
        if child == 0u {
            // The parent's tile could not be allocated: the pool overflowed, the chunk is re-run.
            atomicOr(&counters[C_FLAGS], FLAG_NODE_OVERFLOW);
            return;
        }
        n = child * 8u + octant_at(unpack_coords(frags[f]), lvl - 1u, grid.levels);
    }
    frag_node[f] = n;
    // Most fragments find their node already flagged: a plain load spares the contended write.
    if (node_load(n) & NODE_FLAG) != 0u { return; }
    let old = node_or(n, NODE_FLAG);
    if (old & NODE_FLAG) != 0u { return; }
    let k = atomicAdd(&counters[C_FLAGGED], 1u);
    if k < grid.list_capacity {
        flagged[k] = vec2<u32>(n, f);
    } else {
        node_and(n, ~NODE_FLAG);
        atomicOr(&counters[C_FLAGS], FLAG_VOXEL_OVERFLOW);
    }
}
