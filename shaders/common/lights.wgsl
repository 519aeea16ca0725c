// Punctual lights and their shadow maps, shared by the light pass (injection into the leaves) and
// the camera pass. Units: a point or spot light's `rgb` is radiant intensity (W/sr), so a surface
// facing it at distance d receives the irradiance rgb / d^2; a directional light's `rgb` is the
// irradiance it gives a surface facing it. Each light owns 6 layers of the shadow map array from
// `layer`: a cube (faces +x, -x, +y, -y, +z, -z) for point and spot lights, one orthographic map
// for a directional light. They are group 3, one bind group made when the lights change.

struct Light {
    position: vec3<f32>,
    kind: u32,             // 0 point, 1 spot, 2 directional
    direction: vec3<f32>,  // where the light travels (spot, directional)
    range: f32,            // 0: no limit
    rgb: vec3<f32>,
    cos_outer: f32,
    cos_inner: f32,
    layer: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(3) @binding(0) var<storage, read> lights: array<Light>;
@group(3) @binding(1) var<storage, read> shadow_mats: array<mat4x4<f32>>;
@group(3) @binding(2) var shadow_maps: texture_depth_2d_array;
@group(3) @binding(3) var shadow_cmp: sampler_comparison;

struct Incident {
    dir: vec3<f32>,   // towards the light
    e: vec3<f32>,     // irradiance on a surface facing the light, unshadowed
}

fn incident(li: Light, p: vec3<f32>) -> Incident {
    if li.kind == 2u { return Incident(-li.direction, li.rgb); }
    let d = li.position - p;
    let dist2 = max(dot(d, d), 1e-12);
    let l = d * inverseSqrt(dist2);
    var e = li.rgb / dist2;
    if li.kind == 1u {
        // glTF's spot falloff: smooth between the outer and inner cone.
        let s = 1.0 / max(1e-3, li.cos_inner - li.cos_outer);
        let a = clamp((dot(-l, li.direction) - li.cos_outer) * s, 0.0, 1.0);
        e *= a * a;
    }
    if li.range > 0.0 {
        let r = dist2 / (li.range * li.range);
        e *= clamp(1.0 - r * r, 0.0, 1.0);
    }
    return Incident(l, e);
}

// The cube face (or the directional map) whose frustum holds p.
fn shadow_layer(li: Light, p: vec3<f32>) -> u32 {
    if li.kind == 2u { return li.layer; }
    let d = p - li.position;
    let a = abs(d);
    var face = select(1u, 0u, d.x > 0.0);
    if a.y >= a.x && a.y >= a.z { face = select(3u, 2u, d.y > 0.0); }
    else if a.z >= a.x && a.z >= a.y { face = select(5u, 4u, d.z > 0.0); }
    return li.layer + face;
}

// Fraction of the light reaching p (2x2 percentage-closer filtering by the comparison sampler);
// callers offset p off the surface. Outside the map counts as lit.
fn visibility(li: Light, p: vec3<f32>) -> f32 {
    let layer = shadow_layer(li, p);
    let c = shadow_mats[layer] * vec4<f32>(p, 1.0);
    if c.w <= 0.0 { return 1.0; }
    let ndc = c.xyz / c.w;
    if any(abs(ndc.xy) > vec2<f32>(1.0)) || ndc.z > 1.0 || ndc.z < 0.0 { return 1.0; }
    let uv = vec2<f32>(ndc.x * 0.5 + 0.5, 0.5 - ndc.y * 0.5);
    return textureSampleCompareLevel(shadow_maps, shadow_cmp, uv, i32(layer), ndc.z);
}

// World-space size of one shadow-map texel at p: what surface offsets scale with.
fn shadow_texel(li: Light, p: vec3<f32>, size: f32, extent: f32) -> f32 {
    if li.kind == 2u { return extent / size; }
    return 2.0 * length(p - li.position) / size;
}
