// The per-triangle record written by the setup pass and read by the raster pass.
// Positions are in voxel units (grid origin at 0, one voxel = 1).
struct Tri {
    p0: vec4<f32>,    // xyz: vertex 0; w: bitcast info (axis | degenerate << 2 | interior_ok << 3
                      // | a batch's slot << 8)
    e0: vec4<f32>,    // xyz: p1 - p0; w: bitcast RGBA8 colour of vertex 0
    e1: vec4<f32>,    // xyz: p2 - p0; w: bitcast RGBA8 colour of vertex 1
    n: vec4<f32>,     // xyz: unit normal (0 when degenerate); w: bitcast RGBA8 colour of vertex 2
    bmin: vec4<f32>,  // bounding box in voxel units; bmin.w: bound of the plane's depth error
    bmax: vec4<f32>,
    poly: array<vec4<f32>, 3>,  // six raster vertices (u, v) in pixels: two triangles
    st01: vec4<f32>,  // texture coordinates of vertices 0 and 1
    st2: vec4<f32>,   // xy: vertex 2's; z: bitcast texture entry (NO_SURFACE: none); w: alpha cutoff
}

const NO_SURFACE: u32 = 0xffffffffu;

// Raster dilation beyond half a pixel: larger than the rasterizer's sub-pixel snapping (1/256).
const DILATE: f32 = 0.515625;

// Whether the per-pixel tests' tolerance (pixels within 0.5 + eps of the triangle) stays inside
// the dilation, so the rasterizer reaches every pixel they accept: grids up to about 11700.
fn within_dilation(eps: f32) -> bool {
    return 0.5 + eps + 1.0 / 256.0 <= DILATE;
}

const INFO_DEGENERATE: u32 = 4u;
const INFO_INTERIOR_OK: u32 = 8u;
const INFO_SLOT_SHIFT: u32 = 8u;

// Dominant-axis frame: (u, v) is the projection plane, w the depth axis.
fn to_uvw(p: vec3<f32>, axis: u32) -> vec3<f32> {
    if axis == 0u { return vec3<f32>(p.y, p.z, p.x); }
    if axis == 1u { return vec3<f32>(p.z, p.x, p.y); }
    return p;
}

fn from_uvw(q: vec3<f32>, axis: u32) -> vec3<f32> {
    if axis == 0u { return vec3<f32>(q.z, q.x, q.y); }
    if axis == 1u { return vec3<f32>(q.y, q.z, q.x); }
    return q;
}

fn cross2(a: vec2<f32>, b: vec2<f32>) -> f32 {
    return a.x * b.y - a.y * b.x;
}
