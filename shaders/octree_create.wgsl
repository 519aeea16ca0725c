// Octree build, step 2 of 3 at each level: every node flagged by this level's flag step gets a
// 2x2x2 child tile from the atomic allocator (and the tile's metadata: the node's coordinates and
// level), or, at the finest level, its voxel's index in the voxel store. A node that finds the pool
// full is unflagged again and the overflow flag set: the chunk is re-run after the pool grows.

@group(0) @binding(0) var<storage, read> grid: GridParams;
@group(0) @binding(1) var<storage, read> level: vec4<u32>;
@group(0) @binding(2) var<storage, read> frags: array<vec4<u32>>;
@group(0) @binding(4) var<storage, read_write> counters: array<atomic<u32>>;
@group(0) @binding(5) var<storage, read> flagged: array<vec2<u32>>;
@group(0) @binding(6) var<storage, read_write> tile_meta: array<vec2<u32>>;
@group(0) @binding(7) var<storage, read_write> voxel_xy: array<u32>;
@group(0) @binding(8) var<storage, read_write> voxel_z: array<u32>;

@compute @workgroup_size(256)
fn create(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
          @builtin(local_invocation_index) lid: u32) {
    let k = linear_id(wid, nwg, lid);
    if k >= min(atomicLoad(&counters[C_FLAGGED]), grid.list_capacity) { return; }
    let e = flagged[k];
    let n = e.x;
    let c = unpack_coords(frags[e.y]);
    let lvl = level.x;
    if lvl == grid.levels {
        let id = atomicAdd(&counters[C_VOXELS], 1u);
        if id < grid.voxel_capacity {
            voxel_xy[id] = c.x | (c.y << 16u);
            voxel_z[id] = c.z;
            node_or(n, id);
        } else {
            node_and(n, ~NODE_FLAG);
            atomicOr(&counters[C_FLAGS], FLAG_VOXEL_OVERFLOW);
        }
        return;
    }
    let t = atomicAdd(&counters[C_NODE_TILES], 1u);
    if t < grid.node_capacity {
        tile_meta[t] = pack_tile_meta(c >> vec3<u32>(grid.levels - lvl), lvl);
        node_or(n, t);
    } else {
        node_and(n, ~NODE_FLAG);
        atomicOr(&counters[C_FLAGS], FLAG_NODE_OVERFLOW);
    }
}
