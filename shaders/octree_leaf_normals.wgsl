// Replaces each leaf's node word (its voxel index, which only the build needs) with the voxel's
// mean normal, octahedral-encoded (common/octree.wgsl), so the octree keeps normals at no cost;
// where the renderer asked for them (a leaf_color array of a word per node), the voxels' colours
// are copied out by node word too.

@group(0) @binding(0) var<storage, read> pool: BrickLayout;
@group(0) @binding(2) var<storage, read> tile_meta: array<vec2<u32>>;
@group(0) @binding(3) var<storage, read> normal_x: array<f32>;
@group(0) @binding(4) var<storage, read> normal_y: array<f32>;
@group(0) @binding(5) var<storage, read> normal_z: array<f32>;
@group(0) @binding(6) var<storage, read> voxel_color: array<u32>;
@group(0) @binding(7) var<storage, read_write> leaf_color: array<u32>;

@compute @workgroup_size(256)
fn leaf_normals(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                @builtin(local_invocation_index) lid: u32) {
    let t = linear_id(wid, nwg, lid);
    if t < 1u || t >= pool.count || tile_meta_level(tile_meta[t]) != pool.levels - 1u { return; }
    let keep = arrayLength(&leaf_color) >= pool.count * 8u;
    for (var o = 0u; o < 8u; o++) {
        let w = node_get(t * 8u + o);
        if keep { leaf_color[t * 8u + o] = select(0u, voxel_color[w & NODE_CHILD], (w & NODE_FLAG) != 0u); }
        if (w & NODE_FLAG) != 0u {
            let id = w & NODE_CHILD;
            node_set(t * 8u + o, NODE_FLAG | encode_normal(vec3<f32>(normal_x[id], normal_y[id], normal_z[id])));
        }
    }
}
