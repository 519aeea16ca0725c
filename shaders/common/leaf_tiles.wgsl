// The tiles of leaves (the level lists of octree_levels.wgsl at level L - 1), walked by the light
// pass's stages one tile per invocation, the leaves' coordinates, and their packed radiance.

@group(0) @binding(2) var<storage, read> tile_meta: array<vec2<u32>>;
@group(0) @binding(3) var<storage, read> info: array<u32, 48>;
@group(0) @binding(4) var<storage, read> level_tiles: array<u32>;

// Leaf tile i of the list, or NONE past its end.
fn leaf_tile(i: u32, levels: u32) -> u32 {
    let l = levels - 1u;
    if i >= info[l] { return NONE; }
    return level_tiles[info[16u + l] + i];
}

// Finest-grid coordinates of leaf o of tile t.
fn leaf_coords(t: u32, o: u32) -> vec3<u32> {
    return 2u * tile_meta_coords(tile_meta[t]) + vec3<u32>(o & 1u, (o >> 1u) & 1u, (o >> 2u) & 1u);
}

// Leaf radiance (RGBA16 float, two words) with rgb added; alpha kept.
fn add_radiance(packed: vec2<u32>, rgb: vec3<f32>) -> vec2<u32> {
    let v = vec4<f32>(unpack2x16float(packed.x), unpack2x16float(packed.y));
    return vec2<u32>(pack2x16float(v.rg + rgb.rg), pack2x16float(vec2<f32>(v.b + rgb.b, v.a)));
}
