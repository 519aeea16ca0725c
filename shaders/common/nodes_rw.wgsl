// Node pages, read-write (with nodes_page.wgsl and nodes_get.wgsl).
@group(1) @binding(0) var<storage, read_write> nodes0: array<u32>;
@group(1) @binding(1) var<storage, read_write> nodes1: array<u32>;
@group(1) @binding(2) var<storage, read_write> nodes2: array<u32>;
@group(1) @binding(3) var<storage, read_write> nodes3: array<u32>;

fn node_set(i: u32, v: u32) {
    let j = node_page_index(i);
    switch i >> NODE_SHIFT {
        case 0u: { nodes0[j] = v; }
        case 1u: { nodes1[j] = v; }
        case 2u: { nodes2[j] = v; }
        default: { nodes3[j] = v; }
    }
}
