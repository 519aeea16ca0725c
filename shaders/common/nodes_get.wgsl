// Reads node word i (pages declared read or read_write).
fn node_get(i: u32) -> u32 {
    let j = node_page_index(i);
    if NODE_PAGES == 1u { return nodes0[j]; }
    switch i >> NODE_SHIFT {
        case 0u: { return nodes0[j]; }
        case 1u: { return nodes1[j]; }
        case 2u: { return nodes2[j]; }
        default: { return nodes3[j]; }
    }
}

// Where a descent from the root towards finest voxel c (a tree of `levels` levels) stops: at the
// first empty (unflagged) node, or at the leaf. Its word index, level (`levels`: the leaf's) and
// node word; the voxel is filled iff the level is `levels` and the word is flagged.
fn descend(c: vec3<u32>, levels: u32) -> vec3<u32> {
    var n = 0u;
    var k = 0u;
    var w = node_get(0u);
    while (w & NODE_FLAG) != 0u && k < levels {
        n = (w & NODE_CHILD) * 8u + octant_at(c, k, levels);
        k += 1u;
        w = node_get(n);
    }
    return vec3<u32>(n, k, w);
}
