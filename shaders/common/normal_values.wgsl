// Node normals during a tiled build (octree_mipmap built with this file instead of
// node_values.wgsl), so that a file loaded to fewer levels still has what the renderer's light
// pass needs at its finest loaded level: each interior node's normal is the normalised sum of its
// children's (a leaf's is the one its node word holds after the leaf pass, an interior child's
// the one found before it), octahedral-encoded (common/octree.wgsl; 0: the children's normals
// cancel, as a leaf's fragments' can), per child tile like the MIP values.

@group(0) @binding(8) var<storage, read_write> normal_word: array<u32>;

// The unit normal of node word m, a node of level d (zero where it is empty or has none).
fn node_normal(m: u32, d: u32) -> vec3<f32> {
    let w = node_get(m);
    if (w & NODE_FLAG) == 0u { return vec3<f32>(0.0); }
    let c = w & NODE_CHILD;
    if d == pool.levels { return decode_normal(c); }
    return decode_normal(normal_word[c]);
}

// The normal of tile t's parent node, its nodes of level d.
fn mipmap_tile(t: u32, d: u32) {
    var sum = vec3<f32>(0.0);
    for (var o = 0u; o < 8u; o++) { sum += node_normal(t * 8u + o, d); }
    normal_word[t] = encode_normal(sum);
}
