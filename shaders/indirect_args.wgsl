// Writes the workgroup counts of the octree build's dispatches from GPU counters, so the build
// runs level after level without a read-back to the CPU. args: [fragments | create | init | unique].

@group(0) @binding(0) var<storage, read> grid: GridParams;
@group(0) @binding(1) var<storage, read_write> counters: array<atomic<u32>>;
@group(0) @binding(2) var<storage, read_write> args: array<u32>;

fn write_args(slot: u32, n: u32) {
    let a = dispatch_args(n);
    args[slot * 4u] = a.x;
    args[slot * 4u + 1u] = a.y;
    args[slot * 4u + 2u] = a.z;
}

@compute @workgroup_size(1)
fn fragment_args() {
    write_args(0u, min(atomicLoad(&counters[C_FRAGS]), grid.frag_capacity));
}

// After the unique step (octree_unique.wgsl): the levels' list of one fragment per voxel.
@compute @workgroup_size(1)
fn unique_args() {
    write_args(3u, min(atomicLoad(&counters[C_UNIQUE]), grid.frag_capacity));
}

// After a level's flag step: the create list's size; remembers where the new tiles will start.
@compute @workgroup_size(1)
fn create_args() {
    write_args(1u, min(atomicLoad(&counters[C_FLAGGED]), grid.list_capacity));
    atomicStore(&counters[C_TILES_BEFORE], min(atomicLoad(&counters[C_NODE_TILES]), grid.node_capacity));
}

// After a level's create step: eight words per new tile; the create list is emptied.
@compute @workgroup_size(1)
fn init_args() {
    let end = min(atomicLoad(&counters[C_NODE_TILES]), grid.node_capacity);
    write_args(2u, (end - atomicLoad(&counters[C_TILES_BEFORE])) * 8u);
    atomicStore(&counters[C_FLAGGED], 0u);
}
