// Node pages, read-only (with nodes_page.wgsl and nodes_get.wgsl).
@group(1) @binding(0) var<storage, read> nodes0: array<u32>;
@group(1) @binding(1) var<storage, read> nodes1: array<u32>;
@group(1) @binding(2) var<storage, read> nodes2: array<u32>;
@group(1) @binding(3) var<storage, read> nodes3: array<u32>;
