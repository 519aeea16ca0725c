// One brick of the brick pools (layout in common/octree.wgsl), shared by the stages that write
// bricks (each defines `store_texel` and `brick_pools`): per tile, the child tiles of the 3x3x3
// block of nodes around its parent (one shared descent of their ancestors), then for each pool the
// 4x4x4 child values around the parent's cube and each of the 27 texels as the mean of its 2x2x2.
// Written out with scalars only: lavapipe runs per-invocation arrays (and loops over them) slowly. For
// child offset s in 0..4 along an axis (coordinate 2p - 1 + s), the block index is [0, 1, 1, 2][s]
// and the octant bit [1, 0, 1, 0][s].

@group(0) @binding(0) var<storage, read> pool: BrickLayout;
@group(0) @binding(2) var<storage, read> tile_meta: array<vec2<u32>>;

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

// One of eight node words by a 3-bit index (a select tree: no array).
fn pick8(a0: u32, a1: u32, a2: u32, a3: u32, a4: u32, a5: u32, a6: u32, a7: u32, i: vec3<i32>) -> u32 {
    let x0 = select(a0, a1, i.x == 1);
    let x1 = select(a2, a3, i.x == 1);
    let x2 = select(a4, a5, i.x == 1);
    let x3 = select(a6, a7, i.x == 1);
    return select(select(x0, x1, i.y == 1), select(x2, x3, i.y == 1), i.z == 1);
}

// The word of the node of level k at c, child of one of the eight ancestors a* of level k - 1
// (the block from lo), or NONE.
fn from_ancestors(a0: u32, a1: u32, a2: u32, a3: u32, a4: u32, a5: u32, a6: u32, a7: u32, lo: vec3<i32>,
                  c: vec3<i32>, k: u32) -> u32 {
    if !in_grid(c, k) { return NONE; }
    return child_word(pick8(a0, a1, a2, a3, a4, a5, a6, a7, (c >> vec3<u32>(1u)) - lo), c);
}

// Child tile (0: none) of node word m.
fn tile_of(m: u32) -> u32 {
    if m == NONE { return 0u; }
    let w = node_get(m);
    return select(0u, w & NODE_CHILD, (w & NODE_FLAG) != 0u);
}


// Writes the brick of tile t (its parent node's 3x3x3 texels) through `store_texel(x, sum, k)` of the
// stage that includes this, x counted from `base` (the brick's first texel where it is stored).
fn write_brick(t: u32, base: vec3<u32>) {
    let m = tile_meta[t];
    let l = tile_meta_level(m);
    let p = vec3<i32>(tile_meta_coords(m));
    let d = l + 1u;
    // Ancestors of the 3x3x3 block at each level above l: at most 2 per axis, 8 scalars (a0 is
    // the block's low corner), one shared descent from the root.
    var lo = (p - vec3<i32>(1)) >> vec3<u32>(l);
    var a0 = select(NONE, 0u, all(lo + vec3<i32>(0, 0, 0) == vec3<i32>(0)));
    var a1 = select(NONE, 0u, all(lo + vec3<i32>(1, 0, 0) == vec3<i32>(0)));
    var a2 = select(NONE, 0u, all(lo + vec3<i32>(0, 1, 0) == vec3<i32>(0)));
    var a3 = select(NONE, 0u, all(lo + vec3<i32>(1, 1, 0) == vec3<i32>(0)));
    var a4 = select(NONE, 0u, all(lo + vec3<i32>(0, 0, 1) == vec3<i32>(0)));
    var a5 = select(NONE, 0u, all(lo + vec3<i32>(1, 0, 1) == vec3<i32>(0)));
    var a6 = select(NONE, 0u, all(lo + vec3<i32>(0, 1, 1) == vec3<i32>(0)));
    var a7 = select(NONE, 0u, all(lo + vec3<i32>(1, 1, 1) == vec3<i32>(0)));
    for (var k = 1u; k < l; k++) {
        let nlo = (p - vec3<i32>(1)) >> vec3<u32>(l - k);
        let nhi = (p + vec3<i32>(1)) >> vec3<u32>(l - k);
        let c0 = nlo + vec3<i32>(0, 0, 0);
        let n0 = select(NONE, from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, c0, k), all(c0 <= nhi));
        let c1 = nlo + vec3<i32>(1, 0, 0);
        let n1 = select(NONE, from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, c1, k), all(c1 <= nhi));
        let c2 = nlo + vec3<i32>(0, 1, 0);
        let n2 = select(NONE, from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, c2, k), all(c2 <= nhi));
        let c3 = nlo + vec3<i32>(1, 1, 0);
        let n3 = select(NONE, from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, c3, k), all(c3 <= nhi));
        let c4 = nlo + vec3<i32>(0, 0, 1);
        let n4 = select(NONE, from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, c4, k), all(c4 <= nhi));
        let c5 = nlo + vec3<i32>(1, 0, 1);
        let n5 = select(NONE, from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, c5, k), all(c5 <= nhi));
        let c6 = nlo + vec3<i32>(0, 1, 1);
        let n6 = select(NONE, from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, c6, k), all(c6 <= nhi));
        let c7 = nlo + vec3<i32>(1, 1, 1);
        let n7 = select(NONE, from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, c7, k), all(c7 <= nhi));
        a0 = n0; a1 = n1; a2 = n2; a3 = n3; a4 = n4; a5 = n5; a6 = n6; a7 = n7;
        lo = nlo;
    }
    // Child tiles of the 3x3x3 block around p (t111: this tile; level 0 has only the root).
    let t000 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(-1, -1, -1), l)), 0u, l == 0u);
    let t100 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(0, -1, -1), l)), 0u, l == 0u);
    let t200 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(1, -1, -1), l)), 0u, l == 0u);
    let t010 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(-1, 0, -1), l)), 0u, l == 0u);
    let t110 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(0, 0, -1), l)), 0u, l == 0u);
    let t210 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(1, 0, -1), l)), 0u, l == 0u);
    let t020 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(-1, 1, -1), l)), 0u, l == 0u);
    let t120 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(0, 1, -1), l)), 0u, l == 0u);
    let t220 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(1, 1, -1), l)), 0u, l == 0u);
    let t001 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(-1, -1, 0), l)), 0u, l == 0u);
    let t101 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(0, -1, 0), l)), 0u, l == 0u);
    let t201 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(1, -1, 0), l)), 0u, l == 0u);
    let t011 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(-1, 0, 0), l)), 0u, l == 0u);
    let t111 = t;
    let t211 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(1, 0, 0), l)), 0u, l == 0u);
    let t021 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(-1, 1, 0), l)), 0u, l == 0u);
    let t121 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(0, 1, 0), l)), 0u, l == 0u);
    let t221 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(1, 1, 0), l)), 0u, l == 0u);
    let t002 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(-1, -1, 1), l)), 0u, l == 0u);
    let t102 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(0, -1, 1), l)), 0u, l == 0u);
    let t202 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(1, -1, 1), l)), 0u, l == 0u);
    let t012 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(-1, 0, 1), l)), 0u, l == 0u);
    let t112 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(0, 0, 1), l)), 0u, l == 0u);
    let t212 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(1, 0, 1), l)), 0u, l == 0u);
    let t022 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(-1, 1, 1), l)), 0u, l == 0u);
    let t122 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(0, 1, 1), l)), 0u, l == 0u);
    let t222 = select(tile_of(from_ancestors(a0, a1, a2, a3, a4, a5, a6, a7, lo, p + vec3<i32>(1, 1, 1), l)), 0u, l == 0u);
    // The descent and the tiles above are shared by every pool.
    for (var k = 0u; k < brick_pools(); k++) {
        // Child values at 2p - 1 + (x, y, z).
        let v000 = child_value(t000, 7u, d, k);
        let v100 = child_value(t100, 6u, d, k);
        let v200 = child_value(t100, 7u, d, k);
        let v300 = child_value(t200, 6u, d, k);
        let v010 = child_value(t010, 5u, d, k);
        let v110 = child_value(t110, 4u, d, k);
        let v210 = child_value(t110, 5u, d, k);
        let v310 = child_value(t210, 4u, d, k);
        let v020 = child_value(t010, 7u, d, k);
        let v120 = child_value(t110, 6u, d, k);
        let v220 = child_value(t110, 7u, d, k);
        let v320 = child_value(t210, 6u, d, k);
        let v030 = child_value(t020, 5u, d, k);
        let v130 = child_value(t120, 4u, d, k);
        let v230 = child_value(t120, 5u, d, k);
        let v330 = child_value(t220, 4u, d, k);
        let v001 = child_value(t001, 3u, d, k);
        let v101 = child_value(t101, 2u, d, k);
        let v201 = child_value(t101, 3u, d, k);
        let v301 = child_value(t201, 2u, d, k);
        let v011 = child_value(t011, 1u, d, k);
        let v111 = child_value(t111, 0u, d, k);
        let v211 = child_value(t111, 1u, d, k);
        let v311 = child_value(t211, 0u, d, k);
        let v021 = child_value(t011, 3u, d, k);
        let v121 = child_value(t111, 2u, d, k);
        let v221 = child_value(t111, 3u, d, k);
        let v321 = child_value(t211, 2u, d, k);
        let v031 = child_value(t021, 1u, d, k);
        let v131 = child_value(t121, 0u, d, k);
        let v231 = child_value(t121, 1u, d, k);
        let v331 = child_value(t221, 0u, d, k);
        let v002 = child_value(t001, 7u, d, k);
        let v102 = child_value(t101, 6u, d, k);
        let v202 = child_value(t101, 7u, d, k);
        let v302 = child_value(t201, 6u, d, k);
        let v012 = child_value(t011, 5u, d, k);
        let v112 = child_value(t111, 4u, d, k);
        let v212 = child_value(t111, 5u, d, k);
        let v312 = child_value(t211, 4u, d, k);
        let v022 = child_value(t011, 7u, d, k);
        let v122 = child_value(t111, 6u, d, k);
        let v222 = child_value(t111, 7u, d, k);
        let v322 = child_value(t211, 6u, d, k);
        let v032 = child_value(t021, 5u, d, k);
        let v132 = child_value(t121, 4u, d, k);
        let v232 = child_value(t121, 5u, d, k);
        let v332 = child_value(t221, 4u, d, k);
        let v003 = child_value(t002, 3u, d, k);
        let v103 = child_value(t102, 2u, d, k);
        let v203 = child_value(t102, 3u, d, k);
        let v303 = child_value(t202, 2u, d, k);
        let v013 = child_value(t012, 1u, d, k);
        let v113 = child_value(t112, 0u, d, k);
        let v213 = child_value(t112, 1u, d, k);
        let v313 = child_value(t212, 0u, d, k);
        let v023 = child_value(t012, 3u, d, k);
        let v123 = child_value(t112, 2u, d, k);
        let v223 = child_value(t112, 3u, d, k);
        let v323 = child_value(t212, 2u, d, k);
        let v033 = child_value(t022, 1u, d, k);
        let v133 = child_value(t122, 0u, d, k);
        let v233 = child_value(t122, 1u, d, k);
        let v333 = child_value(t222, 0u, d, k);
        store_texel(base + vec3<u32>(0u, 0u, 0u), v000 + v100 + v010 + v110 + v001 + v101 + v011 + v111, k);
        store_texel(base + vec3<u32>(1u, 0u, 0u), v100 + v200 + v110 + v210 + v101 + v201 + v111 + v211, k);
        store_texel(base + vec3<u32>(2u, 0u, 0u), v200 + v300 + v210 + v310 + v201 + v301 + v211 + v311, k);
        store_texel(base + vec3<u32>(0u, 1u, 0u), v010 + v110 + v020 + v120 + v011 + v111 + v021 + v121, k);
        store_texel(base + vec3<u32>(1u, 1u, 0u), v110 + v210 + v120 + v220 + v111 + v211 + v121 + v221, k);
        store_texel(base + vec3<u32>(2u, 1u, 0u), v210 + v310 + v220 + v320 + v211 + v311 + v221 + v321, k);
        store_texel(base + vec3<u32>(0u, 2u, 0u), v020 + v120 + v030 + v130 + v021 + v121 + v031 + v131, k);
        store_texel(base + vec3<u32>(1u, 2u, 0u), v120 + v220 + v130 + v230 + v121 + v221 + v131 + v231, k);
        store_texel(base + vec3<u32>(2u, 2u, 0u), v220 + v320 + v230 + v330 + v221 + v321 + v231 + v331, k);
        store_texel(base + vec3<u32>(0u, 0u, 1u), v001 + v101 + v011 + v111 + v002 + v102 + v012 + v112, k);
        store_texel(base + vec3<u32>(1u, 0u, 1u), v101 + v201 + v111 + v211 + v102 + v202 + v112 + v212, k);
        store_texel(base + vec3<u32>(2u, 0u, 1u), v201 + v301 + v211 + v311 + v202 + v302 + v212 + v312, k);
        store_texel(base + vec3<u32>(0u, 1u, 1u), v011 + v111 + v021 + v121 + v012 + v112 + v022 + v122, k);
        store_texel(base + vec3<u32>(1u, 1u, 1u), v111 + v211 + v121 + v221 + v112 + v212 + v122 + v222, k);
        store_texel(base + vec3<u32>(2u, 1u, 1u), v211 + v311 + v221 + v321 + v212 + v312 + v222 + v322, k);
        store_texel(base + vec3<u32>(0u, 2u, 1u), v021 + v121 + v031 + v131 + v022 + v122 + v032 + v132, k);
        store_texel(base + vec3<u32>(1u, 2u, 1u), v121 + v221 + v131 + v231 + v122 + v222 + v132 + v232, k);
        store_texel(base + vec3<u32>(2u, 2u, 1u), v221 + v321 + v231 + v331 + v222 + v322 + v232 + v332, k);
        store_texel(base + vec3<u32>(0u, 0u, 2u), v002 + v102 + v012 + v112 + v003 + v103 + v013 + v113, k);
        store_texel(base + vec3<u32>(1u, 0u, 2u), v102 + v202 + v112 + v212 + v103 + v203 + v113 + v213, k);
        store_texel(base + vec3<u32>(2u, 0u, 2u), v202 + v302 + v212 + v312 + v203 + v303 + v213 + v313, k);
        store_texel(base + vec3<u32>(0u, 1u, 2u), v012 + v112 + v022 + v122 + v013 + v113 + v023 + v123, k);
        store_texel(base + vec3<u32>(1u, 1u, 2u), v112 + v212 + v122 + v222 + v113 + v213 + v123 + v223, k);
        store_texel(base + vec3<u32>(2u, 1u, 2u), v212 + v312 + v222 + v322 + v213 + v313 + v223 + v323, k);
        store_texel(base + vec3<u32>(0u, 2u, 2u), v022 + v122 + v032 + v132 + v023 + v123 + v033 + v133, k);
        store_texel(base + vec3<u32>(1u, 2u, 2u), v122 + v222 + v132 + v232 + v123 + v223 + v133 + v233, k);
        store_texel(base + vec3<u32>(2u, 2u, 2u), v222 + v322 + v232 + v332 + v223 + v323 + v233 + v333, k);
    }
}
