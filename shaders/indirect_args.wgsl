// Writes the workgroup counts of the fragment dispatches from the fragment counter, so that the
// octree passes run without a read-back to the CPU.

@group(0) @binding(0) var<uniform> grid: GridParams;
@group(0) @binding(1) var<storage, read_write> counters: array<atomic<u32>>;
@group(0) @binding(2) var<storage, read_write> args: array<u32>;

@compute @workgroup_size(1)
fn fragment_args() {
    let n = min(atomicLoad(&counters[C_FRAGS]), grid.frag_capacity);
    let groups = (n + 255u) / 256u;
    let x = min(groups, 65535u);
    args[0] = x;
    args[1] = select((groups + x - 1u) / max(x, 1u), 0u, groups == 0u);
    args[2] = 1u;
}
