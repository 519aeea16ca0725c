// The radiance brick pools (rgba16float) for common/octree_lookup.wgsl, read as `CONE_FILTER`
// says (common/radiance_values.wgsl fills them): FILTER_ISOTROPIC, the pool bound at 2;
// FILTER_AXES, six directional pools (+x, -x, +y, -y, +z, -z: what rays travelling that way see)
// blended by the squared components of `cone_dir` (Crassin et al.); FILTER_LOBE, a linear lobe
// (2: constant, 3-5: the x, y, z terms) evaluated at `cone_dir`.

@group(2) @binding(2) var rad_px: texture_3d<f32>;
@group(2) @binding(3) var rad_nx: texture_3d<f32>;
@group(2) @binding(4) var rad_py: texture_3d<f32>;
@group(2) @binding(5) var rad_ny: texture_3d<f32>;
@group(2) @binding(6) var rad_pz: texture_3d<f32>;
@group(2) @binding(7) var rad_nz: texture_3d<f32>;

var<private> cone_dir: vec3<f32>;

const FILTER_ISOTROPIC: u32 = 0u;
const FILTER_AXES: u32 = 1u;
const FILTER_LOBE: u32 = 2u;
// The filter, fixed per pipeline (`RadianceFilter::fetch_constants`): lavapipe runs every branch
// of a uniform `if` too, under a mask, so a filter chosen at run time paid for all three (the
// diffuse pass took 1.9x as long).
override CONE_FILTER: u32 = FILTER_LOBE;

fn fetch_brick(texel: vec3<f32>) -> vec4<f32> {
    let tc = texel / vec3<f32>(textureDimensions(rad_px));
    if CONE_FILTER == FILTER_ISOTROPIC { return textureSampleLevel(rad_px, trilinear, tc, 0.0); }
    if CONE_FILTER == FILTER_LOBE {
        let d = cone_dir;
        let v = textureSampleLevel(rad_px, trilinear, tc, 0.0)
            + d.x * textureSampleLevel(rad_nx, trilinear, tc, 0.0)
            + d.y * textureSampleLevel(rad_py, trilinear, tc, 0.0)
            + d.z * textureSampleLevel(rad_ny, trilinear, tc, 0.0);
        return max(v, vec4<f32>(0.0));
    }
    let w = cone_dir * cone_dir;
    var v = vec4<f32>(0.0);
    if w.x > 1e-4 {
        if cone_dir.x > 0.0 { v += w.x * textureSampleLevel(rad_px, trilinear, tc, 0.0); }
        else { v += w.x * textureSampleLevel(rad_nx, trilinear, tc, 0.0); }
    }
    if w.y > 1e-4 {
        if cone_dir.y > 0.0 { v += w.y * textureSampleLevel(rad_py, trilinear, tc, 0.0); }
        else { v += w.y * textureSampleLevel(rad_ny, trilinear, tc, 0.0); }
    }
    if w.z > 1e-4 {
        if cone_dir.z > 0.0 { v += w.z * textureSampleLevel(rad_pz, trilinear, tc, 0.0); }
        else { v += w.z * textureSampleLevel(rad_nz, trilinear, tc, 0.0); }
    }
    return v;
}
