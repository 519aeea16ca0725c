// The node pool, paged: node word i lives in page i >> NODE_SHIFT (bindings 16-19), so a pool
// may exceed one storage binding (128 MiB on lavapipe). NODE_SHIFT is set per device at pipeline
// creation; unused pages are bound to a small dummy buffer.

override NODE_SHIFT: u32 = 24u;

fn node_page_index(i: u32) -> u32 {
    return i & ((1u << NODE_SHIFT) - 1u);
}

@group(0) @binding(16) var<storage, read> nodes0: array<u32>;
@group(0) @binding(17) var<storage, read> nodes1: array<u32>;
@group(0) @binding(18) var<storage, read> nodes2: array<u32>;
@group(0) @binding(19) var<storage, read> nodes3: array<u32>;

fn node_get(i: u32) -> u32 {
    let j = node_page_index(i);
    switch i >> NODE_SHIFT {
        case 0u: { return nodes0[j]; }
        case 1u: { return nodes1[j]; }
        case 2u: { return nodes2[j]; }
        default: { return nodes3[j]; }
    }
}
