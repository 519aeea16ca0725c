// Writes one entry per occupied leaf voxel of a range of leaf slots: coordinates, mean colour
// (rounded), normalised mean normal, coverage (fraction of the 4 MSAA sample positions covered).

@group(0) @binding(0) var<uniform> grid: GridParams;
@group(0) @binding(1) var<storage, read> leaf_origin: array<vec2<u32>>;
@group(0) @binding(2) var<storage, read_write> counters: array<atomic<u32>>;
@group(0) @binding(3) var<storage, read> acc_r: array<u32>;
@group(0) @binding(4) var<storage, read> acc_g: array<u32>;
@group(0) @binding(5) var<storage, read> acc_b: array<u32>;
@group(0) @binding(6) var<storage, read> acc_a: array<u32>;
@group(0) @binding(7) var<storage, read> acc_nx: array<u32>;
@group(0) @binding(8) var<storage, read> acc_ny: array<u32>;
@group(0) @binding(9) var<storage, read> acc_nz: array<u32>;
@group(0) @binding(10) var<storage, read> acc_count: array<u32>;
@group(0) @binding(11) var<storage, read_write> out_coords: array<u32>;
@group(0) @binding(12) var<storage, read_write> out_color: array<u32>;
@group(0) @binding(13) var<storage, read_write> out_normal: array<f32>;
@group(0) @binding(14) var<storage, read_write> out_coverage: array<f32>;

@compute @workgroup_size(256)
fn compact(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
           @builtin(local_invocation_index) lid: u32) {
    let i = linear_id(wid, nwg, lid);
    if i >= grid.slot_count { return; }
    let s = grid.slot_offset + i;
    let cm = acc_count[s];
    let count = cm >> 4u;
    if count == 0u { return; }
    let o = atomicAdd(&counters[C_OUT], 1u);
    let org = leaf_origin[s / 8u];
    let oct = s % 8u;
    out_coords[3u * o] = (org.x & 0xffffu) + (oct & 1u);
    out_coords[3u * o + 1u] = (org.x >> 16u) + ((oct >> 1u) & 1u);
    out_coords[3u * o + 2u] = org.y + (oct >> 2u);
    let sum = vec4<u32>(acc_r[s], acc_g[s], acc_b[s], acc_a[s]);
    let mean = min((sum + vec4<u32>(count / 2u)) / count, vec4<u32>(255u));
    out_color[o] = mean.x | (mean.y << 8u) | (mean.z << 16u) | (mean.w << 24u);
    let nsum = vec3<f32>(vec3<i32>(bitcast<i32>(acc_nx[s]), bitcast<i32>(acc_ny[s]), bitcast<i32>(acc_nz[s])));
    let len = length(nsum);
    var n = vec3<f32>(0.0);
    if len > 0.0 { n = nsum / len; }
    out_normal[3u * o] = n.x;
    out_normal[3u * o + 1u] = n.y;
    out_normal[3u * o + 2u] = n.z;
    out_coverage[o] = f32(countOneBits(cm & 0xfu)) * 0.25;
}
