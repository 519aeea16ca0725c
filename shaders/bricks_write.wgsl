// Writes every brick of the brick pool (pool in common/octree.wgsl): per tile, the 3x3x3 block
// of nodes around its parent is found with one shared top-down descent, the 4x4x4 child values
// around the parent's cube are gathered, and each of the 27 texels is the mean of its 2x2x2.

@group(0) @binding(0) var<uniform> pool: BrickLayout;
@group(0) @binding(2) var<storage, read> tile_meta: array<vec2<u32>>;
struct Slabs {
    first_tile: u32,   // first tile of the first slab of this range
    end_tile: u32,
    row_words: u32,    // texture row pitch in the buffer, in texels (256-byte aligned)
    height: u32,       // texture height in texels
}
@group(0) @binding(6) var<uniform> slabs: Slabs;
@group(0) @binding(7) var<storage, read_write> texels: array<u32>;

fn in_grid(c: vec3<i32>, k: u32) -> bool {
    return all(c >= vec3<i32>(0)) && all(c < vec3<i32>(1 << k));
}

// The word of the child of node word `parent` that has coordinates c (NONE if there is none).
fn child_word(parent: u32, c: vec3<i32>) -> u32 {
    if parent == NONE { return NONE; }
    let w = node_get(parent);
    let child = w & NODE_CHILD;
    if (w & NODE_FLAG) == 0u || child == 0u { return NONE; }
    return child * 8u + octant_of(vec3<u32>(c));
}

fn offset2(o: u32) -> vec3<i32> {
    return vec3<i32>(vec3<u32>(o, o >> 1u, o >> 2u) & vec3<u32>(1u));
}

fn offset3(o: u32) -> vec3<i32> {
    return vec3<i32>(i32(o % 3u), i32((o / 3u) % 3u), i32(o / 9u));
}

// Node words of the 3x3x3 nodes of level l around p (NONE where empty or outside). Above level
// l the ancestors of that block span at most 2 nodes per axis, so one descent serves all 27.
fn find_block(p: vec3<i32>, l: u32) -> array<u32, 27> {
    var out: array<u32, 27>;
    var lo = (p - vec3<i32>(1)) >> vec3<u32>(l);
    var anc: array<u32, 8>;
    for (var o = 0u; o < 8u; o++) {
        anc[o] = select(NONE, 0u, all(lo + offset2(o) == vec3<i32>(0)));
    }
    if l == 0u {
        for (var o = 0u; o < 27u; o++) {
            out[o] = select(NONE, 0u, all(p - vec3<i32>(1) + offset3(o) == vec3<i32>(0)));
        }
        return out;
    }
    for (var k = 1u; k < l; k++) {
        let nlo = (p - vec3<i32>(1)) >> vec3<u32>(l - k);
        var next: array<u32, 8>;
        for (var o = 0u; o < 8u; o++) {
            let c = nlo + offset2(o);
            var r = NONE;
            if in_grid(c, k) {
                let pi = (c >> vec3<u32>(1u)) - lo;
                r = child_word(anc[pi.x + 2 * pi.y + 4 * pi.z], c);
            }
            next[o] = r;
        }
        anc = next;
        lo = nlo;
    }
    for (var o = 0u; o < 27u; o++) {
        let c = p - vec3<i32>(1) + offset3(o);
        var r = NONE;
        if in_grid(c, l) {
            let pi = (c >> vec3<u32>(1u)) - lo;
            r = child_word(anc[pi.x + 2 * pi.y + 4 * pi.z], c);
        }
        out[o] = r;
    }
    return out;
}

@compute @workgroup_size(256)
fn write_bricks(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                @builtin(local_invocation_index) lid: u32) {
    let t = slabs.first_tile + linear_id(wid, nwg, lid);
    if t < 1u || t >= slabs.end_tile { return; }
    let m = tile_meta[t];
    let l = tile_meta_level(m);
    let p = vec3<i32>(tile_meta_coords(m));
    let block = find_block(p, l);
    // Child values (level l + 1) at coordinates 2p - 1 .. 2p + 2.
    var vals: array<vec4<f32>, 64>;
    for (var v = 0u; v < 64u; v++) {
        let q = 2 * p - vec3<i32>(1) + vec3<i32>(i32(v & 3u), i32((v >> 2u) & 3u), i32(v >> 4u));
        let bi = (q >> vec3<u32>(1u)) - (p - vec3<i32>(1));
        let w = child_word(block[bi.x + 3 * bi.y + 9 * bi.z], q);
        var value = vec4<f32>(0.0);
        if w != NONE { value = node_value(w, l + 1u); }
        vals[v] = value;
    }
    let base = brick_origin(t, pool) - vec3<u32>(0u, 0u, 3u * (slabs.first_tile / (pool.cols * pool.rows)));
    for (var o = 0u; o < 27u; o++) {
        let e = vec3<u32>(offset3(o));
        var sum = vec4<f32>(0.0);
        for (var c = 0u; c < 8u; c++) {
            let s = e + vec3<u32>(offset2(c));
            sum += vals[s.x + 4u * s.y + 16u * s.z];
        }
        let x = base + e;
        texels[(x.z * slabs.height + x.y) * slabs.row_words + x.x] = pack4x8unorm(sum * 0.125);
    }
}
