// The node pool, paged: node word i lives in page i >> NODE_SHIFT (group 1, the node pool's own
// bind group, declared by nodes_read / nodes_rw / nodes_atomic), so a pool may exceed one storage
// binding (128 MiB on lavapipe). NODE_SHIFT is set per device at pipeline creation; unused pages
// are bound to a small dummy buffer.

override NODE_SHIFT: u32 = 24u;
// Pages in use, where a pipeline is made for one built pool (the light and camera passes; the
// build's own stages, made before their pool exists, say 4). Only 1 changes anything: a read is
// then a plain load, where lavapipe runs every case of the page switch (the light pass's node
// reads: set_lights 0.95 -> 0.7 s; the cones' reads were not bound by it).
override NODE_PAGES: u32 = 4u;

fn node_page_index(i: u32) -> u32 {
    return i & ((1u << NODE_SHIFT) - 1u);
}
