// Shadow maps: the scene's triangles rasterized into one depth layer per draw (the instance index
// names the layer's view-projection), vertex pulling from the scene's position and index buffers.

@group(0) @binding(0) var<storage, read> positions: array<f32>;
@group(0) @binding(1) var<storage, read> indices: array<u32>;
@group(0) @binding(2) var<storage, read> shadow_mats: array<mat4x4<f32>>;

@vertex
fn vs(@builtin(vertex_index) vi: u32, @builtin(instance_index) layer: u32) -> @builtin(position) vec4<f32> {
    let v = indices[vi];
    let p = vec3<f32>(positions[3u * v], positions[3u * v + 1u], positions[3u * v + 2u]);
    return shadow_mats[layer] * vec4<f32>(p, 1.0);
}
