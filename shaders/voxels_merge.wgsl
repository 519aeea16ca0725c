// Merges the fragments of a chunk into their voxels (the index the finest octree level holds):
// integer atomic sums of colour, normal (10-bit fixed point) and count, and the union of coverage
// masks, so averages are exact.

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

@compute @workgroup_size(256)
fn merge(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
         @builtin(local_invocation_index) lid: u32) {
    let f = linear_id(wid, nwg, lid);
    if f >= min(atomicLoad(&counters[C_FRAGS]), grid.frag_capacity) { return; }
    let fr = frags[f];
    let s = node_get(frag_node[f]) & NODE_CHILD;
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
}
