// Per-triangle setup: voxel-space vertices, dominant axis, normal, bounds, the raster polygon
// (the triangle with every edge pushed out by half a pixel in the L-infinity sense, so that every
// pixel the triangle touches is rasterized, or its pixel bounding box where that is smaller or the
// dilated corners are ill-defined) and an upper bound of the fragments it can emit, used to size and split
// the fragment list so that no fragment is ever dropped.

@group(0) @binding(0) var<storage, read> grid: GridParams;
@group(0) @binding(1) var<storage, read> positions: array<f32>;
@group(0) @binding(2) var<storage, read> indices: array<u32>;
@group(0) @binding(3) var<storage, read> colors: array<u32>;
@group(0) @binding(4) var<storage, read_write> tris: array<Tri>;
@group(0) @binding(5) var<storage, read_write> bounds: array<u32>;
// Per vertex: texture coordinates, bitcast atlas entry (NO_SURFACE: none), alpha cutoff.
@group(0) @binding(6) var<storage, read> surface: array<vec4<f32>>;
// A batch's (grid.batched): each vertex's mesh, and each mesh's grid origin and voxels per unit.
@group(0) @binding(7) var<storage, read> vertex_mesh: array<u32>;
@group(0) @binding(8) var<storage, read> mesh_grids: array<vec4<f32>>;

// How far (pixels) a dilated corner may reach beyond the triangle's box (about a 15 degree angle).
const SPIKE: f32 = 4.0;

// Vertex i in voxels of its grid: the build's, or in a batch its mesh's (the same arithmetic, so
// a mesh gives the same fragments alone and in a batch).
fn vertex(i: u32) -> vec3<f32> {
    let b = 3u * i;
    let p = vec3<f32>(positions[b], positions[b + 1u], positions[b + 2u]);
    var g = vec4<f32>(grid.origin, grid.inv_h);
    if grid.batched != 0u { g = mesh_grids[vertex_mesh[i]]; }
    return (p - g.xyz) * g.w;
}

fn vertex_color(i: u32) -> u32 {
    if grid.has_colors == 0u { return 0xffffffffu; }
    return colors[i];
}

fn vertex_surface(i: u32) -> vec4<f32> {
    if grid.has_surface == 0u { return vec4<f32>(0.0, 0.0, bitcast<f32>(NO_SURFACE), 0.0); }
    return surface[i];
}

// Intersection of the lines n0.x = c0 and n1.x = c1.
fn meet(n0: vec2<f32>, c0: f32, n1: vec2<f32>, c1: f32) -> vec2<f32> {
    let det = cross2(n0, n1);
    return vec2<f32>(c0 * n1.y - c1 * n0.y, n0.x * c1 - n1.x * c0) / det;
}

fn pixel_span(lo: f32, hi: f32) -> f32 {
    // Pixels whose centre i + 0.5 lies in [lo, hi], clipped to the viewport.
    let r = f32(grid.resolution);
    let first = max(ceil(lo - 0.5), 0.0);
    let last = min(floor(hi - 0.5), r - 1.0);
    return max(last - first + 1.0, 0.0);
}

@compute @workgroup_size(256)
fn setup(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
         @builtin(local_invocation_index) lid: u32) {
    let t = linear_id(wid, nwg, lid);
    if t >= grid.tri_count { return; }
    let i0 = indices[3u * t];
    let i1 = indices[3u * t + 1u];
    let i2 = indices[3u * t + 2u];
    let p0 = vertex(i0);
    let p1 = vertex(i1);
    let p2 = vertex(i2);
    let e0 = p1 - p0;
    let e1 = p2 - p0;
    let c = cross(e0, e1);
    let bmin = min(p0, min(p1, p2));
    let bmax = max(p0, max(p1, p2));
    let ext = bmax - bmin;
    let clen = length(c);
    let degenerate = !(clen > 1e-12 * max(dot(e0, e0), dot(e1, e1))) || clen == 0.0;

    var axis = 2u;
    if degenerate {
        // A segment or point: project along the axis where it is thinnest.
        if ext.x <= ext.y && ext.x <= ext.z { axis = 0u; } else if ext.y <= ext.z { axis = 1u; }
    } else {
        let a = abs(c);
        if a.x >= a.y && a.x >= a.z { axis = 0u; } else if a.y >= a.z { axis = 1u; }
    }
    var n = vec3<f32>(0.0);
    if !degenerate { n = c / clen; }
    // Bound of the depth error of the plane through p0 with the rounded normal, anywhere in the
    // triangle's box: large for slivers, whose depth range then falls back to the box.
    let de = f32(grid.resolution) * 3e-7 + 1e-7;
    let emax2 = max(dot(e0, e0), max(dot(e1, e1), dot(e1 - e0, e1 - e0)));
    var depth_err = 1e30;
    if !degenerate { depth_err = min(6.0 * emax2 * de / clen, 1e30); }

    // Projected triangle in pixels, counter-clockwise.
    let q0 = to_uvw(p0, axis).xy;
    var q1 = to_uvw(p1, axis).xy;
    var q2 = to_uvw(p2, axis).xy;
    let area2 = cross2(q1 - q0, q2 - q0);
    if area2 < 0.0 {
        let tmp = q1;
        q1 = q2;
        q2 = tmp;
    }
    let ub = to_uvw(bmin, axis);
    let vb = to_uvw(bmax, axis);
    let lo = ub.xy - vec2<f32>(DILATE);
    let hi = vb.xy + vec2<f32>(DILATE);

    // Edge lines pushed out by DILATE pixels in L-infinity: n.x = n.q + DILATE * |n|_1.
    let n0 = vec2<f32>(q1.y - q0.y, q0.x - q1.x);
    let n1 = vec2<f32>(q2.y - q1.y, q1.x - q2.x);
    let n2 = vec2<f32>(q0.y - q2.y, q2.x - q0.x);
    let c0 = dot(n0, q0) + DILATE * (abs(n0.x) + abs(n0.y));
    let c1 = dot(n1, q1) + DILATE * (abs(n1.x) + abs(n1.y));
    let c2 = dot(n2, q2) + DILATE * (abs(n2.x) + abs(n2.y));
    let d0 = meet(n2, c2, n0, c0);
    let d1 = meet(n0, c0, n1, c1);
    let d2 = meet(n1, c1, n2, c2);
    let dil_area = 0.5 * abs(cross2(d1 - d0, d2 - d0));
    let box_area = (hi.x - lo.x) * (hi.y - lo.y);
    let perim = length(d1 - d0) + length(d2 - d1) + length(d0 - d2);
    // The dilated triangle is trusted only where its corners are well defined: a clear 2-D
    // orientation and corners at most SPIKE pixels beyond the box (no near-parallel edges).
    let emax2d = max(dot(n0, n0), max(dot(n1, n1), dot(n2, n2)));
    let well = abs(area2) > 1e-3 * emax2d;
    let blo = lo - vec2<f32>(SPIKE);
    let bhi = hi + vec2<f32>(SPIKE);
    let spikes_ok = all(d0 >= blo) && all(d0 <= bhi) && all(d1 >= blo) && all(d1 <= bhi) && all(d2 >= blo)
        && all(d2 <= bhi);
    var use_box = degenerate || !well || !spikes_ok || !(dil_area <= box_area) || !(perim < 1e30);
    // A tile of a tiled build that cuts the triangle's box: its part of the box is the cheaper
    // cover (the fragment shader's tests, not the polygon, decide which voxels are emitted).
    var blo_px = lo;
    var bhi_px = hi;
    // Exact only while the fragment shader's tolerance stays inside the dilation (pixel centres
    // within 0.5 + eps of an edge lie in the dilated polygon and its box): R up to 8192 or so;
    // beyond, a tile rasterizes what the whole grid would, clipped in the fragment shader.
    let tiled = any(grid.clip_lo != vec3<u32>(0u)) || any(grid.clip_hi != vec3<u32>(grid.resolution));
    if tiled && within_dilation(grid.eps) {
        let clo = max(lo, to_uvw(vec3<f32>(grid.clip_lo), axis).xy);
        let chi = max(clo, min(hi, to_uvw(vec3<f32>(grid.clip_hi), axis).xy));
        let cut = (chi.x - clo.x) * (chi.y - clo.y);
        if cut < select(dil_area, box_area, use_box) {
            use_box = true;
            blo_px = clo;
            bhi_px = chi;
        }
    }

    var tri: Tri;
    var info = axis;
    if degenerate { info |= INFO_DEGENERATE; }
    if grid.batched != 0u { info |= vertex_mesh[i0] << INFO_SLOT_SHIFT; }
    // The plane-only test inside the projected triangle needs a trustworthy normal.
    if !degenerate && abs(area2) >= 4.0 && depth_err < grid.eps { info |= INFO_INTERIOR_OK; }
    tri.p0 = vec4<f32>(p0, bitcast<f32>(info));
    tri.e0 = vec4<f32>(e0, bitcast<f32>(vertex_color(i0)));
    tri.e1 = vec4<f32>(e1, bitcast<f32>(vertex_color(i1)));
    tri.n = vec4<f32>(n, bitcast<f32>(vertex_color(i2)));
    tri.bmin = vec4<f32>(bmin, depth_err);
    tri.bmax = vec4<f32>(bmax, 0.0);
    let s0 = vertex_surface(i0);
    tri.st01 = vec4<f32>(s0.xy, vertex_surface(i1).xy);
    tri.st2 = vertex_surface(i2);
    tri.st2.z = s0.z;  // the triangle's texture: its first corner's (a part's corners share one)
    tri.st2.w = s0.w;

    if use_box {
        tri.poly[0] = vec4<f32>(blo_px, bhi_px.x, blo_px.y);
        tri.poly[1] = vec4<f32>(bhi_px, blo_px);
        tri.poly[2] = vec4<f32>(bhi_px, blo_px.x, bhi_px.y);
    } else {
        tri.poly[0] = vec4<f32>(d0, d1);
        tri.poly[1] = vec4<f32>(d2, d0);
        tri.poly[2] = vec4<f32>(d0, d0);
    }
    tris[t] = tri;

    // Upper bound of the fragments: pixels (lattice points of the dilated triangle are at most
    // area + perimeter / 2 + 1, and at most the pixels of its box) times voxels in depth.
    var pixels = pixel_span(blo_px.x, bhi_px.x) * pixel_span(blo_px.y, bhi_px.y);
    if !use_box {
        pixels = min(pixels, ceil(dil_area + 0.5 * perim + 3.0));
    }
    let wlo = to_uvw(bmin, axis).z;
    let whi = to_uvw(bmax, axis).z;
    let r = f32(grid.resolution);
    var depth = max(min(floor(whi + grid.eps), r - 1.0) - max(floor(wlo - grid.eps), 0.0) + 1.0, 0.0);
    if !degenerate {
        let nu = to_uvw(n, axis);
        let slope = (abs(nu.x) + abs(nu.y)) / abs(nu.z);
        depth = min(depth, floor(slope + 2.0 * (grid.eps + depth_err)) + 2.0);
    }
    // A tiled build emits only its tile's voxels: at most its pixels and depth on this axis.
    let clip = to_uvw(vec3<f32>(grid.clip_hi - grid.clip_lo), axis);
    pixels = min(pixels, clip.x * clip.y);
    depth = min(depth, clip.z);
    bounds[t] = u32(min(pixels * depth, 4.0e9));
}
