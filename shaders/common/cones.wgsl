// Cone tracing through the radiance octree (common/octree_lookup.wgsl with
// common/radiance_fetch.wgsl), shared by the camera pass and the light pass's second bounce.
//
// The radiance pools hold radiance times extinction density and the density
// (common/radiance_values.wgsl), so a step of length dt absorbs 1 - exp(-density dt) of what is
// left and adds that much of the sample's radiance. Cone stepping is normalised by the cone's
// diameter: a sample at distance t reads the level whose voxels are as wide as the cone there
// (quadrilinear between levels) and the step is a fixed fraction of that width, so the result
// does not depend on the octree's resolution beyond the finest voxel.

struct Cones {
    origin: vec3<f32>,     // the grid's corner
    voxel: f32,            // finest voxel edge, world units
    diffuse_cones: u32,
    diffuse_tan: f32,      // tan of the diffuse cones' half-angle
    step: f32,             // step, as a fraction of the cone's diameter
    max_distance: f32,     // in finest voxels
    offset: f32,           // start of a cone along the normal, in finest voxels
    ao_distance: f32,      // in finest voxels
    radiance_filter: u32,  // how the radiance pools are read (common/radiance_fetch.wgsl)
    resolution: f32,       // finest voxels a side
    lod_bias: f32,         // added to log2(diameter) to pick the level a sample reads
    // The diffuse cones: direction in the normal's frame (z along the normal) and weight, their
    // share of the cosine-weighted hemisphere (render/cone_set.rs).
    diffuse: array<vec4<f32>, 32>,
}

@group(0) @binding(30) var<uniform> cones: Cones;

// Where cones from world point x with normal n start, in finest-voxel units.
fn cone_origin(x: vec3<f32>, n: vec3<f32>) -> vec3<f32> {
    return (x - cones.origin) / cones.voxel + n * cones.offset;
}

struct Cone {
    radiance: vec3<f32>,
    occlusion: f32,
}

// Front-to-back accumulation along the cone from u (finest-voxel units) in direction d.
fn trace_cone(u: vec3<f32>, d: vec3<f32>, tan_half: f32) -> Cone {
    cone_dir = d;
    cone_filter = cones.radiance_filter;
    var c = vec3<f32>(0.0);
    var a = 0.0;
    var occ = 0.0;
    var t = 1.0;
    let k = cones.step;
    loop {
        if t > cones.max_distance || a > 0.97 { break; }
        let p = u + d * t;
        // Past the octree's cube there is nothing, and a ray that left a cube does not return.
        if any(p < vec3<f32>(0.0)) || any(p >= vec3<f32>(cones.resolution)) { break; }
        let dia = max(1.0, 2.0 * tan_half * t);
        let s = sample_lod(p, log2(dia) + cones.lod_bias);
        if s.a > 1e-6 {
            let sa = 1.0 - exp(-s.a * k * dia);
            let w = (1.0 - a) * sa;
            c += w * s.rgb / s.a;
            // Ambient occlusion: what the cone meets, the nearer the more (linear falloff).
            occ += w * max(0.0, 1.0 - t / cones.ao_distance);
            a += w;
        }
        t += k * dia;
    }
    return Cone(c, occ);
}

fn orthonormal(n: vec3<f32>) -> mat3x3<f32> {
    let s = select(-1.0, 1.0, n.z >= 0.0);
    let a = -1.0 / (s + n.z);
    let b = n.x * n.y * a;
    let t = vec3<f32>(1.0 + s * n.x * n.x * a, s * b, -s * n.x);
    let bt = vec3<f32>(b, s + n.y * n.y * a, -n.y);
    return mat3x3<f32>(t, bt, n);
}

// The cosine-weighted mean radiance arriving at x (normal n) from the diffuse cones, and the
// occlusion they met.
fn diffuse_cones(x: vec3<f32>, n: vec3<f32>) -> vec4<f32> {
    let u = cone_origin(x, n);
    let basis = orthonormal(n);
    var sum = vec4<f32>(0.0);
    for (var k = 0u; k < cones.diffuse_cones; k++) {
        let c = cones.diffuse[k];
        let cone = trace_cone(u, basis * c.xyz, cones.diffuse_tan);
        sum += c.w * vec4<f32>(cone.radiance, cone.occlusion);
    }
    return sum;
}
