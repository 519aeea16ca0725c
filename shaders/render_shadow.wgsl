// Shadow maps: the scene's triangles rasterized into one depth layer per draw (the instance index
// names the layer's view-projection), vertex pulling from the scene's position and index buffers.
// Where a material is alpha MASKed (MASKED, set when the pipeline is made), the fragment stage
// cuts its holes as the G-buffer does: texels of the base colour's alpha below the cutoff cast no
// shadow. BLEND surfaces cast full shadows.

@group(0) @binding(0) var<storage, read> positions: array<f32>;
@group(0) @binding(1) var<storage, read> indices: array<u32>;
@group(0) @binding(2) var<storage, read> shadow_mats: array<mat4x4<f32>>;
@group(0) @binding(3) var<storage, read> uvs: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> colors: array<u32>;
@group(0) @binding(5) var<storage, read> tri_material: array<u32>;
@group(0) @binding(6) var<storage, read> materials: array<Material>;
@group(0) @binding(7) var<storage, read> maps: array<MapSlot>;

override MASKED: bool = false;

struct Varyings {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec4<f32>,
    @location(1) alpha: f32,
    @location(2) @interpolate(flat) material: u32,
}

@vertex
fn vs(@builtin(vertex_index) vi: u32, @builtin(instance_index) layer: u32) -> Varyings {
    let v = indices[vi];
    let p = vec3<f32>(positions[3u * v], positions[3u * v + 1u], positions[3u * v + 2u]);
    var out: Varyings;
    out.clip = shadow_mats[layer] * vec4<f32>(p, 1.0);
    if MASKED {
        let mat = tri_material[vi / 3u];
        out.uv = uvs[v];
        out.alpha = unpack4x8unorm(colors[v]).a * materials[mat].alpha;
        out.material = mat;
    }
    return out;
}

@fragment
fn fs(in: Varyings) {
    let uv_dx = dpdx(in.uv);
    let uv_dy = dpdy(in.uv);
    let mat = materials[in.material];
    if mat.alpha_mode != ALPHA_MASK { return; }
    let m = maps[in.material * SLOTS + MAP_BASE_COLOR];
    let a = in.alpha * sample_map(m, MAP_BASE_COLOR, in.uv, uv_dx, uv_dy, vec4<f32>(1.0)).a;
    if a < mat.alpha_cutoff { discard; }
}
