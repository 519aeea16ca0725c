// A scene material (mirrors `GpuMaterial` in crate::render::geometry): glTF metallic-roughness
// factors, F0 = 0.08 * specular for dielectrics, emission as radiance.

struct Material {
    base_color: vec3<f32>,
    metallic: f32,
    emissive: vec3<f32>,
    roughness: f32,
    specular: f32,
    double_sided: u32,     // 0: the camera does not see it from behind (glTF doubleSided false)
    _pad1: f32,
    _pad2: f32,
}
