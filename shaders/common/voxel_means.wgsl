// A voxel's values from its merged sums (voxels_merge.wgsl): the mean colour, RGBA8 and rounded,
// of `count` fragments (the sums' count << 4 | coverage word), and the normalised mean normal.

// (sum + count / 2) / count, exactly: lavapipe has no vector integer division (it runs one lane
// at a time), so the quotient is estimated in f32 (within one of the exact one: the means are at
// most 255, the f32 error a few 2^-24 of that) and corrected with integer products.
fn rounded_mean(sum: vec4<u32>, count: u32) -> vec4<u32> {
    let s = sum + vec4<u32>(count / 2u);
    var q = vec4<u32>(floor(vec4<f32>(s) / f32(count)));
    q -= select(vec4<u32>(0u), vec4<u32>(1u), q * count > s);
    q += select(vec4<u32>(0u), vec4<u32>(1u), (q + vec4<u32>(1u)) * count <= s);
    return q;
}

fn mean_color(sum: vec4<u32>, count_mask: u32) -> u32 {
    let m = min(rounded_mean(sum, max(count_mask >> 4u, 1u)), vec4<u32>(255u));
    return m.x | (m.y << 8u) | (m.z << 16u) | (m.w << 24u);
}

// nsum: the sums of the fragments' normals in fixed point (their bits, as merged).
fn mean_normal(nsum_bits: vec3<u32>) -> vec3<f32> {
    let nsum = vec3<f32>(bitcast<vec3<i32>>(nsum_bits));
    let len = length(nsum);
    if len > 0.0 { return nsum / len; }
    return vec3<f32>(0.0);
}
