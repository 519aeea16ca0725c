// MIP-maps the voxel values up the octree, one level per dispatch from the bottom: each tile of
// the level gets the box filter of its 2x2x2 nodes (empty nodes count as zero, so opacity is the
// occupied fraction), which is the value of the tile's parent node: node_values.wgsl (colour,
// RGBA16 unorm, premultiplied by opacity), radiance_values.wgsl (radiance, RGBA16 float) or
// normal_values.wgsl (a tiled build's interior normals).

@group(0) @binding(0) var<storage, read> pool: BrickLayout;
@group(0) @binding(1) var<storage, read> level: vec4<u32>;    // x: the parent level l of this dispatch
@group(0) @binding(4) var<storage, read> info: array<u32, 48>;
@group(0) @binding(5) var<storage, read> level_tiles: array<u32>;

@compute @workgroup_size(256)
fn mipmap(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
          @builtin(local_invocation_index) lid: u32) {
    let i = linear_id(wid, nwg, lid);
    let l = level.x;
    if i >= info[l] { return; }
    let t = level_tiles[info[16u + l] + i];
    mipmap_tile(t, l + 1u);
}
