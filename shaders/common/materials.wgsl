// A scene material (mirrors `GpuMaterial` in crate::render::geometry): glTF metallic-roughness
// factors, F0 = 0.08 * specular for dielectrics, emission as radiance; its maps are apart
// (common/textures.wgsl's MapSlot, SLOTS of them per material).

struct Material {
    base_color: vec3<f32>,
    metallic: f32,
    emissive: vec3<f32>,
    roughness: f32,
    specular: f32,
    double_sided: u32,     // 0: the camera does not see it from behind (glTF doubleSided false)
    alpha: f32,            // the base colour's alpha factor
    alpha_cutoff: f32,
    normal_scale: f32,
    occlusion_strength: f32,
    alpha_mode: u32,       // ALPHA_OPAQUE, ALPHA_MASK, ALPHA_BLEND
    unlit: u32,            // KHR_materials_unlit: shows its base colour, unlit
}

const ALPHA_MASK: u32 = 1u;
const ALPHA_BLEND: u32 = 2u;
// The maps' order (crate::render::textures::SLOTS).
const SLOTS: u32 = 5u;
const MAP_BASE_COLOR: u32 = 0u;
const MAP_METALLIC_ROUGHNESS: u32 = 1u;
const MAP_NORMAL: u32 = 2u;
const MAP_OCCLUSION: u32 = 3u;
const MAP_EMISSIVE: u32 = 4u;
