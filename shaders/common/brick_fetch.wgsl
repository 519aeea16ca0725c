// The albedo / opacity brick pool (rgba8unorm) for common/octree_lookup.wgsl.

@group(2) @binding(2) var bricks: texture_3d<f32>;

fn fetch_brick(texel: vec3<f32>) -> vec4<f32> {
    return textureSampleLevel(bricks, trilinear, texel / vec3<f32>(textureDimensions(bricks)), 0.0);
}
