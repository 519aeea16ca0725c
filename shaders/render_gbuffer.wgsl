// Camera pass, first half: the G-buffer. Vertex pulling from the scene's buffers; the shading
// normal (the vertices' normals interpolated, or the triangle's face normal where a vertex has
// none; turned with the face towards the camera: surfaces are two-sided), world position, albedo
// (the material's base colour times the vertex colour, linear) and material index.

struct View {
    view_proj: mat4x4<f32>,
    eye: vec3<f32>,
    _pad: f32,
}

@group(0) @binding(0) var<storage, read> view: View;
@group(0) @binding(1) var<storage, read> positions: array<f32>;
@group(0) @binding(2) var<storage, read> indices: array<u32>;
@group(0) @binding(3) var<storage, read> colors: array<u32>;
@group(0) @binding(4) var<storage, read> tri_material: array<u32>;
@group(0) @binding(5) var<storage, read> materials: array<Material>;
@group(0) @binding(6) var<storage, read> normals: array<f32>;

struct Varyings {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) color: vec3<f32>,
    @location(2) @interpolate(flat) normal: vec3<f32>,
    @location(3) @interpolate(flat) material: u32,
    @location(4) smooth_normal: vec3<f32>,
    @location(5) @interpolate(flat) shaded_smooth: u32,
}

fn vertex(i: u32) -> vec3<f32> {
    return vec3<f32>(positions[3u * i], positions[3u * i + 1u], positions[3u * i + 2u]);
}

fn vertex_normal(i: u32) -> vec3<f32> {
    return vec3<f32>(normals[3u * i], normals[3u * i + 1u], normals[3u * i + 2u]);
}

@vertex
fn vs(@builtin(vertex_index) vi: u32) -> Varyings {
    let tri = vi / 3u;
    let v = indices[vi];
    let a = vertex(indices[3u * tri]);
    let b = vertex(indices[3u * tri + 1u]);
    let c = vertex(indices[3u * tri + 2u]);
    let p = vertex(v);
    let mat = tri_material[tri];
    var out: Varyings;
    out.clip = view.view_proj * vec4<f32>(p, 1.0);
    out.world = p;
    out.color = unpack4x8unorm(colors[v]).rgb * materials[mat].base_color;
    let cr = cross(b - a, c - a);
    out.normal = select(cr * inverseSqrt(dot(cr, cr)), vec3<f32>(0.0, 0.0, 1.0), dot(cr, cr) < 1e-30);
    out.material = mat;
    // Smooth only where all three corners have a normal: a zero one makes the triangle flat.
    let na = vertex_normal(indices[3u * tri]);
    let nb = vertex_normal(indices[3u * tri + 1u]);
    let nc = vertex_normal(indices[3u * tri + 2u]);
    out.smooth_normal = vertex_normal(v);
    out.shaded_smooth = select(0u, 1u, min(min(dot(na, na), dot(nb, nb)), dot(nc, nc)) > 0.25);
    return out;
}

struct Targets {
    @location(0) position: vec4<f32>,
    @location(1) normal: vec4<f32>,
    @location(2) albedo: vec4<f32>,
}

@fragment
fn fs(in: Varyings) -> Targets {
    // The side facing the camera: the face normal decides, the shading normal follows it. A
    // single-sided surface seen from behind is not there.
    let behind = dot(in.normal, view.eye - in.world) < 0.0;
    if behind && materials[in.material].double_sided == 0u { discard; }
    let flip = select(1.0, -1.0, behind);
    var n = in.normal * flip;
    if in.shaded_smooth == 1u {
        let s = in.smooth_normal * flip;
        n = select(n, normalize(s), dot(s, s) > 1e-12);
    }
    var out: Targets;
    out.position = vec4<f32>(in.world, 1.0);
    out.normal = vec4<f32>(n, f32(in.material));
    out.albedo = vec4<f32>(in.color, 1.0);
    return out;
}
