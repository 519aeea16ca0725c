// Node values during the renderer's filtering pass (octree_mipmap, bricks_write built with this
// file instead of node_values.wgsl): a leaf's radiance injected by the light pass, with opacity 1,
// per node word; an interior node's filtered radiance and opacity per child tile; RGBA16 float,
// radiance premultiplied by opacity. Bricks are rgba16float (two words a texel).

@group(0) @binding(7) var<storage, read_write> texels: array<vec2<u32>>;
@group(0) @binding(8) var<storage, read> leaf_radiance: array<vec2<u32>>;
@group(0) @binding(9) var<storage, read_write> value_rg: array<u32>;
@group(0) @binding(10) var<storage, read_write> value_ba: array<u32>;

fn unpack_rgba16f(v: vec2<u32>) -> vec4<f32> {
    return vec4<f32>(unpack2x16float(v.x), unpack2x16float(v.y));
}

fn pack_rgba16f(v: vec4<f32>) -> vec2<u32> {
    return vec2<u32>(pack2x16float(v.xy), pack2x16float(v.zw));
}

// The value of node word m, a node of level d.
fn node_value(m: u32, d: u32) -> vec4<f32> {
    let w = node_get(m);
    if (w & NODE_FLAG) == 0u { return vec4<f32>(0.0); }
    if d == pool.levels { return unpack_rgba16f(leaf_radiance[m]); }
    let c = w & NODE_CHILD;
    return unpack_rgba16f(vec2<u32>(value_rg[c], value_ba[c]));
}

// Both front-to-back orders of two values along a line, averaged: opacity 1 - (1 - a1)(1 - a2).
fn composite(a: vec4<f32>, b: vec4<f32>) -> vec4<f32> {
    let ab = a.rgb + (1.0 - a.a) * b.rgb;
    let ba = b.rgb + (1.0 - b.a) * a.rgb;
    return vec4<f32>(0.5 * (ab + ba), 1.0 - (1.0 - a.a) * (1.0 - b.a));
}

// Tile t's 2x2x2 nodes (level d) filtered into their parent: the mean over the 12 pairs of
// neighbours along the three axes of their composite. Unlike the box filter, a surface keeps most
// of its opacity at coarse levels (a wall seen face on stays opaque instead of fading as 2^-k),
// which is what keeps thin walls from leaking and indirect light from dimming with distance.
fn filter_tile(t: u32, d: u32) -> vec4<f32> {
    let v0 = node_value(t * 8u + 0u, d);
    let v1 = node_value(t * 8u + 1u, d);
    let v2 = node_value(t * 8u + 2u, d);
    let v3 = node_value(t * 8u + 3u, d);
    let v4 = node_value(t * 8u + 4u, d);
    let v5 = node_value(t * 8u + 5u, d);
    let v6 = node_value(t * 8u + 6u, d);
    let v7 = node_value(t * 8u + 7u, d);
    let x = composite(v0, v1) + composite(v2, v3) + composite(v4, v5) + composite(v6, v7);
    let y = composite(v0, v2) + composite(v1, v3) + composite(v4, v6) + composite(v5, v7);
    let z = composite(v0, v4) + composite(v1, v5) + composite(v2, v6) + composite(v3, v7);
    return (x + y + z) / 12.0;
}

fn store_tile_value(t: u32, v: vec4<f32>) {
    let p = pack_rgba16f(v);
    value_rg[t] = p.x;
    value_ba[t] = p.y;
}

// `sum` is the sum of the 8 values around the texel.
fn store_texel_sum(i: u32, sum: vec4<f32>) {
    texels[i] = pack_rgba16f(sum * 0.125);
}
