// Turns each voxel's sums into its values (common/voxel_means.wgsl), in place (each invocation
// owns its voxel's entries):
// r, g, b become x, y, z; a the mean colour (RGBA8, rounded); nx, ny, nz the normalised mean
// normal (f32 bits); count the coverage, the fraction of the 4 MSAA sample positions covered.

@group(0) @binding(0) var<storage, read> grid: GridParams;
@group(0) @binding(1) var<storage, read> voxel_xy: array<u32>;
@group(0) @binding(2) var<storage, read> voxel_z: array<u32>;
@group(0) @binding(3) var<storage, read_write> acc_r: array<u32>;
@group(0) @binding(4) var<storage, read_write> acc_g: array<u32>;
@group(0) @binding(5) var<storage, read_write> acc_b: array<u32>;
@group(0) @binding(6) var<storage, read_write> acc_a: array<u32>;
@group(0) @binding(7) var<storage, read_write> acc_nx: array<u32>;
@group(0) @binding(8) var<storage, read_write> acc_ny: array<u32>;
@group(0) @binding(9) var<storage, read_write> acc_nz: array<u32>;
@group(0) @binding(10) var<storage, read_write> acc_count: array<u32>;

@compute @workgroup_size(256)
fn compact(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
           @builtin(local_invocation_index) lid: u32) {
    let i = linear_id(wid, nwg, lid);
    if i >= grid.voxel_count { return; }
    let cm = acc_count[i];
    let color = mean_color(vec4<u32>(acc_r[i], acc_g[i], acc_b[i], acc_a[i]), cm);
    let n = mean_normal(vec3<u32>(acc_nx[i], acc_ny[i], acc_nz[i]));
    let xy = voxel_xy[i];
    acc_r[i] = xy & 0xffffu;
    acc_g[i] = xy >> 16u;
    acc_b[i] = voxel_z[i];
    acc_a[i] = color;
    acc_nx[i] = bitcast<u32>(n.x);
    acc_ny[i] = bitcast<u32>(n.y);
    acc_nz[i] = bitcast<u32>(n.z);
    acc_count[i] = bitcast<u32>(f32(countOneBits(cm & 0xfu)) * 0.25);
}
