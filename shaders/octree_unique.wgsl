// Octree build, before and after the levels (svo's addition to Crassin & Green): a chunk's
// fragments are many per voxel (a voxel is met by several triangles, and conservatively by its
// neighbours'), and the flag step costs each entry of its list at every level. So the levels run
// over one fragment per voxel: `unique` keeps the first fragment of each voxel (an open-addressing
// hash table of fragment indices, keyed by the voxel's coordinates), and after the levels
// `resolve` gives every fragment the leaf node its voxel's representative found.

@group(0) @binding(0) var<storage, read> grid: GridParams;
@group(0) @binding(1) var<storage, read> frags: array<vec4<u32>>;
@group(0) @binding(2) var<storage, read_write> counters: array<atomic<u32>>;
// Fragment index + 1 of each voxel's representative, 0 where empty (cleared before each chunk).
@group(0) @binding(3) var<storage, read_write> table: array<atomic<u32>>;
// Per fragment: its voxel's index in the unique list | UNIQUE_FIRST where it is the
// representative, else the representative's fragment index.
@group(0) @binding(4) var<storage, read_write> rep: array<u32>;
// The unique list (the levels' fragment list) and the node each entry found.
@group(0) @binding(5) var<storage, read_write> unique_frags: array<vec4<u32>>;
@group(0) @binding(6) var<storage, read_write> unique_node: array<u32>;
@group(0) @binding(7) var<storage, read_write> frag_node: array<u32>;

const UNIQUE_FIRST: u32 = 0x80000000u;

// A 32-bit mix (Wellons' lowbias32) of the voxel's coordinates.
fn mix32(a: u32) -> u32 {
    var h = a;
    h ^= h >> 16u;
    h *= 0x7feb352du;
    h ^= h >> 15u;
    h *= 0x846ca68bu;
    h ^= h >> 16u;
    return h;
}

fn fragment_count() -> u32 {
    return min(atomicLoad(&counters[C_FRAGS]), grid.frag_capacity);
}

@compute @workgroup_size(256)
fn unique(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
          @builtin(local_invocation_index) lid: u32) {
    let f = linear_id(wid, nwg, lid);
    if f >= fragment_count() { return; }
    let xy = frags[f].x;
    let z = frags[f].y & 0xffffu;
    var h = mix32(xy ^ mix32(z)) & grid.hash_mask;
    // The table holds at least twice the fragments: an empty slot is always found.
    loop {
        let r = atomicCompareExchangeWeak(&table[h], 0u, f + 1u);
        if r.exchanged {
            let u = atomicAdd(&counters[C_UNIQUE], 1u);
            unique_frags[u] = frags[f];
            rep[f] = u | UNIQUE_FIRST;
            return;
        }
        if r.old_value != 0u {
            let g = r.old_value - 1u;
            if frags[g].x == xy && (frags[g].y & 0xffffu) == z {
                rep[f] = g;
                return;
            }
            h = (h + 1u) & grid.hash_mask;
        }
    }
}

@compute @workgroup_size(256)
fn resolve(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
           @builtin(local_invocation_index) lid: u32) {
    let f = linear_id(wid, nwg, lid);
    if f >= fragment_count() { return; }
    var u = rep[f];
    if (u & UNIQUE_FIRST) == 0u { u = rep[u]; }
    frag_node[f] = unique_node[u & ~UNIQUE_FIRST];
}
