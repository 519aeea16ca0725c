// Node values during the renderer's filtering pass (octree_mipmap, bricks_write built with this
// file instead of node_values.wgsl), RGBA16 float: radiance times density, and the density (per
// finest-voxel length). A leaf is a slab of density LEAF_DENSITY (opaque to a cone one voxel
// wide; common/cones.wgsl reads depth across a cone as covered share); interior nodes and brick
// texels are box filters of their children. Because depth is linear, filtering preserves it: a
// wall one leaf thick stays as opaque to a cone crossing it at any level (it only thickens),
// and a coarse voxel a surface crosses in part holds that part's share, where averaging opacity
// would let a coarse level leak the light behind it.
//
// `value_filter.x` picks the pool (the filter's codes are in common/radiance_fetch.wgsl), and
// `value_filter.y` is where its range of `node_values` starts:
// - 6: isotropic, one pool.
// - 0..5: six directional pools (Crassin et al.'s anisotropic pre-integration), what rays
//   travelling along +x, -x, +y, -y, +z, -z see: a leaf's density is scaled by its surface's
//   projected area seen from that side, so a surface is empty seen edge on or from behind and a
//   cone leaving it neither lights nor occludes itself through the coarse nodes that still hold it.
// - 7..10: a linear lobe, four pools holding the coefficients (a, b) of a density a + b.d seen
//   along direction d (and radiance times it). A leaf's lobe is LEAF_DENSITY face on, falls
//   linearly with -n.d and is 0 at -n.d = -LOBE_ZERO: a surface still shows edge on (what a wide
//   cone whose axis grazes it sees of it) but not to the cones leaving it (60 degrees and more
//   from behind). Being linear, it filters exactly; the fetch clamps the sum at 0.

@group(0) @binding(7) var<storage, read_write> texels: array<vec2<u32>>;
@group(0) @binding(8) var<storage, read> leaf_radiance: array<vec2<u32>>;
// Every node's value (zero for an empty node) by node word, one range of the pool's node words
// (8 per tile) a pool: the brick pass reads a tile's eight children with eight loads in a row,
// instead of looking each node up and computing a leaf's value again for each of the eight
// bricks that read it, and writes the pools of one dispatch from one descent.
@group(0) @binding(9) var<storage, read_write> node_values: array<vec2<u32>>;
@group(0) @binding(11) var<storage, read> value_filter: vec4<u32>;

const ISOTROPIC: u32 = 6u;
const LOBE: u32 = 7u;
const LEAF_DENSITY: f32 = 3.0;
const LOBE_ZERO: f32 = 0.3;

fn unpack_rgba16f(v: vec2<u32>) -> vec4<f32> {
    return vec4<f32>(unpack2x16float(v.x), unpack2x16float(v.y));
}

fn pack_rgba16f(v: vec4<f32>) -> vec2<u32> {
    return vec2<u32>(pack2x16float(v.xy), pack2x16float(v.zw));
}

// The direction a ray of filter direction k travels.
fn filter_direction(k: u32) -> vec3<f32> {
    var d = vec3<f32>(0.0);
    d[k / 2u] = select(1.0, -1.0, (k & 1u) == 1u);
    return d;
}

// The value of node word m, a node of level d, from its leaf data or its children's values.
fn node_value(m: u32, d: u32) -> vec4<f32> {
    let w = node_get(m);
    if (w & NODE_FLAG) == 0u { return vec4<f32>(0.0); }
    if d == pool.levels {
        let radiance = unpack_rgba16f(leaf_radiance[m]).rgb;
        var density = LEAF_DENSITY;
        let n = decode_normal(w);
        let oriented = dot(n, n) > 0.5;  // no normal: the same from everywhere
        if value_filter.x >= LOBE {
            // Coefficient k of the lobe: the constant (k = 0) or the d.xyz terms.
            let k = value_filter.x - LOBE;
            let slope = LEAF_DENSITY / (1.0 + LOBE_ZERO);
            if k == 0u {
                density = select(LEAF_DENSITY, LOBE_ZERO * slope, oriented);
            } else {
                density = select(0.0, -slope * n[k - 1u], oriented);
            }
        } else if value_filter.x != ISOTROPIC && oriented {
            // A thin surface as rays along this axis see it: its projected area from the front,
            // nothing edge on or from behind.
            density *= max(0.0, -dot(filter_direction(value_filter.x), n));
        }
        return vec4<f32>(radiance * density, density);
    }
    // An interior node: the box filter of its child tile's values (empty children count as zero).
    let c = value_filter.y + (w & NODE_CHILD) * 8u;
    var sum = vec4<f32>(0.0);
    for (var o = 0u; o < 8u; o++) { sum += unpack_rgba16f(node_values[c + o]); }
    return sum * 0.125;
}

// The MIP-map of tile t, nodes of level d (their children done): each node's value.
fn mipmap_tile(t: u32, d: u32) {
    let base = value_filter.y + t * 8u;
    for (var o = 0u; o < 8u; o++) { node_values[base + o] = pack_rgba16f(node_value(t * 8u + o, d)); }
}

// The value in pool k of child o of tile t, a node of level d (zero where there is no tile, t = 0).
fn child_value(t: u32, o: u32, d: u32, k: u32) -> vec4<f32> {
    let v = unpack_rgba16f(node_values[(k * pool.count + t) * 8u + o]);
    return select(vec4<f32>(0.0), v, t != 0u);
}

// `sum` is the sum of the 8 values around the texel.
fn store_texel_sum(i: u32, sum: vec4<f32>) {
    texels[i] = pack_rgba16f(sum * 0.125);
}
