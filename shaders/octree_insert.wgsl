// Inserts the fragment list into the sparse octree, one level per dispatch, top-down as in
// Crassin & Green: each fragment descends one level through the child pointer written by the
// previous dispatch, flags its node and, if it is the first to reach a node that has no children
// yet, allocates the node's 2x2x2 child tile from an atomic allocator. At the finest level
// (L, the voxels) the first visitor allocates the voxel's index in the voxel store instead.
// The tree persists across chunks: a node subdivided earlier keeps its tile.

@group(0) @binding(0) var<uniform> grid: GridParams;
@group(0) @binding(1) var<uniform> level: vec4<u32>;   // x: level of this dispatch
@group(0) @binding(2) var<storage, read> frags: array<vec4<u32>>;
@group(0) @binding(3) var<storage, read_write> frag_node: array<u32>;
@group(0) @binding(4) var<storage, read_write> nodes: array<atomic<u32>>;
@group(0) @binding(5) var<storage, read_write> voxel_xy: array<u32>;
@group(0) @binding(6) var<storage, read_write> counters: array<atomic<u32>>;
@group(0) @binding(7) var<storage, read_write> voxel_z: array<u32>;

fn fragment_count() -> u32 {
    return min(atomicLoad(&counters[C_FRAGS]), grid.frag_capacity);
}

// Octant of c among the children of its node at `lvl` (children at level lvl + 1; L = voxels).
fn octant(c: vec3<u32>, lvl: u32) -> u32 {
    let s = grid.levels - 1u - lvl;
    return ((c.x >> s) & 1u) | (((c.y >> s) & 1u) << 1u) | (((c.z >> s) & 1u) << 2u);
}

@compute @workgroup_size(256)
fn insert_level(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                @builtin(local_invocation_index) lid: u32) {
    let f = linear_id(wid, nwg, lid);
    if f >= fragment_count() { return; }
    let c = unpack_coords(frags[f]);
    let lvl = level.x;
    var n = 0u;
    if lvl > 0u {
        let child = atomicLoad(&nodes[frag_node[f]]) & NODE_CHILD;
        if child == 0u {
            // The parent's tile could not be allocated: the pool overflowed, the chunk is re-run.
            atomicOr(&counters[C_FLAGS], FLAG_NODE_OVERFLOW);
            return;
        }
        n = child * 8u + octant(c, lvl - 1u);
    }
    frag_node[f] = n;
    // Most fragments find their node already flagged: a plain load spares the contended write.
    if (atomicLoad(&nodes[n]) & NODE_FLAG) != 0u { return; }
    let old = atomicOr(&nodes[n], NODE_FLAG);
    if (old & NODE_FLAG) != 0u { return; }
    // First visitor: allocate the voxel, or the node's child tile.
    if lvl == grid.levels {
        let id = atomicAdd(&counters[C_VOXELS], 1u);
        if id < grid.voxel_capacity {
            voxel_xy[id] = c.x | (c.y << 16u);
            voxel_z[id] = c.z;
            atomicOr(&nodes[n], id);
        } else {
            atomicAnd(&nodes[n], ~NODE_FLAG);
            atomicOr(&counters[C_FLAGS], FLAG_VOXEL_OVERFLOW);
        }
        return;
    }
    if (old & NODE_CHILD) != 0u { return; }
    let t = atomicAdd(&counters[C_NODE_TILES], 1u);
    if t < grid.node_capacity {
        atomicOr(&nodes[n], t);
    } else {
        atomicAnd(&nodes[n], ~NODE_FLAG);
        atomicOr(&counters[C_FLAGS], FLAG_NODE_OVERFLOW);
    }
}
