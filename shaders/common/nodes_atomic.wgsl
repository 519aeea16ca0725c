// Node pages with atomic access (with nodes_page.wgsl).
@group(1) @binding(0) var<storage, read_write> nodes0: array<atomic<u32>>;
@group(1) @binding(1) var<storage, read_write> nodes1: array<atomic<u32>>;
@group(1) @binding(2) var<storage, read_write> nodes2: array<atomic<u32>>;
@group(1) @binding(3) var<storage, read_write> nodes3: array<atomic<u32>>;

fn node_load(i: u32) -> u32 {
    let j = node_page_index(i);
    switch i >> NODE_SHIFT {
        case 0u: { return atomicLoad(&nodes0[j]); }
        case 1u: { return atomicLoad(&nodes1[j]); }
        case 2u: { return atomicLoad(&nodes2[j]); }
        default: { return atomicLoad(&nodes3[j]); }
    }
}

fn node_or(i: u32, v: u32) -> u32 {
    let j = node_page_index(i);
    switch i >> NODE_SHIFT {
        case 0u: { return atomicOr(&nodes0[j], v); }
        case 1u: { return atomicOr(&nodes1[j], v); }
        case 2u: { return atomicOr(&nodes2[j], v); }
        default: { return atomicOr(&nodes3[j], v); }
    }
}

fn node_and(i: u32, v: u32) -> u32 {
    let j = node_page_index(i);
    switch i >> NODE_SHIFT {
        case 0u: { return atomicAnd(&nodes0[j], v); }
        case 1u: { return atomicAnd(&nodes1[j], v); }
        case 2u: { return atomicAnd(&nodes2[j], v); }
        default: { return atomicAnd(&nodes3[j], v); }
    }
}
