// Reads node word i (pages declared read or read_write).
fn node_get(i: u32) -> u32 {
    let j = node_page_index(i);
    switch i >> NODE_SHIFT {
        case 0u: { return nodes0[j]; }
        case 1u: { return nodes1[j]; }
        case 2u: { return nodes2[j]; }
        default: { return nodes3[j]; }
    }
}
