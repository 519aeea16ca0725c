// Merges the fragments of a chunk into their voxels (the index the finest octree level holds):
// integer atomic sums of colour, normal (10-bit fixed point) and count, and the union of coverage
// masks, so averages are exact. `compact_touched` then writes the colour and normal of the voxels
// the chunk touched into separate buffers (an update in place's: the other voxels keep theirs).

@group(0) @binding(0) var<storage, read> grid: GridParams;
@group(0) @binding(1) var<storage, read> frags: array<vec4<u32>>;
@group(0) @binding(2) var<storage, read> frag_node: array<u32>;
@group(0) @binding(4) var<storage, read_write> counters: array<atomic<u32>>;
@group(0) @binding(5) var<storage, read_write> acc_r: array<atomic<u32>>;
@group(0) @binding(6) var<storage, read_write> acc_g: array<atomic<u32>>;
@group(0) @binding(7) var<storage, read_write> acc_b: array<atomic<u32>>;
@group(0) @binding(8) var<storage, read_write> acc_a: array<atomic<u32>>;
@group(0) @binding(9) var<storage, read_write> acc_nx: array<atomic<u32>>;
@group(0) @binding(10) var<storage, read_write> acc_ny: array<atomic<u32>>;
@group(0) @binding(11) var<storage, read_write> acc_nz: array<atomic<u32>>;
// count << 4 | coverage mask
@group(0) @binding(12) var<storage, read_write> acc_count: array<atomic<u32>>;
@group(0) @binding(13) var<storage, read_write> out_color: array<u32>;
@group(0) @binding(14) var<storage, read_write> out_nx: array<f32>;
@group(0) @binding(15) var<storage, read_write> out_ny: array<f32>;
@group(0) @binding(16) var<storage, read_write> out_nz: array<f32>;
// A batch's fragments per mesh (grid.batched).
@group(0) @binding(17) var<storage, read_write> slot_frags: array<atomic<u32>>;

fn fragment_voxel(f: u32) -> u32 {
    return node_get(frag_node[f]) & NODE_CHILD;
}

@compute @workgroup_size(256)
fn merge(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
         @builtin(local_invocation_index) lid: u32) {
    let f = linear_id(wid, nwg, lid);
    if f >= min(atomicLoad(&counters[C_FRAGS]), grid.frag_capacity) { return; }
    let fr = frags[f];
    let s = fragment_voxel(f);
    let rgba = (vec4<u32>(fr.z) >> vec4<u32>(0u, 8u, 16u, 24u)) & vec4<u32>(0xffu);
    atomicAdd(&acc_r[s], rgba.x);
    atomicAdd(&acc_g[s], rgba.y);
    atomicAdd(&acc_b[s], rgba.z);
    atomicAdd(&acc_a[s], rgba.w);
    let n = unpack_normal_fixed(fr.w);
    atomicAdd(&acc_nx[s], bitcast<u32>(n.x));
    atomicAdd(&acc_ny[s], bitcast<u32>(n.y));
    atomicAdd(&acc_nz[s], bitcast<u32>(n.z));
    atomicAdd(&acc_count[s], 16u);
    atomicOr(&acc_count[s], (fr.y >> 16u) & 0xfu);
    if grid.batched != 0u { atomicAdd(&slot_frags[slot_of(unpack_coords(fr), grid.slot_bits, grid.slot_scale)], 1u); }
}

// After the chunk's merge: each fragment's voxel from its sums so far (a voxel that a later chunk
// touches again is written again, from all of its sums, then).
@compute @workgroup_size(256)
fn compact_touched(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                   @builtin(local_invocation_index) lid: u32) {
    let f = linear_id(wid, nwg, lid);
    if f >= min(atomicLoad(&counters[C_FRAGS]), grid.frag_capacity) { return; }
    let s = fragment_voxel(f);
    let sum = vec4<u32>(atomicLoad(&acc_r[s]), atomicLoad(&acc_g[s]), atomicLoad(&acc_b[s]), atomicLoad(&acc_a[s]));
    out_color[s] = mean_color(sum, atomicLoad(&acc_count[s]));
    let n = mean_normal(vec3<u32>(atomicLoad(&acc_nx[s]), atomicLoad(&acc_ny[s]), atomicLoad(&acc_nz[s])));
    out_nx[s] = n.x;
    out_ny[s] = n.y;
    out_nz[s] = n.z;
}
