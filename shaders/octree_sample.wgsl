// Samples the octree at points (common/octree_lookup.wgsl): lod 0 reads the finest level L; a
// fractional lod blends the two levels around it (quadrilinear).

struct SampleParams {
    origin: vec3<f32>,
    inv_h: f32,        // finest voxels per world unit
    count: u32,
    lod: f32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<storage, read> params: SampleParams;
@group(0) @binding(1) var<storage, read> points: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> values: array<vec4<f32>>;

@compute @workgroup_size(256)
fn sample(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
          @builtin(local_invocation_index) lid: u32) {
    let i = linear_id(wid, nwg, lid);
    if i >= params.count { return; }
    let u = (points[i].xyz - params.origin) * params.inv_h;
    values[i] = sample_lod(u, params.lod);
}
