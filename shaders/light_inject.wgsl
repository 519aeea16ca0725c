// Light pass: the direct light each leaf voxel reflects, injected into the leaves as radiance
// (RGBA16 float per node word, opacity 1). One invocation per tile of leaves, 8 leaves each. A
// voxel is a Lambertian scatterer of its mean albedo lit on the side its normal faces (as the
// directional filters let it be seen only from that side), shadowed through the shadow maps from
// just off its centre. Then `emit` adds the emission of the emissive voxels (a voxelization of
// the glowing triangles on the same grid), each to its leaf.

struct Inject {
    origin: vec3<f32>,   // the grid's corner
    voxel: f32,          // leaf voxel edge, world units
    light_count: u32,
    shadow_size: f32,    // shadow map texels a side
    shadow_extent: f32,  // world size of the directional maps
    emission_scale: f32,
}

@group(0) @binding(0) var<storage, read> pool: BrickLayout;
@group(0) @binding(1) var<storage, read> params: Inject;
@group(0) @binding(5) var<storage, read> leaf_color: array<u32>;
@group(0) @binding(6) var<storage, read_write> leaf_radiance: array<vec2<u32>>;

fn leaf_radiance_of(x: vec3<f32>, n: vec3<f32>, albedo: vec3<f32>) -> vec3<f32> {
    var e = vec3<f32>(0.0);
    for (var i = 0u; i < params.light_count; i++) {
        let li = lights[i];
        let inc = incident(li, x);
        // No normal (fragments' normals cancelled): half of a facing surface's irradiance.
        let cosine = select(max(dot(n, inc.dir), 0.0), 0.5, dot(n, n) < 0.5);
        if cosine <= 0.0 { continue; }
        // Off the voxel towards the light by more than its half diagonal, and by shadow texels.
        let texel = shadow_texel(li, x, params.shadow_size, params.shadow_extent);
        let p = x + inc.dir * (params.voxel * 1.0 + 2.0 * texel);
        e += inc.e * cosine * visibility(li, p);
    }
    return albedo / PI * e;
}

@compute @workgroup_size(256)
fn inject(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
          @builtin(local_invocation_index) lid: u32) {
    let t = leaf_tile(linear_id(wid, nwg, lid), pool.levels);
    if t == NONE { return; }
    for (var o = 0u; o < 8u; o++) {
        let m = t * 8u + o;
        let w = node_get(m);
        if (w & NODE_FLAG) == 0u {
            leaf_radiance[m] = vec2<u32>(0u);
            continue;
        }
        let x = params.origin + (vec3<f32>(leaf_coords(t, o)) + 0.5) * params.voxel;
        let albedo = unpack4x8unorm(leaf_color[m]).rgb;
        let rad = leaf_radiance_of(x, decode_normal(w), albedo);
        leaf_radiance[m] = vec2<u32>(pack2x16float(rad.rg), pack2x16float(vec2<f32>(rad.b, 1.0)));
    }
}

// Emissive voxels: x | y << 16, z, then the emission as RGB16 float (x: rg, y: b), scaled by
// params.emission_scale.
@group(0) @binding(7) var<storage, read> emissive: array<vec4<u32>>;

@compute @workgroup_size(256)
fn emit(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = linear_id(wid, nwg, lid);
    if i >= arrayLength(&emissive) { return; }
    let e = emissive[i];
    let c = vec3<u32>(e.x & 0xffffu, e.x >> 16u, e.y);
    let stop = descend(c, pool.levels);
    if stop.y != pool.levels || (stop.z & NODE_FLAG) == 0u { return; }
    let n = stop.x;
    let glow = vec3<f32>(unpack2x16float(e.z), unpack2x16float(e.w).x) * params.emission_scale;
    leaf_radiance[n] = add_radiance(leaf_radiance[n], glow);
}
