// Shared by every voxelization stage: the grid parameters, the voxel-fragment record and the
// node-pool encoding. Rust mirrors `GridParams` in `voxelize/grid.rs`.

struct GridParams {
    origin: vec3<f32>,
    inv_h: f32,           // voxels per world unit: R / size
    resolution: u32,
    levels: u32,          // octree depth L, 2^L >= resolution
    mode: u32,            // 0 = thin, 1 = conservative
    tri_count: u32,       // triangles in the current batch
    frag_capacity: u32,   // entries in the fragment list
    node_capacity: u32,   // node tiles in the node pool
    voxel_capacity: u32,  // voxels the voxel store and accumulators hold
    eps: f32,             // conservative tolerance in voxels (covers f32 rounding)
    has_colors: u32,
    voxel_count: u32,     // voxels to compact
    list_capacity: u32,   // entries in the create list
    has_surface: u32,     // the mesh's vertices carry texture coordinates and entries
    clip_lo: vec3<u32>,   // the voxels kept: clip_lo <= c < clip_hi (a tiled build's tile)
    clip_hi: vec3<u32>,
    chunk_start: u32,     // the raster chunk's triangles: chunk_start <= t < chunk_end of the batch
    chunk_end: u32,
    small_pixels: u32,    // triangles of at most this many pixels go through the compute pass
    hash_mask: u32,       // slots of the insertion's hash table of voxels, minus 1 (a power of 2)
    batched: u32,         // 1: many meshes, each on its own grid in a slot of this one (below)
    slot_bits: u32,       // log2 of the slots a side
    slot_scale: u32,      // log2 of a slot's side in voxels (its grid's resolution, rounded up)
}

// counters[] indices
const C_FRAGS: u32 = 0u;       // fragments emitted (may exceed capacity: then FLAG_FRAG_OVERFLOW)
const C_NODE_TILES: u32 = 1u;  // node tiles allocated (tile 0 holds the root)
const C_VOXELS: u32 = 2u;      // voxels allocated (dense ids 0..)
const C_FLAGS: u32 = 3u;
const C_FLAGGED: u32 = 4u;       // nodes newly flagged at the current level (the create list)
const C_TILES_BEFORE: u32 = 5u;  // node tiles before the current level's create step
const C_UNIQUE: u32 = 6u;        // the chunk's voxels (one fragment each: octree_unique.wgsl)

const FLAG_FRAG_OVERFLOW: u32 = 1u;
const FLAG_NODE_OVERFLOW: u32 = 2u;
const FLAG_VOXEL_OVERFLOW: u32 = 4u;

// A node word: bit 31 = reached by a fragment, bits 0..30 = child tile index (0 = none), or for
// nodes of the finest level (voxels) the voxel's index in the voxel store.
const NODE_FLAG: u32 = 0x80000000u;
const NODE_CHILD: u32 = 0x7fffffffu;

// A batch of meshes (grid.batched) voxelizes each on its own grid, in local voxel coordinates,
// and places its fragments in its slot of one octree: slot s lies at (s % S, s / S % S, s / S^2)
// slots of 2^slot_scale voxels, S = 2^slot_bits slots a side.
fn slot_offset(s: u32, bits: u32, scale: u32) -> vec3<u32> {
    let m = (1u << bits) - 1u;
    return vec3<u32>(s & m, (s >> bits) & m, s >> (2u * bits)) << vec3<u32>(scale);
}

fn slot_of(c: vec3<u32>, bits: u32, scale: u32) -> u32 {
    let q = c >> vec3<u32>(scale);
    return q.x | (q.y << bits) | (q.z << (2u * bits));
}

// Tile metadata: the coordinates and level of the node whose children the tile holds.
fn pack_tile_meta(c: vec3<u32>, lvl: u32) -> vec2<u32> {
    return vec2<u32>(c.x | (c.y << 16u), c.z | (lvl << 16u));
}

fn tile_meta_coords(m: vec2<u32>) -> vec3<u32> {
    return vec3<u32>(m.x & 0xffffu, m.x >> 16u, m.y & 0xffffu);
}

fn tile_meta_level(m: vec2<u32>) -> u32 {
    return m.y >> 16u;
}

// Octant of finest-level coordinates c among the children of their node at `lvl`.
fn octant_at(c: vec3<u32>, lvl: u32, levels: u32) -> u32 {
    let s = levels - 1u - lvl;
    return ((c.x >> s) & 1u) | (((c.y >> s) & 1u) << 1u) | (((c.z >> s) & 1u) << 2u);
}

// Voxel fragment: x | y << 16, z | coverage mask << 16, RGBA8 colour, normal as 3 x 10-bit snorm.
fn pack_coords(c: vec3<u32>, mask: u32) -> vec2<u32> {
    return vec2<u32>(c.x | (c.y << 16u), c.z | (mask << 16u));
}

fn unpack_coords(f: vec4<u32>) -> vec3<u32> {
    return vec3<u32>(f.x & 0xffffu, f.x >> 16u, f.y & 0xffffu);
}

fn pack_normal(n: vec3<f32>) -> u32 {
    let q = vec3<u32>(vec3<i32>(round(clamp(n, vec3(-1.0), vec3(1.0)) * 511.0)) + vec3<i32>(512));
    return q.x | (q.y << 10u) | (q.z << 20u);
}

fn unpack_normal_fixed(p: u32) -> vec3<i32> {
    return vec3<i32>(vec3<u32>(p & 0x3ffu, (p >> 10u) & 0x3ffu, (p >> 20u) & 0x3ffu)) - vec3<i32>(512);
}

// Indirect dispatch args for n invocations of `width`-wide workgroups, folded into x * y
// workgroups (x <= 65535) as `linear_id_of` reads them.
fn dispatch_args_of(n: u32, width: u32) -> vec3<u32> {
    let groups = (n + width - 1u) / width;
    let x = min(groups, 65535u);
    return vec3<u32>(x, select((groups + x - 1u) / max(x, 1u), 0u, groups == 0u), 1u);
}

// The same for 256-wide workgroups.
fn dispatch_args(n: u32) -> vec3<u32> {
    return dispatch_args_of(n, 256u);
}

// Linear invocation index of a (possibly 2-D) dispatch of `width`-wide workgroups.
fn linear_id_of(wid: vec3<u32>, nwg: vec3<u32>, lid: u32, width: u32) -> u32 {
    return (wid.x + wid.y * nwg.x) * width + lid;
}

// The same for 256-wide workgroups.
fn linear_id(wid: vec3<u32>, nwg: vec3<u32>, lid: u32) -> u32 {
    return linear_id_of(wid, nwg, lid, 256u);
}
