// Camera pass, second half: per pixel of the G-buffer, direct light with shadows (Lambert plus
// GGX specular), then cones through the radiance octree (common/octree_lookup.wgsl, bound to the
// rgba16float radiance bricks), accumulated front to back: wide cones on one or two rings over
// the hemisphere for indirect diffuse light and ambient occlusion, one cone along the mirror
// direction, its aperture from the roughness, for indirect specular light. The diffuse cones,
// the costly part, run first (`diffuse`) on one pixel in `indirect_step` x `indirect_step`;
// `shade` upsamples them with joint-bilateral weights (normal and plane distance), as indirect
// diffuse light is smooth; neighbouring samples trace different interleaved cone layouts
// (common/cones.wgsl), which the upsampling averages.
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
}

@group(0) @binding(0) var<uniform> params: Shade;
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

// Roughness from which the specular cone is traced with the diffuse cones and upsampled.
const ROUGH_UPSAMPLED: f32 = 0.3;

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
    let mat = materials[u32(gn.w)];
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
}

// The samples around pixel px (position x, normal n), weighted by a tent two samples wide and by
// how well their surface agrees with the pixel's; the pixel's own diffuse cones where none
// agrees. The tent gives each 2x2 parity class, i.e. each interleaved cone layout, the same
// total weight wherever the pixel lies.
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
        let facing = pow(max(dot(n, nq), 0.0), 8.0);
        let plane = 1.0 / (1.0 + abs(dot(n, gq.xyz - x)) / params.voxel);
        let w = tent.x * tent.y * facing * plane;
        let j = u32(c.y * dw + c.x);
        sum += w * diffuse_samples[j];
        spec += w * specular_samples[j];
        total += w;
    }
    // The tent's weights sum to about 4 over a surface: below 0.2, no sample agrees.
    if total < 0.2 {
        let own = interleaved_layout(vec2<u32>(px / s));
        return Upsampled(diffuse_cones(x, n, own), vec4<f32>(0.0));
    }
    return Upsampled(sum / total, spec / total);
}

@compute @workgroup_size(256)
fn shade(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
         @builtin(local_invocation_index) lid: u32) {
    let i = linear_id(wid, nwg, lid);
    if i >= params.width * params.height { return; }
    let px = vec2<i32>(i32(i % params.width), i32(i / params.width));
    let gp = textureLoad(g_position, px, 0);
    if gp.w == 0.0 {
        frame[2u * i] = vec4<u32>(0u);
        frame[2u * i + 1u] = vec4<u32>(0u);
        return;
    }
    let x = gp.xyz;
    let gn = textureLoad(g_normal, px, 0);
    let n = gn.xyz;
    let mat = materials[u32(gn.w)];
    let albedo = textureLoad(g_albedo, px, 0).rgb;
    let v = normalize(params.eye - x);
    let diffuse = albedo * (1.0 - mat.metallic);
    let f0 = mix(vec3<f32>(0.08 * mat.specular), albedo, mat.metallic);
    let alpha = mat.roughness * mat.roughness;

    var direct = mat.emissive;
    for (var li_i = 0u; li_i < params.light_count; li_i++) {
        let li = lights[li_i];
        let inc = incident(li, x);
        let nl = dot(n, inc.dir);
        if nl <= 0.0 { continue; }
        let texel = shadow_texel(li, x, params.shadow_size, params.shadow_extent);
        let vis = visibility(li, x + n * (1.5 * texel) + inc.dir * texel);
        if vis <= 0.0 { continue; }
        let f = diffuse / PI + select(vec3<f32>(0.0), ggx(n, v, inc.dir, alpha, f0), has_lobe(mat));
        direct += f * inc.e * nl * vis;
    }

    let gathered_all = upsampled(px, x, n);
    let gathered = gathered_all.diffuse;
    let irradiance = gathered.rgb;   // as a fraction of pi: the cosine-weighted mean radiance
    let occlusion = gathered.a;
    let indirect_diffuse = diffuse * irradiance;

    var indirect_specular = vec3<f32>(0.0);
    let fs = schlick(f0, dot(n, v));
    if glossy(mat) && max(fs.r, max(fs.g, fs.b)) > 1e-3 {
        let up = gathered_all.specular;
        if mat.roughness >= ROUGH_UPSAMPLED && up.w > 0.99 {
            indirect_specular = fs * up.rgb / up.w;
        } else {
            let r = reflect(-v, n);
            indirect_specular = fs * trace_cone(cone_origin(x, n), r, specular_tan(mat)).radiance;
        }
    }

    let ao = 1.0 - clamp(occlusion, 0.0, 1.0);
    let d = pack3(direct, ao);
    let id = pack3(indirect_diffuse, 0.0);
    let is = pack3(indirect_specular, 0.0);
    frame[2u * i] = vec4<u32>(d, id);
    frame[2u * i + 1u] = vec4<u32>(is, pack4x8unorm(vec4<f32>(albedo, 1.0)), encode_normal(n));
}
