// Shared by the octree's value stages: node lookups and the brick pool's layout.
//
// Bricks: Crassin's 3x3x3 node-centred bricks. Node tile t (the 2x2x2 children of node n, level l)
// owns brick t, which covers n's cube: texel (i, j, k), i in {0, 1, 2}, lies at n's corner plus
// (i, j, k) half edges, i.e. on the corners of n's children (level d = l + 1), and holds the mean of
// the 2x2x2 level-d voxels around that point (empty voxels count as zero). Texels on n's faces are
// thus shared with the neighbours' bricks and hold the same value in both, so hardware trilinear
// filtering is continuous across brick and node boundaries; the centre texel is n's own box-filtered
// (MIP-mapped) value. Values are RGBA with colour premultiplied by opacity (a voxel has opacity 1).

const NONE: u32 = 0xffffffffu;
const PI: f32 = 3.14159265358979;

struct BrickLayout {
    cols: u32,       // bricks per texture row
    rows: u32,       // rows per slab
    count: u32,      // tiles (bricks) in use, including tile 0, which holds only the root
    levels: u32,
}

fn brick_origin(t: u32, b: BrickLayout) -> vec3<u32> {
    return 3u * vec3<u32>(t % b.cols, (t / b.cols) % b.rows, t / (b.cols * b.rows));
}

fn octant_of(c: vec3<u32>) -> u32 {
    let o = c & vec3<u32>(1u);
    return o.x | (o.y << 1u) | (o.z << 2u);
}

// After the build, a leaf's node word holds its voxel's mean normal (the fragments' face normals),
// octahedral-encoded in 2 x 15 bits (0: none, where they cancel); during the build, its voxel index.
fn encode_normal(n: vec3<f32>) -> u32 {
    let l1 = abs(n.x) + abs(n.y) + abs(n.z);
    if l1 < 1e-6 { return 0u; }
    var p = n.xy / l1;
    if n.z < 0.0 {
        p = (vec2<f32>(1.0) - abs(p.yx)) * select(vec2<f32>(-1.0), vec2<f32>(1.0), p >= vec2<f32>(0.0));
    }
    let q = vec2<u32>(round((clamp(p, vec2<f32>(-1.0), vec2<f32>(1.0)) * 0.5 + 0.5) * 32766.0)) + vec2<u32>(1u);
    return q.x | (q.y << 15u);
}

fn decode_normal(w: u32) -> vec3<f32> {
    let q = vec2<u32>(w & 0x7fffu, (w >> 15u) & 0x7fffu);
    if q.x == 0u { return vec3<f32>(0.0); }
    let p = (vec2<f32>(q - vec2<u32>(1u)) / 32766.0) * 2.0 - 1.0;
    var n = vec3<f32>(p, 1.0 - abs(p.x) - abs(p.y));
    if n.z < 0.0 {
        n = vec3<f32>((vec2<f32>(1.0) - abs(n.yx)) * select(vec2<f32>(-1.0), vec2<f32>(1.0), n.xy >= vec2<f32>(0.0)), n.z);
    }
    return normalize(n);
}
