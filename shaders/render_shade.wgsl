// Camera pass, second half: per pixel of the G-buffer, direct light with shadows (Lambert plus
// GGX specular), then cones through the radiance octree (common/octree_lookup.wgsl, bound to the
// rgba16float radiance bricks), accumulated front to back: wide cones on one or two rings over
// the hemisphere for indirect diffuse light and ambient occlusion, one cone along the mirror
// direction, its aperture from the roughness, for indirect specular light. The diffuse cones,
// the costly part, run first (`diffuse`) on one pixel in `indirect_step` x `indirect_step`;
// `shade` upsamples them with joint-bilateral weights (normal and plane distance), as indirect
// diffuse light is smooth; neighbouring samples trace different interleaved cone layouts
// (common/cones.wgsl), which the upsampling averages. Pixels no sample agrees with (silhouettes,
// contacts) are listed by `shade` and traced by `edges`, and pixels whose specular cone is traced
// on their own (glossy and not upsampled) by `speculars`, packed densely by indirect dispatches:
// traced in place, each would hold up the whole SIMD group it falls in, and lavapipe would run a
// cone's first step under a mask even where no pixel of the group needs it.
//
struct Shade {
    eye: vec3<f32>,
    width: u32,
    origin: vec3<f32>,     // the grid's corner
    height: u32,
    voxel: f32,            // finest voxel edge, world units
    light_count: u32,
    shadow_size: f32,
    shadow_extent: f32,
    specular_cone: u32,
    min_specular_tan: f32,
    indirect_step: u32,    // the diffuse cones run on one pixel in step x step
    _pad1: u32,
    inv_view_proj: mat4x4<f32>,  // clip space to world: the background's view rays
}

@group(0) @binding(0) var<storage, read> params: Shade;
@group(0) @binding(1) var g_position: texture_2d<f32>;
@group(0) @binding(2) var g_normal: texture_2d<f32>;
@group(0) @binding(3) var g_albedo: texture_2d<f32>;
@group(0) @binding(4) var<storage, read> materials: array<Material>;
@group(0) @binding(5) var<storage, read_write> frame: array<vec4<u32>>;
// Per diffuse sample: the cosine-weighted mean incoming radiance and the occlusion; and, for
// rough glossy surfaces (whose reflections are blurred anyway), the specular cone's radiance
// with w = 1 (0: not traced there).
@group(0) @binding(6) var<storage, read_write> diffuse_samples: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read_write> specular_samples: array<vec4<f32>>;
// The pixel lists, EDGES and SPECULARS: their lengths, their pixels (list k from k x width x
// height), and the dispatch args (x, y, z) of their traces (apart, as a dispatch cannot read its
// own args as storage).
@group(0) @binding(8) var<storage, read_write> list_counts: array<atomic<u32>, 2>;
@group(0) @binding(9) var<storage, read_write> lists: array<u32>;
@group(0) @binding(10) var<storage, read_write> list_args: array<u32, 6>;
// The maps' values at the pixel: metallic, roughness, occlusion; emission.
@group(0) @binding(11) var g_surface: texture_2d<f32>;
@group(0) @binding(12) var g_emission: texture_2d<f32>;
// The specular lobe's directional albedo, f0 a + b (render/specular.rs), by roughness (rows) and
// cos of the view angle (columns), at cell centres.
@group(0) @binding(13) var<storage, read> specular_albedo: array<vec2<f32>>;
const SPECULAR_TABLE: u32 = 32u;
const EDGES: u32 = 0u;
const SPECULARS: u32 = 1u;

fn list_pixel(list: u32, i: u32) {
    lists[list * params.width * params.height + atomicAdd(&list_counts[list], 1u)] = i;
}

// Roughness from which the specular cone is traced with the diffuse cones and upsampled (a
// little below 0.3: the G-buffer's half floats round 0.3 to 0.2998).
const ROUGH_UPSAMPLED: f32 = 0.2995;

// The specular cone's half-angle tangent for a material.
fn specular_tan(mat: Material) -> f32 {
    return max(params.min_specular_tan, mat.roughness * mat.roughness);
}

// Whether a material has a specular lobe at all (specular 0 and metallic 0: pure Lambertian).
fn has_lobe(mat: Material) -> bool {
    return mat.specular > 0.0 || mat.metallic > 0.0;
}

// Whether its specular cone is traced.
fn glossy(mat: Material) -> bool {
    return params.specular_cone != 0u && has_lobe(mat);
}

fn schlick(f0: vec3<f32>, cos_theta: f32) -> vec3<f32> {
    return f0 + (vec3<f32>(1.0) - f0) * pow(1.0 - clamp(cos_theta, 0.0, 1.0), 5.0);
}

// GGX specular (height-correlated Smith visibility) for roughness alpha = r^2.
fn ggx(n: vec3<f32>, v: vec3<f32>, l: vec3<f32>, alpha: f32, f0: vec3<f32>) -> vec3<f32> {
    let h = normalize(v + l);
    let nl = max(dot(n, l), 0.0);
    let nv = max(dot(n, v), 1e-4);
    let nh = max(dot(n, h), 0.0);
    let a2 = max(alpha * alpha, 1e-6);
    let q = nh * nh * (a2 - 1.0) + 1.0;
    let dist = a2 / (PI * q * q);
    let gv = nl * sqrt(nv * nv * (1.0 - a2) + a2);
    let gl = nv * sqrt(nl * nl * (1.0 - a2) + a2);
    let vis = 0.5 / max(gv + gl, 1e-6);
    return dist * vis * schlick(f0, dot(v, h));
}

fn pack3(v: vec3<f32>, w: f32) -> vec2<u32> {
    return vec2<u32>(pack2x16float(v.xy), pack2x16float(vec2<f32>(v.z, w)));
}

fn diffuse_width() -> u32 {
    return (params.width + params.indirect_step - 1u) / params.indirect_step;
}

@compute @workgroup_size(256)
fn diffuse(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
           @builtin(local_invocation_index) lid: u32) {
    let i = linear_id(wid, nwg, lid);
    let dw = diffuse_width();
    let dh = (params.height + params.indirect_step - 1u) / params.indirect_step;
    if i >= dw * dh { return; }
    let px = vec2<i32>(vec2<u32>(i % dw, i / dw) * params.indirect_step);
    let gp = textureLoad(g_position, px, 0);
    if gp.w == 0.0 {
        diffuse_samples[i] = vec4<f32>(0.0);
        specular_samples[i] = vec4<f32>(0.0);
        return;
    }
    let gn = textureLoad(g_normal, px, 0);
    diffuse_samples[i] = diffuse_cones(gp.xyz, gn.xyz, interleaved_layout(vec2<u32>(i % dw, i / dw)));
    let mat = material_at(px, gn);
    var spec = vec4<f32>(0.0);
    if glossy(mat) && mat.roughness >= ROUGH_UPSAMPLED {
        let r = reflect(-normalize(params.eye - gp.xyz), gn.xyz);
        spec = vec4<f32>(trace_cone(cone_origin(gp.xyz, gn.xyz), r, specular_tan(mat)).radiance, 1.0);
    }
    specular_samples[i] = spec;
}

struct Upsampled {
    diffuse: vec4<f32>,
    specular: vec4<f32>,   // w: the weight of samples that traced it (1: all)
    found: bool,           // false: no sample agrees (both zero)
}

// The samples around pixel px (position x, normal n), weighted by a tent two samples wide and by
// how well their surface agrees with the pixel's: cos^4 of the angle between the normals, and
// 1 / (1 + plane distance / 2 voxels). The tent gives each 2x2 parity class, i.e. each
// interleaved cone layout, the same total weight wherever the pixel lies. (cos^8 and 1 voxel sent
// 2.4x as many of Sponza's pixels to `edges`, 682 against 279 ms at 512x512, for FLIP within
// 0.0005 on Sponza and the Cornell box.)
fn upsampled(px: vec2<i32>, x: vec3<f32>, n: vec3<f32>) -> Upsampled {
    let s = i32(params.indirect_step);
    let dw = i32(diffuse_width());
    let dh = (i32(params.height) + s - 1) / s;
    let f = vec2<f32>(px) / f32(s);
    let base = vec2<i32>(floor(f)) - vec2<i32>(1);
    var sum = vec4<f32>(0.0);
    var spec = vec4<f32>(0.0);
    var total = 0.0;
    for (var k = 0; k < 16; k++) {
        let c = base + vec2<i32>(k & 3, k >> 2u);
        if any(c < vec2<i32>(0)) || c.x >= dw || c.y >= dh { continue; }
        let tent = max(vec2<f32>(0.0), 1.0 - 0.5 * abs(vec2<f32>(c) - f));
        if tent.x * tent.y <= 0.0 { continue; }
        let gq = textureLoad(g_position, c * s, 0);
        if gq.w == 0.0 { continue; }
        let nq = textureLoad(g_normal, c * s, 0).xyz;
        let facing = pow(max(dot(n, nq), 0.0), 4.0);
        let plane = 1.0 / (1.0 + abs(dot(n, gq.xyz - x)) / (2.0 * params.voxel));
        let w = tent.x * tent.y * facing * plane;
        let j = u32(c.y * dw + c.x);
        sum += w * diffuse_samples[j];
        spec += w * specular_samples[j];
        total += w;
    }
    // The tent's weights sum to about 4 over a surface: below 0.2, no sample agrees.
    if total < 0.2 { return Upsampled(vec4<f32>(0.0), vec4<f32>(0.0), false); }
    return Upsampled(sum / total, spec / total, true);
}

// A G-buffer pixel's surface and its material's terms.
struct Surface {
    x: vec3<f32>,
    n: vec3<f32>,
    mat: Material,
    albedo: vec3<f32>,
    v: vec3<f32>,          // towards the eye
    diffuse: vec3<f32>,    // Lambertian albedo
    f0: vec3<f32>,         // specular reflectance at normal incidence
    occlusion: f32,        // the occlusion map's, on indirect light
}

// The pixel's material: its factors times its maps (the G-buffer's metallic, roughness and
// emission).
fn material_at(px: vec2<i32>, gn: vec4<f32>) -> Material {
    var mat = materials[u32(gn.w)];
    let s = textureLoad(g_surface, px, 0);
    mat.metallic = s.x;
    mat.roughness = s.y;
    mat.emissive = textureLoad(g_emission, px, 0).rgb;
    return mat;
}

// Callers check first that the pixel saw a surface (position w = 1).
fn surface_at(px: vec2<i32>) -> Surface {
    let gp = textureLoad(g_position, px, 0);
    let gn = textureLoad(g_normal, px, 0);
    let mat = material_at(px, gn);
    let albedo = textureLoad(g_albedo, px, 0).rgb;
    let diffuse = albedo * (1.0 - mat.metallic);
    let f0 = mix(vec3<f32>(0.08 * mat.specular), albedo, mat.metallic);
    let occlusion = clamp(textureLoad(g_surface, px, 0).z, 0.0, 1.0);
    return Surface(gp.xyz, gn.xyz, mat, albedo, normalize(params.eye - gp.xyz), diffuse, f0, occlusion);
}

// The lobe's (a, b) at cos(view) nv and roughness r, bilinear between the table's cell centres.
fn lobe_albedo(nv: f32, r: f32) -> vec2<f32> {
    let last = f32(SPECULAR_TABLE - 1u);
    let q = clamp(vec2<f32>(nv, r) * f32(SPECULAR_TABLE) - vec2<f32>(0.5), vec2<f32>(0.0), vec2<f32>(last));
    let i = vec2<u32>(floor(q));
    let j = min(i + vec2<u32>(1u), vec2<u32>(SPECULAR_TABLE - 1u));
    let f = q - floor(q);
    let lo = mix(specular_albedo[i.y * SPECULAR_TABLE + i.x], specular_albedo[i.y * SPECULAR_TABLE + j.x], f.x);
    let hi = mix(specular_albedo[j.y * SPECULAR_TABLE + i.x], specular_albedo[j.y * SPECULAR_TABLE + j.x], f.x);
    return mix(lo, hi, f.y);
}

// What the specular cone's radiance is weighted by where it is traced, else zero: the lobe's
// directional albedo (the cone stands for the whole lobe, as the split-sum approximation has it).
fn specular_weight(s: Surface) -> vec3<f32> {
    let ab = lobe_albedo(clamp(dot(s.n, s.v), 0.0, 1.0), s.mat.roughness);
    let fs = s.f0 * ab.x + vec3<f32>(ab.y);
    if glossy(s.mat) && max(fs.r, max(fs.g, fs.b)) > 1e-3 { return fs; }
    return vec3<f32>(0.0);
}

fn specular_cone(s: Surface) -> vec3<f32> {
    return trace_cone(cone_origin(s.x, s.n), reflect(-s.v, s.n), specular_tan(s.mat)).radiance;
}

fn pixel_of(i: u32) -> vec2<i32> {
    return vec2<i32>(i32(i % params.width), i32(i / params.width));
}

@compute @workgroup_size(256)
fn shade(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
         @builtin(local_invocation_index) lid: u32) {
    let i = linear_id(wid, nwg, lid);
    if i >= params.width * params.height { return; }
    let px = pixel_of(i);
    if textureLoad(g_position, px, 0).w == 0.0 {
        // No surface: the camera sees the sky (its "direct" light), at the map's full resolution.
        let ndc = vec2<f32>(2.0 * (f32(px.x) + 0.5) / f32(params.width) - 1.0,
                            1.0 - 2.0 * (f32(px.y) + 0.5) / f32(params.height));
        let far = params.inv_view_proj * vec4<f32>(ndc, 0.5, 1.0);
        let sky = sky_radiance(normalize(far.xyz / far.w - params.eye), 0.0);
        frame[2u * i] = vec4<u32>(pack3(sky, 0.0), 0u, 0u);
        frame[2u * i + 1u] = vec4<u32>(0u);
        return;
    }
    let s = surface_at(px);
    let alpha = s.mat.roughness * s.mat.roughness;
    if s.mat.unlit != 0u {
        // KHR_materials_unlit: the base colour as it is.
        frame[2u * i] = vec4<u32>(pack3(s.albedo, 0.0), pack3(vec3<f32>(0.0), 0.0));
        frame[2u * i + 1u] = vec4<u32>(pack3(vec3<f32>(0.0), 0.0), pack4x8unorm(vec4<f32>(s.albedo, 1.0)),
                                       encode_normal(s.n));
        return;
    }

    var direct = s.mat.emissive;
    for (var li_i = 0u; li_i < params.light_count; li_i++) {
        let li = lights[li_i];
        let inc = incident(li, s.x);
        let nl = dot(s.n, inc.dir);
        if nl <= 0.0 { continue; }
        let texel = shadow_texel(li, s.x, params.shadow_size, params.shadow_extent);
        let vis = visibility(li, s.x + s.n * (1.5 * texel) + inc.dir * texel);
        if vis <= 0.0 { continue; }
        let lobe = select(vec3<f32>(0.0), ggx(s.n, s.v, inc.dir, alpha, s.f0), has_lobe(s.mat));
        direct += (s.diffuse / PI + lobe) * inc.e * nl * vis;
    }

    let up = upsampled(px, s.x, s.n);
    if !up.found {
        // `edges` fills in this pixel's indirect diffuse light.
        list_pixel(EDGES, i);
    }
    // The gathered irradiance is a fraction of pi: the cosine-weighted mean radiance.
    let indirect_diffuse = s.diffuse * up.diffuse.rgb * s.occlusion;
    // The specular cone: upsampled where every sample traced it for a rough surface, else
    // `speculars` traces it.
    var indirect_specular = vec3<f32>(0.0);
    let fs = specular_weight(s);
    if any(fs > vec3<f32>(0.0)) {
        if s.mat.roughness >= ROUGH_UPSAMPLED && up.specular.w > 0.99 {
            indirect_specular = fs * up.specular.rgb / up.specular.w * s.occlusion;
        } else {
            list_pixel(SPECULARS, i);
        }
    }
    let ao = 1.0 - clamp(up.diffuse.a, 0.0, 1.0);
    frame[2u * i] = vec4<u32>(pack3(direct, ao), pack3(indirect_diffuse, 0.0));
    frame[2u * i + 1u] = vec4<u32>(pack3(indirect_specular, 0.0), pack4x8unorm(vec4<f32>(s.albedo, 1.0)),
                                   encode_normal(s.n));
}

// The lists' dispatches: LIST_GROUP-wide workgroups, as short lists fill few of them.
const LIST_GROUP: u32 = 64u;

@compute @workgroup_size(1)
fn list_dispatch() {
    let e = dispatch_args_of(atomicLoad(&list_counts[EDGES]), LIST_GROUP);
    let s = dispatch_args_of(atomicLoad(&list_counts[SPECULARS]), LIST_GROUP);
    list_args = array<u32, 6>(e.x, e.y, e.z, s.x, s.y, s.z);
}

const NO_PIXEL: u32 = 0xffffffffu;

// The pixel that entry j of a list's dispatch traces, or NO_PIXEL past the list's end.
fn listed(list: u32, wid: vec3<u32>, nwg: vec3<u32>, lid: u32) -> u32 {
    let j = linear_id_of(wid, nwg, lid, LIST_GROUP);
    if j >= atomicLoad(&list_counts[list]) { return NO_PIXEL; }
    return lists[list * params.width * params.height + j];
}

// The listed pixels' own diffuse cones, written into what `shade` left.
@compute @workgroup_size(LIST_GROUP)
fn edges(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
         @builtin(local_invocation_index) lid: u32) {
    let i = listed(EDGES, wid, nwg, lid);
    if i == NO_PIXEL { return; }
    let px = pixel_of(i);
    let s = surface_at(px);
    let g = diffuse_cones(s.x, s.n, interleaved_layout(vec2<u32>(px) / params.indirect_step));
    let w = frame[2u * i];
    let direct_z = unpack2x16float(w.y).x;
    let ao = 1.0 - clamp(g.a, 0.0, 1.0);
    frame[2u * i] = vec4<u32>(w.x, pack2x16float(vec2<f32>(direct_z, ao)), pack3(s.diffuse * g.rgb * s.occlusion, 0.0));
}

// The listed pixels' specular cones, written into what `shade` left.
@compute @workgroup_size(LIST_GROUP)
fn speculars(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
             @builtin(local_invocation_index) lid: u32) {
    let i = listed(SPECULARS, wid, nwg, lid);
    if i == NO_PIXEL { return; }
    let s = surface_at(pixel_of(i));
    let w = frame[2u * i + 1u];
    frame[2u * i + 1u] = vec4<u32>(pack3(specular_weight(s) * specular_cone(s) * s.occlusion, 0.0), w.zw);
}
