// One render pass over the large triangles of a chunk (those the compute pass,
// voxelize_compute.wgsl, listed), drawn indirectly with vertex pulling: six vertices a triangle
// (two raster triangles, see voxelize_setup.wgsl), projected along the triangle's dominant axis onto
// an R x R viewport. The fragment shader's only output is its side effect: voxel fragments appended
// to the fragment list. Depth is not rasterized (every triangle is drawn at z = 0.5, so nothing is
// clipped in depth); each fragment finds its voxels from the triangle's plane. A textured
// triangle's colour is its vertex colours times its texture (common/textures.wgsl) at the
// fragment, filtered to the voxel's footprint; texels whose alpha is below the triangle's cutoff
// are holes (TEXTURED, set when the pipeline is made, leaves the lookup out of meshes without).

// The triangles the compute pass left to the rasterizer (voxelize_compute.wgsl), drawn
// indirectly: six vertices each.
@group(0) @binding(4) var<storage, read> large: array<u32>;

struct VOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) @interpolate(flat) tri: u32,
}

@vertex
fn vs(@builtin(vertex_index) vi: u32) -> VOut {
    let t = large[vi / 6u];
    let corner = vi % 6u;
    let p = tris[t].poly[corner / 2u];
    var q = p.xy;
    if (corner & 1u) == 1u { q = p.zw; }
    let r = f32(grid.resolution);
    var out: VOut;
    out.pos = vec4<f32>(q.x * 2.0 / r - 1.0, 1.0 - q.y * 2.0 / r, 0.5, 1.0);
    out.tri = t;
    return out;
}

@fragment
fn fs_voxelize(in: VOut) {
    let tri = tris[in.tri];
    voxelize_pixel(tri, local(tri), floor(in.pos.xy));
}
