// Node values during the build (octree_mipmap, bricks_write): a leaf's voxel colour with opacity 1,
// an interior node's MIP-mapped value (RGBA16 unorm, colour premultiplied), per child tile.

@group(0) @binding(8) var<storage, read> voxel_color: array<u32>;
@group(0) @binding(9) var<storage, read_write> value_rg: array<u32>;
@group(0) @binding(10) var<storage, read_write> value_ba: array<u32>;

// The value of node word m, a node of level d.
fn node_value(m: u32, d: u32) -> vec4<f32> {
    let w = node_get(m);
    if (w & NODE_FLAG) == 0u { return vec4<f32>(0.0); }
    let c = w & NODE_CHILD;
    if d == pool.levels { return vec4<f32>(unpack4x8unorm(voxel_color[c]).rgb, 1.0); }
    return vec4<f32>(unpack2x16unorm(value_rg[c]), unpack2x16unorm(value_ba[c]));
}
