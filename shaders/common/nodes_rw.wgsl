// Node pages, read-write (with nodes_page.wgsl and nodes_get.wgsl).
@group(0) @binding(16) var<storage, read_write> nodes0: array<u32>;
@group(0) @binding(17) var<storage, read_write> nodes1: array<u32>;
@group(0) @binding(18) var<storage, read_write> nodes2: array<u32>;
@group(0) @binding(19) var<storage, read_write> nodes3: array<u32>;

fn node_set(i: u32, v: u32) {
    let j = node_page_index(i);
    switch i >> NODE_SHIFT {
        case 0u: { nodes0[j] = v; }
        case 1u: { nodes1[j] = v; }
        case 2u: { nodes2[j] = v; }
        default: { nodes3[j] = v; }
    }
}
