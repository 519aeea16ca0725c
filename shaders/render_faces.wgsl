// Once per geometry (the scene's triangles in the G-buffer's draw order): each triangle's face
// normal and whether it is smooth-shaded, so that the G-buffer's vertices read one word of their
// triangle instead of its three corners' positions and normals (a third of Sponza's G-buffer
// time on lavapipe went to those corner reads, done three times a triangle).

@group(0) @binding(0) var<storage, read> positions: array<f32>;
@group(0) @binding(1) var<storage, read> indices: array<u32>;
@group(0) @binding(2) var<storage, read> normals: array<f32>;
// xyz: the unit face normal (+z for a degenerate triangle); w: 1 where all three corners have a
// normal (the shading normal is then theirs interpolated), else 0 (flat).
@group(0) @binding(3) var<storage, read_write> faces: array<vec4<f32>>;

fn corner(i: u32) -> vec3<f32> {
    return vec3<f32>(positions[3u * i], positions[3u * i + 1u], positions[3u * i + 2u]);
}

fn corner_normal(i: u32) -> vec3<f32> {
    return vec3<f32>(normals[3u * i], normals[3u * i + 1u], normals[3u * i + 2u]);
}

@compute @workgroup_size(256)
fn faces_of(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
            @builtin(local_invocation_index) lid: u32) {
    let tri = linear_id(wid, nwg, lid);
    if tri >= arrayLength(&faces) { return; }
    let ia = indices[3u * tri];
    let ib = indices[3u * tri + 1u];
    let ic = indices[3u * tri + 2u];
    let a = corner(ia);
    let cr = cross(corner(ib) - a, corner(ic) - a);
    let n = select(cr * inverseSqrt(dot(cr, cr)), vec3<f32>(0.0, 0.0, 1.0), dot(cr, cr) < 1e-30);
    let na = corner_normal(ia);
    let nb = corner_normal(ib);
    let nc = corner_normal(ic);
    let smooth_shaded = min(min(dot(na, na), dot(nb, nb)), dot(nc, nc)) > 0.25;
    faces[tri] = vec4<f32>(n, select(0.0, 1.0, smooth_shaded));
}
