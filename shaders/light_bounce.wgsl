// Light pass, optional second bounce (the paper's two bounces): each leaf gathers the first
// bounce's filtered radiance with the diffuse cones from just off its surface and adds what it
// reflects (albedo times the cosine-weighted mean radiance) to its direct radiance, into a second
// leaf buffer that the filtering pass then MIP-maps again. One invocation per tile of leaves.

@group(0) @binding(5) var<storage, read> leaf_color: array<u32>;
@group(0) @binding(6) var<storage, read> leaf_radiance: array<vec2<u32>>;
@group(0) @binding(7) var<storage, read_write> leaf_bounced: array<vec2<u32>>;

@compute @workgroup_size(256)
fn bounce(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
          @builtin(local_invocation_index) lid: u32) {
    let t = leaf_tile(linear_id(wid, nwg, lid), pool.levels);
    if t == NONE { return; }
    for (var o = 0u; o < 8u; o++) {
        let m = t * 8u + o;
        let w = node_get(m);
        let own = leaf_radiance[m];
        let n = decode_normal(w);
        if (w & NODE_FLAG) == 0u || dot(n, n) < 0.5 {
            leaf_bounced[m] = own;
            continue;
        }
        let c = leaf_coords(t, o);
        let x = cones.origin + (vec3<f32>(c) + 0.5) * cones.voxel;
        // Neighbouring leaves trace different layouts; the MIP-map averages them.
        let gathered = diffuse_cones(x, n, interleaved_layout(c.xy + vec2<u32>(c.z)));
        leaf_bounced[m] = add_radiance(own, unpack4x8unorm(leaf_color[m]).rgb * gathered.rgb);
    }
}
