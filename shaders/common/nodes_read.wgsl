// Node pages, read-only (with nodes_page.wgsl and nodes_get.wgsl).
@group(0) @binding(16) var<storage, read> nodes0: array<u32>;
@group(0) @binding(17) var<storage, read> nodes1: array<u32>;
@group(0) @binding(18) var<storage, read> nodes2: array<u32>;
@group(0) @binding(19) var<storage, read> nodes3: array<u32>;
