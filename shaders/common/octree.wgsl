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
