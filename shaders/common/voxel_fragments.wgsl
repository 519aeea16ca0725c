// What the raster pass (voxelize_raster.wgsl) and the compute pass for small triangles
// (voxelize_compute.wgsl) share: the per-pixel voxelization of a set-up triangle. Both call
// `voxelize_pixel` for the pixels they cover, so a triangle emits the same fragments either way.

// Set when the pipeline is made for a mesh with textures: the lookup is left out of the rest.
override TEXTURED: bool = false;

@group(0) @binding(0) var<storage, read> grid: GridParams;
@group(0) @binding(1) var<storage, read> tris: array<Tri>;
@group(0) @binding(2) var<storage, read_write> frags: array<vec4<u32>>;
@group(0) @binding(3) var<storage, read_write> counters: array<atomic<u32>>;

// Standard 4x MSAA sample positions (Vulkan, D3D), y down like the framebuffer and v. The
// coverage mask is this pattern evaluated against the undilated triangle (the rasterizer's own
// sample mask would see the dilated one).
const SAMPLE0 = vec2<f32>(0.375, 0.125);
const SAMPLE1 = vec2<f32>(0.875, 0.375);
const SAMPLE2 = vec2<f32>(0.125, 0.625);
const SAMPLE3 = vec2<f32>(0.625, 0.875);

struct Local {
    axis: u32,
    slot: vec3<u32>,   // where a batch's mesh lies in the build's grid (0 outside batches)
    degenerate: bool,
    interior_ok: bool,
    p0: vec3<f32>,     // uvw
    e0: vec3<f32>,
    e1: vec3<f32>,
    n: vec3<f32>,
    bmin: vec3<f32>,
    bmax: vec3<f32>,
    depth_err: f32,
}

fn local(tri: Tri) -> Local {
    var l: Local;
    let info = bitcast<u32>(tri.p0.w);
    l.axis = info & 3u;
    l.slot = slot_offset(info >> INFO_SLOT_SHIFT, grid.slot_bits, grid.slot_scale);
    l.degenerate = (info & INFO_DEGENERATE) != 0u;
    l.interior_ok = (info & INFO_INTERIOR_OK) != 0u;
    l.p0 = to_uvw(tri.p0.xyz, l.axis);
    l.e0 = to_uvw(tri.e0.xyz, l.axis);
    l.e1 = to_uvw(tri.e1.xyz, l.axis);
    l.n = to_uvw(tri.n.xyz, l.axis);
    l.bmin = to_uvw(tri.bmin.xyz, l.axis);
    l.bmax = to_uvw(tri.bmax.xyz, l.axis);
    l.depth_err = tri.bmin.w;
    return l;
}

// Signed edge functions of the projected triangle at q (relative to p0), positive inside.
fn edges(l: Local, q: vec2<f32>) -> vec3<f32> {
    let b = l.e0.xy;
    let c = l.e1.xy;
    let s = select(-1.0, 1.0, cross2(b, c) >= 0.0);
    return s * vec3<f32>(cross2(b, q), cross2(c - b, q - b), cross2(-c, q - c));
}

fn inside(f: vec3<f32>) -> bool {
    return f.x >= 0.0 && f.y >= 0.0 && f.z >= 0.0;
}

// Depth of the triangle's plane at q (relative to p0, in the projection plane).
fn plane_depth(l: Local, q: vec2<f32>) -> f32 {
    return l.p0.z - (l.n.x * q.x + l.n.y * q.y) / l.n.z;
}

// Whether axis a separates the triangle (corners 0, p1, p2 on the axis) from the box of half-size
// `half` centred at c. A vanishing axis never separates.
fn separates(a: vec3<f32>, e0: vec3<f32>, e1: vec3<f32>, c: vec3<f32>, half: f32) -> bool {
    let p1 = dot(a, e0);
    let p2 = dot(a, e1);
    let d = dot(a, c);
    let r = half * (abs(a.x) + abs(a.y) + abs(a.z));
    return d - r > max(0.0, max(p1, p2)) || d + r < min(0.0, min(p1, p2));
}

// The cross product of box axis j with f.
fn box_cross(f: vec3<f32>, j: u32) -> vec3<f32> {
    if j == 0u { return vec3<f32>(0.0, -f.z, f.y); }
    if j == 1u { return vec3<f32>(f.z, 0.0, -f.x); }
    return vec3<f32>(-f.y, f.x, 0.0);
}

// Separating-axis test (Akenine-Moller) of the triangle against the voxel whose centre is c
// (xyz, relative to p0), the box grown by eps on every side, leaving out the three edge axes in
// the projection plane (`pixel_meets` tested them). Axes that vanish (degenerate triangles, edges
// of zero length) never separate, so segments and points are tested exactly. Written out without
// arrays or loops: lavapipe runs per-invocation arrays slowly.
fn overlaps(tri: Tri, c: vec3<f32>, axis: u32) -> bool {
    let half = 0.5 + grid.eps;
    let e0 = tri.e0.xyz;
    let e1 = tri.e1.xyz;
    if separates(tri.n.xyz, e0, e1, c, half) { return false; }
    let j1 = (axis + 1u) % 3u;
    let j2 = (axis + 2u) % 3u;
    let f1 = e1 - e0;
    return !(separates(box_cross(e0, j1), e0, e1, c, half) || separates(box_cross(e0, j2), e0, e1, c, half)
        || separates(box_cross(f1, j1), e0, e1, c, half) || separates(box_cross(f1, j2), e0, e1, c, half)
        || separates(box_cross(e1, j1), e0, e1, c, half) || separates(box_cross(e1, j2), e0, e1, c, half));
}

// Whether 2-D axis m separates the projected triangle (0, b, c) from the square of half-size
// `half` centred at qc.
fn separates2(m: vec2<f32>, b: vec2<f32>, c: vec2<f32>, qc: vec2<f32>, half: f32) -> bool {
    let pb = dot(m, b);
    let pc = dot(m, c);
    let d = dot(m, qc);
    let r = half * (abs(m.x) + abs(m.y));
    return d - r > max(0.0, max(pb, pc)) || d + r < min(0.0, min(pb, pc));
}

// The 2-D separating-axis test of the pixel square centred at qc (relative to p0, grown by eps)
// against the projected triangle, on its three edge normals; independent of orientation, so
// slivers and degenerate triangles are handled like the rest.
fn pixel_meets(l: Local, qc: vec2<f32>) -> bool {
    let half = 0.5 + grid.eps;
    let b = l.e0.xy;
    let c = l.e1.xy;
    return !(separates2(vec2<f32>(-b.y, b.x), b, c, qc, half)
        || separates2(vec2<f32>(b.y - c.y, c.x - b.x), b, c, qc, half)
        || separates2(vec2<f32>(-c.y, c.x), b, c, qc, half));
}

// Whether the triangle meets the segment of length 1 along x through the voxel centre c (all
// vectors relative to p0; callers permute the components to test the other axes).
fn crosses_x_line(n: vec3<f32>, e0: vec3<f32>, e1: vec3<f32>, c: vec3<f32>, tol: f32) -> bool {
    if n.x == 0.0 { return false; }  // parallel to the line
    let s = -dot(n, c) / n.x;
    if abs(s) > 0.5 + tol { return false; }
    // Inside the triangle in its projection along x (edge functions, either orientation); moving
    // along x leaves the crossing point's y and z those of c.
    let b2 = e0.yz;
    let c2 = e1.yz;
    let q2 = c.yz;
    let sgn = select(-1.0, 1.0, cross2(b2, c2) >= 0.0);
    let f = sgn * vec3<f32>(cross2(b2, q2), cross2(c2 - b2, q2 - b2), cross2(-c2, q2 - c2));
    let scale = tol * max(length(b2), length(c2));
    return f.x >= -scale && f.y >= -scale && f.z >= -scale;
}

// Whether the triangle crosses one of the three axis-aligned segments of length 1 through the
// voxel centre c (relative to p0). A voxel set holding every such voxel has no 6-connected path
// through a closed surface: such a path crosses it on a centre-to-centre segment, half of which
// belongs to each of the two voxels.
fn crosses_centre_lines(tri: Tri, c: vec3<f32>) -> bool {
    let n = tri.n.xyz;
    let e0 = tri.e0.xyz;
    let e1 = tri.e1.xyz;
    let tol = 1e-5 * (1.0 + length(c));
    return crosses_x_line(n, e0, e1, c, tol) || crosses_x_line(n.yzx, e0.yzx, e1.yzx, c.yzx, tol)
        || crosses_x_line(n.zxy, e0.zxy, e1.zxy, c.zxy, tol);
}

// Barycentric weights of the projected point q (relative to p0), clamped to the triangle.
fn barycentric(l: Local, q: vec2<f32>) -> vec3<f32> {
    let b = l.e0.xy;
    let c = l.e1.xy;
    let area = cross2(b, c);
    var w = vec3<f32>(1.0 / 3.0);
    if abs(area) > 1e-12 {
        let w1 = cross2(q, c) / area;
        let w2 = cross2(b, q) / area;
        w = max(vec3<f32>(1.0 - w1 - w2, w1, w2), vec3<f32>(0.0));
        w /= max(w.x + w.y + w.z, 1e-20);
    }
    return w;
}

fn texture_coords(tri: Tri, w: vec3<f32>) -> vec2<f32> {
    return w.x * tri.st01.xy + w.y * tri.st01.zw + w.z * tri.st2.xy;
}

// The fragment's colour at q (linear RGBA): vertex colours, times the texture where it has one.
fn fragment_color(tri: Tri, l: Local, q: vec2<f32>) -> vec4<f32> {
    let w = barycentric(l, q);
    var col = w.x * unpack4x8unorm(bitcast<u32>(tri.e0.w)) + w.y * unpack4x8unorm(bitcast<u32>(tri.e1.w))
        + w.z * unpack4x8unorm(bitcast<u32>(tri.n.w));
    let entry = bitcast<u32>(tri.st2.z);
    if TEXTURED && entry != NO_SURFACE {
        // The texture coordinates of the plane at the pixel's centre, not clamped to the
        // triangle: a pixel a neighbour shares (the conservative dilation's) reads the same texel
        // from both. One voxel's step along u and v of the projection plane is the footprint to
        // filter over.
        let st = texture_coords(tri, barycentric_unclamped(l, q));
        let dx = texture_coords(tri, barycentric_unclamped(l, q + vec2<f32>(1.0, 0.0))) - st;
        let dy = texture_coords(tri, barycentric_unclamped(l, q + vec2<f32>(0.0, 1.0))) - st;
        col *= sample_entry(entry, st, dx, dy);
    }
    return col;
}

// Barycentric weights without the clamp (for derivatives).
fn barycentric_unclamped(l: Local, q: vec2<f32>) -> vec3<f32> {
    let area = cross2(l.e0.xy, l.e1.xy);
    if abs(area) <= 1e-12 { return vec3<f32>(1.0 / 3.0); }
    let w1 = cross2(q, l.e1.xy) / area;
    let w2 = cross2(l.e0.xy, q) / area;
    return vec3<f32>(1.0 - w1 - w2, w1, w2);
}

// Appends voxels k0 + bit index of `bits` in column (pu, pv) to the fragment list.
fn emit(l: Local, pu: u32, pv: u32, k0: u32, bits: u32, mask: u32, color: u32, normal: u32) {
    let count = countOneBits(bits);
    if count == 0u { return; }
    let base = atomicAdd(&counters[C_FRAGS], count);
    if base + count > grid.frag_capacity {
        atomicOr(&counters[C_FLAGS], FLAG_FRAG_OVERFLOW);
        return;
    }
    var rest = bits;
    var slot = base;
    while rest != 0u {
        let b = firstTrailingBit(rest);
        rest &= rest - 1u;
        let c = vec3<u32>(from_uvw(vec3<f32>(f32(pu), f32(pv), f32(k0 + b)), l.axis)) + l.slot;
        let pc = pack_coords(c, mask);
        frags[slot] = vec4<u32>(pc.x, pc.y, color, normal);
        slot++;
    }
}

// The pixels whose columns `voxelize_pixel` may emit voxels for (its first tests, as integers):
// the triangle's box within eps, the viewport and a tiled build's tile. xy: first, zw: last.
fn pixel_box(l: Local) -> vec4<f32> {
    let clo = to_uvw(vec3<f32>(grid.clip_lo), l.axis).xy;
    let chi = to_uvw(vec3<f32>(grid.clip_hi), l.axis).xy;
    let lo = max(ceil(l.bmin.xy - grid.eps) - vec2<f32>(1.0), max(clo, vec2<f32>(0.0)));
    let hi = min(floor(l.bmax.xy + grid.eps), min(chi, vec2<f32>(f32(grid.resolution))) - vec2<f32>(1.0));
    return vec4<f32>(lo, hi);
}

// Appends the voxel fragments of pixel `pix` (its corner, in the projection plane) of the
// triangle `tri`, whose local frame is `l`.
fn voxelize_pixel(tri: Tri, l: Local, pix: vec2<f32>) {
    let eps = grid.eps;
    // Clip to the triangle's bounds: dilation overshoots at sharp corners.
    if any(pix + vec2<f32>(1.0) < l.bmin.xy - eps) || any(pix > l.bmax.xy + eps) { return; }
    let r0 = pix - l.p0.xy;
    if !pixel_meets(l, r0 + vec2<f32>(0.5)) { return; }
    let mask = select(0u, 1u, inside(edges(l, r0 + SAMPLE0))) | select(0u, 2u, inside(edges(l, r0 + SAMPLE1)))
        | select(0u, 4u, inside(edges(l, r0 + SAMPLE2))) | select(0u, 8u, inside(edges(l, r0 + SAMPLE3)));
    // Voxels in depth that the plane reaches over this pixel, within the triangle's bounds.
    var wlo = l.bmin.z;
    var whi = l.bmax.z;
    if !l.degenerate {
        let wc = plane_depth(l, r0 + vec2<f32>(0.5));
        let half = (0.5 + eps) * (abs(l.n.x) + abs(l.n.y)) / abs(l.n.z) + l.depth_err;
        wlo = max(wlo, wc - half);
        whi = min(whi, wc + half);
    }
    // A tiled build keeps its tile's voxels: the same fragments as the whole grid's, clipped.
    let clo = to_uvw(vec3<f32>(grid.clip_lo), l.axis);
    let chi = to_uvw(vec3<f32>(grid.clip_hi), l.axis);
    if any(pix < clo.xy) || any(pix >= chi.xy) { return; }
    let k0f = max(floor(wlo - eps), clo.z);
    let k1f = min(floor(whi + eps), chi.z - 1.0);
    if k0f > k1f { return; }
    let k0 = u32(k0f);
    let k1 = u32(k1f);
    let interior = l.interior_ok && inside(edges(l, r0)) && inside(edges(l, r0 + vec2<f32>(1.0, 0.0)))
        && inside(edges(l, r0 + vec2<f32>(0.0, 1.0))) && inside(edges(l, r0 + vec2<f32>(1.0, 1.0)));
    var rgba = fragment_color(tri, l, r0 + vec2<f32>(0.5));
    // The cutoff: above 0 MASK's (a hole below it), below 0 opaque (alpha ignored).
    if tri.st2.w > 0.0 && rgba.a < tri.st2.w { return; }
    if tri.st2.w < 0.0 { rgba.a = 1.0; }
    let color = pack4x8unorm(rgba);
    let normal = pack_normal(tri.n.xyz);
    // Candidates in blocks of 32; the plane test alone is exact inside the projected triangle.
    // Thin keeps the candidates whose centre lines the triangle crosses, a subset of conservative.
    let thin = grid.mode == 0u;
    var kb = k0;
    loop {
        let count = min(k1 - kb + 1u, 32u);
        var bits = select((1u << count) - 1u, 0xffffffffu, count == 32u);
        if !interior || thin {
            bits = 0u;
            for (var b = 0u; b < count; b++) {
                let centre = from_uvw(vec3<f32>(pix + vec2<f32>(0.5), f32(kb + b) + 0.5), l.axis) - tri.p0.xyz;
                if thin && !crosses_centre_lines(tri, centre) { continue; }
                if interior || overlaps(tri, centre, l.axis) { bits |= 1u << b; }
            }
        }
        emit(l, u32(pix.x), u32(pix.y), kb, bits, mask, color, normal);
        if k1 - kb < 32u { break; }
        kb += 32u;
    }
}
