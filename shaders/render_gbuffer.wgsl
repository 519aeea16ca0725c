// Camera pass, first half: the G-buffer. Vertex pulling from the scene's buffers; the shading
// normal (the vertices' normals interpolated, or the triangle's face normal where a vertex has
// none; bent by the normal map in the tangent frame, the vertices' tangents or, where they have
// none, the frame the UVs' screen derivatives give, and mirrored to the eye's side where the map
// turns it away; turned with the face towards the camera), world position, albedo (base colour
// x vertex colour x base-colour map, linear), the maps' metallic, roughness and occlusion,
// emission, and the material index. Alpha MASK cuts holes;
// BLEND keeps a pixel with probability alpha (screen-door transparency, a stable per-pixel
// threshold), the documented approximation of blending in a deferred renderer.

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
@group(0) @binding(7) var<storage, read> uvs: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read> tangents: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read> maps: array<MapSlot>;
// Per triangle: its face normal and smooth flag (`render_faces.wgsl`).
@group(0) @binding(10) var<storage, read> faces: array<vec4<f32>>;

struct Varyings {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) color: vec4<f32>,
    @location(2) @interpolate(flat) normal: vec3<f32>,
    @location(3) @interpolate(flat) material: u32,
    @location(4) smooth_normal: vec3<f32>,
    @location(5) @interpolate(flat) shaded_smooth: u32,
    @location(6) uv: vec4<f32>,
    @location(7) tangent: vec4<f32>,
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
    let p = vertex(v);
    let face = faces[tri];
    let mat = tri_material[tri];
    var out: Varyings;
    out.clip = view.view_proj * vec4<f32>(p, 1.0);
    out.world = p;
    out.color = unpack4x8unorm(colors[v]) * vec4<f32>(materials[mat].base_color, materials[mat].alpha);
    if MAPS_USED != 0u {
        out.uv = uvs[v];
        out.tangent = tangents[v];
    }
    out.normal = face.xyz;
    out.material = mat;
    // Smooth only where all three corners have a normal: a zero one makes the triangle flat.
    out.smooth_normal = vertex_normal(v);
    out.shaded_smooth = select(0u, 1u, face.w > 0.5);
    return out;
}

struct Targets {
    @location(0) position: vec4<f32>,
    @location(1) normal: vec4<f32>,
    @location(2) albedo: vec4<f32>,
    @location(3) surface: vec4<f32>,    // metallic, roughness, occlusion
    @location(4) emission: vec4<f32>,
}

// Whether this pipeline's fragments may discard (alpha-tested materials; single-sided ones drawn
// uncull). Without, the rasterizer tests depth before shading: each pixel is shaded about once.
override DISCARDS: bool = true;

fn map_of(material: u32, slot: u32) -> MapSlot {
    return maps[material * SLOTS + slot];
}

// BLEND's per-pixel threshold (interleaved gradient noise: stable, evenly spread).
fn screen_door(p: vec2<f32>) -> f32 {
    return fract(52.9829189 * fract(dot(p, vec2<f32>(0.06711056, 0.00583715))));
}

// The normal map's tangent and bitangent sign at the fragment: the vertices' where they have one,
// turned into the map's transformed UVs, else solved from the screen derivatives of the position
// and the map's UV (dp = T du + B dv; the map's +y, cross(n, T) x sign, runs up the image: along
// -B, as v runs down).
fn tangent_frame(in: Varyings, n: vec3<f32>, m: MapSlot, u: MapUv, p_dx: vec3<f32>, p_dy: vec3<f32>) -> vec4<f32> {
    if dot(in.tangent.xyz, in.tangent.xyz) > 1e-12 && in.shaded_smooth == 1u {
        // The map reads uv' = L uv + t: its +u' is dp/du' = T Li00 + dp/dv Li10 and its +y' is
        // -dp/dv' = -(T Li01 + dp/dv Li11), with dp/dv = -y (Li: L's inverse).
        let y = cross(n, in.tangent.xyz) * in.tangent.w;
        let det = m.row0.x * m.row1.y - m.row0.y * m.row1.x;
        if abs(det) < 1e-30 { return vec4<f32>(0.0); }
        let t = (in.tangent.xyz * m.row1.y + y * m.row1.x) / det;
        let b = (in.tangent.xyz * m.row0.y + y * m.row0.x) / det;
        return vec4<f32>(t, select(-1.0, 1.0, dot(cross(n, t), b) >= 0.0));
    }
    let det = u.dx.x * u.dy.y - u.dx.y * u.dy.x;
    if abs(det) < 1e-30 { return vec4<f32>(0.0); }
    let t = (p_dx * u.dy.y - p_dy * u.dx.y) / det;
    let b = (p_dy * u.dx.x - p_dx * u.dy.x) / det;
    return vec4<f32>(t, select(1.0, -1.0, dot(cross(n, t), b) > 0.0));
}

@fragment
fn fs(in: Varyings) -> Targets {
    // Derivatives first, in uniform control flow.
    let uv_dx = dpdx(in.uv);
    let uv_dy = dpdy(in.uv);
    let p_dx = dpdx(in.world);
    let p_dy = dpdy(in.world);
    let mat = materials[in.material];
    // The side facing the camera: the face normal decides, the shading normal follows it. A
    // single-sided surface seen from behind is not there.
    let behind = dot(in.normal, view.eye - in.world) < 0.0;
    if DISCARDS && behind && mat.double_sided == 0u { discard; }
    let base = in.color * sample_map(map_of(in.material, MAP_BASE_COLOR), MAP_BASE_COLOR, in.uv, uv_dx, uv_dy, vec4<f32>(1.0));
    if DISCARDS && mat.alpha_mode == ALPHA_MASK && base.a < mat.alpha_cutoff { discard; }
    if DISCARDS && mat.alpha_mode == ALPHA_BLEND && base.a <= screen_door(in.clip.xy) { discard; }
    // The normal as authored (front side), then the normal map in its tangent frame.
    var n = in.normal;
    if in.shaded_smooth == 1u {
        n = select(n, normalize(in.smooth_normal), dot(in.smooth_normal, in.smooth_normal) > 1e-12);
    }
    let nm = map_of(in.material, MAP_NORMAL);
    if (MAPS_USED & (1u << MAP_NORMAL)) != 0u && nm.entry != NO_TEXTURE {
        let u = map_uv(nm, in.uv, uv_dx, uv_dy);
        let frame = tangent_frame(in, n, nm, u, p_dx, p_dy);
        let t = frame.xyz - n * dot(n, frame.xyz);
        if dot(t, t) > 1e-20 {
            let tn = normalize(t);
            let b = cross(n, tn) * frame.w;
            let m = sample_entry(nm.entry, u.uv, u.dx, u.dy).xyz * 2.0 - vec3<f32>(1.0);
            let bent = tn * (m.x * mat.normal_scale) + b * (m.y * mat.normal_scale) + n * m.z;
            let mapped = select(n, normalize(bent), dot(bent, bent) > 1e-12);
            // A mapped normal turned away from the eye would light a facet the eye cannot see: it
            // is mirrored about the unmapped normal, to the eye's side (Schuessler et al. 2017's
            // flip, as Mitsuba 3's normalmap does by default).
            let eye = view.eye - in.world;
            n = select(mapped, 2.0 * dot(mapped, n) * n - mapped, dot(n, eye) * dot(mapped, eye) <= 0.0);
        }
    }
    n = n * select(1.0, -1.0, behind);
    let mr = sample_map(map_of(in.material, MAP_METALLIC_ROUGHNESS), MAP_METALLIC_ROUGHNESS, in.uv, uv_dx, uv_dy, vec4<f32>(1.0));
    let ao = sample_map(map_of(in.material, MAP_OCCLUSION), MAP_OCCLUSION, in.uv, uv_dx, uv_dy, vec4<f32>(1.0)).r;
    let glow = sample_map(map_of(in.material, MAP_EMISSIVE), MAP_EMISSIVE, in.uv, uv_dx, uv_dy, vec4<f32>(1.0)).rgb;
    var out: Targets;
    out.position = vec4<f32>(in.world, 1.0);
    out.normal = vec4<f32>(n, f32(in.material));
    out.albedo = vec4<f32>(base.rgb, 1.0);
    out.surface = vec4<f32>(clamp(mat.metallic * mr.b, 0.0, 1.0), clamp(mat.roughness * mr.g, 0.0, 1.0),
                            1.0 + mat.occlusion_strength * (ao - 1.0), 0.0);
    out.emission = vec4<f32>(mat.emissive * glow, 0.0);
    return out;
}
