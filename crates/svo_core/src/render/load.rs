//! Scenes from files: glTF 2.0 / GLB (meshes with their node transforms and shading normals,
//! metallic-roughness materials with their five maps, samplers, UV sets and texture transforms,
//! emission with KHR_materials_emissive_strength, its cameras (the first the scene's),
//! KHR_lights_punctual lights) and OBJ + MTL (Kd and map_Kd as colours, Ks / Ns as specular and
//! roughness, Ke as emission, `vn` as shading normals).

use super::animation::{self, rows, Animations};
use super::scene::{check_pose, AlphaMode, Light, LightKind, Material, Scene, IDENTITY};
use crate::camera::Camera;
use crate::error::{Result, SvoError};
use crate::mesh::{gltf_load, obj_load};
use crate::mesh::{Image, Texture, TextureSlot};
use glam::Vec3;
use std::path::Path;
use std::sync::Arc;

pub fn load_scene(path: impl AsRef<Path>) -> Result<Scene> {
    let path = path.as_ref();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let scene = match ext.as_str() {
        "gltf" | "glb" => load_gltf_scene(path)?,
        "obj" => load_obj_scene(path)?,
        _ => {
            return Err(SvoError::Format(format!(
                "{}: scenes are glTF (.gltf, .glb) or OBJ (.obj) files",
                path.display()
            )))
        }
    };
    scene.validate()?;
    Ok(scene)
}

fn load_gltf_scene(path: &Path) -> Result<Scene> {
    let (doc, buffers, images) = gltf_load::import(path)?;
    let mut scene = Scene::default();
    for name in gltf_load::unsupported(doc.extensions_used()) {
        scene.warnings.push(format!(
            "{}: the glTF extension {name} is not read: the scene loads without it",
            path.display()
        ));
    }
    // glTF texture index -> scene texture index, and image index -> its RGBA8 copy.
    let mut textures = SceneTextures::default();
    let mut anim = Animations {
        nodes: animation::read_nodes(&doc),
        clips: animation::read_clips(&doc, &buffers)?,
        ..Animations::default()
    };
    // The cameras by node, put in the file's node order after the walk.
    let mut cameras = Vec::new();
    gltf_load::walk(&doc, &mut |node, world| {
        // Animated nodes' meshes are dynamic parts in their node's space, placed by its world
        // matrix (a rest pose that flattens them stays baked, and static).
        let rest = rows(&world.as_dmat4());
        let moving = animation::moves(&anim.nodes, &anim.clips, node.index()) && check_pose(&rest).is_ok();
        if let Some(m) = node.mesh() {
            let prims: Vec<_> = m
                .primitives()
                .filter(|p| p.mode() == gltf::mesh::Mode::Triangles)
                .collect();
            let many = prims.len() > 1;
            for (k, prim) in prims.into_iter().enumerate() {
                let space = if moving { glam::Mat4::IDENTITY } else { world };
                let mut mesh = gltf_load::primitive(&prim, &buffers, space)?;
                let mat = prim.material();
                let material = material(&mat, &mut scene, &mut textures, &images);
                if let Some(normal_map) = material.maps[2] {
                    gltf_load::generate_tangents(&mut mesh, normal_map.uv_set as usize);
                }
                let name = part_name(&scene, node.name(), m.name(), many.then_some(k));
                let placed = if moving { &rest } else { &IDENTITY };
                scene.add_part(&mesh, placed, material, moving, Some(&name))?;
                if moving {
                    anim.parts.push((name, node.index()));
                }
            }
        }
        let origin = world.transform_point3(Vec3::ZERO);
        let forward = world.transform_vector3(Vec3::NEG_Z).normalize_or(Vec3::NEG_Z);
        if let Some(light) = node.light() {
            let (kind, inner, outer) = match light.kind() {
                gltf::khr_lights_punctual::Kind::Directional => (LightKind::Directional, 0.0, 0.0),
                gltf::khr_lights_punctual::Kind::Point => (LightKind::Point, 0.0, 0.0),
                gltf::khr_lights_punctual::Kind::Spot {
                    inner_cone_angle,
                    outer_cone_angle,
                } => (LightKind::Spot, inner_cone_angle, outer_cone_angle),
            };
            let c = light.color();
            scene.add_light(Light {
                kind,
                rgb: c.map(|v| v * light.intensity()),
                position: origin.into(),
                direction: forward.into(),
                inner_cone: inner.min(outer),
                outer_cone: outer.min(std::f32::consts::FRAC_PI_2),
                range: light.range().unwrap_or(0.0),
            })?;
            if animation::moves(&anim.nodes, &anim.clips, node.index()) {
                anim.lights.push((scene.lights.len() - 1, node.index()));
            }
        }
        if let Some(cam) = node.camera() {
            if let gltf::camera::Projection::Perspective(p) = cam.projection() {
                let up = world.transform_vector3(Vec3::Y).normalize_or(Vec3::Y);
                let camera = Camera {
                    eye: origin.into(),
                    target: (origin + forward).into(),
                    up: up.into(),
                    fov_y: p.yfov().to_degrees(),
                };
                cameras.push((node.index(), camera));
            }
        }
        Ok(())
    })?;
    cameras.sort_by_key(|c| c.0);
    if let Some(&(node, first)) = cameras.first() {
        scene.camera = Some(first);
        if animation::moves(&anim.nodes, &anim.clips, node) {
            anim.camera = Some(node);
        }
    }
    scene.cameras = cameras.into_iter().map(|c| c.1).collect();
    if scene.mesh.triangles.is_empty() {
        return Err(SvoError::Format(format!(
            "{}: the glTF scene has no triangles",
            path.display()
        )));
    }
    scene.animations = anim;
    Ok(scene)
}

/// A glTF part's name: its node's (else its mesh's, else `part<index>`), `#k` for the k-th of a
/// mesh's primitives, and `~n` where that is taken already (names need not be unique in glTF).
fn part_name(scene: &Scene, node: Option<&str>, mesh: Option<&str>, primitive: Option<usize>) -> String {
    let base = node
        .or(mesh)
        .map_or_else(|| format!("part{}", scene.parts.len()), str::to_string);
    let base = primitive.map_or(base.clone(), |k| format!("{base}#{k}"));
    let taken = |n: &str| scene.parts.iter().any(|p| p.name == n);
    (0..)
        .map(|n| if n == 0 { base.clone() } else { format!("{base}~{n}") })
        .find(|n| !taken(n))
        .expect("unbounded")
}

/// The scene's copies of the glTF textures its materials use, made once each.
#[derive(Default)]
struct SceneTextures {
    by_texture: std::collections::HashMap<usize, u32>,
    by_image: std::collections::HashMap<usize, Arc<Image>>,
}

impl SceneTextures {
    /// The scene texture of glTF texture `t` (its image and sampler), added on first use.
    fn of(&mut self, t: &gltf::Texture, scene: &mut Scene, images: &[gltf::image::Data]) -> Option<u32> {
        if let Some(&k) = self.by_texture.get(&t.index()) {
            return Some(k);
        }
        let source = t.source();
        let data = images.get(source.index())?;
        let image = match self.by_image.get(&source.index()) {
            Some(i) => i.clone(),
            None => {
                let name = source
                    .name()
                    .map_or_else(|| format!("image {}", source.index()), str::to_string);
                let img = Image::new(name, data.width, data.height, gltf_load::rgba8(data)).ok()?;
                self.by_image.entry(source.index()).or_insert(Arc::new(img)).clone()
            }
        };
        let sampler = gltf_load::sampler(&t.sampler());
        scene.textures.push(Texture { image, sampler });
        let k = scene.textures.len() as u32 - 1;
        self.by_texture.insert(t.index(), k);
        Some(k)
    }
}

/// A primitive's material: glTF's factors, its five maps (added to the scene's textures),
/// alpha, unlit. KHR_materials_ior and KHR_materials_specular give a dielectric's reflectance at
/// normal incidence, ((ior - 1) / (ior + 1))^2 times the specular factor and the mean of the
/// specular colour factor (their textures are not read): svo's `specular` is it over 0.08, at
/// most 1.
fn material(
    m: &gltf::Material,
    scene: &mut Scene,
    textures: &mut SceneTextures,
    images: &[gltf::image::Data],
) -> Material {
    let pbr = m.pbr_metallic_roughness();
    let f = pbr.base_color_factor();
    let strength = m.emissive_strength().unwrap_or(1.0);
    let e = m.emissive_factor();
    let ior = m.ior().unwrap_or(1.5);
    let (factor, color) = m
        .specular()
        .map_or((1.0, [1.0; 3]), |s| (s.specular_factor(), s.specular_color_factor()));
    let f0 = ((ior - 1.0) / (ior + 1.0)).powi(2) * factor * (color.iter().sum::<f32>() / 3.0);
    let mut slot = |t: gltf::Texture, tex_coord: u32, ext: Option<&gltf::json::Value>| {
        let k = textures.of(&t, scene, images)?;
        let (uv_set, transform) = gltf_load::map_transform(ext, tex_coord);
        (uv_set < 2).then_some(TextureSlot {
            texture: k,
            uv_set,
            transform,
        })
    };
    const TRANSFORM: &str = "KHR_texture_transform";
    // Info references carry KHR_texture_transform parsed; normal and occlusion ones as JSON.
    fn info<'a>(i: Option<gltf::texture::Info<'a>>) -> Option<(gltf::Texture<'a>, u32, Option<gltf::json::Value>)> {
        i.map(|i| {
            let t = i.texture_transform().map(|t| {
                let mut v = gltf::json::Value::Object(Default::default());
                v["offset"] = t.offset().to_vec().into();
                v["scale"] = t.scale().to_vec().into();
                v["rotation"] = t.rotation().into();
                if let Some(c) = t.tex_coord() {
                    v["texCoord"] = c.into();
                }
                v
            });
            (i.texture(), i.tex_coord(), t)
        })
    }
    let normal = m.normal_texture();
    let occlusion = m.occlusion_texture();
    let refs = [
        info(pbr.base_color_texture()),
        info(pbr.metallic_roughness_texture()),
        normal
            .as_ref()
            .map(|n| (n.texture(), n.tex_coord(), n.extension_value(TRANSFORM).cloned())),
        occlusion
            .as_ref()
            .map(|o| (o.texture(), o.tex_coord(), o.extension_value(TRANSFORM).cloned())),
        info(m.emissive_texture()),
    ];
    let maps = refs.map(|r| r.and_then(|(t, c, ext)| slot(t, c, ext.as_ref())));
    let alpha_mode = match m.alpha_mode() {
        gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
        gltf::material::AlphaMode::Mask => AlphaMode::Mask(m.alpha_cutoff().unwrap_or(0.5).max(0.0)),
        gltf::material::AlphaMode::Blend => AlphaMode::Blend,
    };
    Material {
        base_color: [f[0], f[1], f[2]],
        metallic: pbr.metallic_factor().clamp(0.0, 1.0),
        roughness: pbr.roughness_factor().clamp(0.0, 1.0),
        specular: (f0 / 0.08).clamp(0.0, 1.0),
        double_sided: m.double_sided(),
        emissive: [0, 1, 2].map(|k| e[k] * strength),
        maps,
        normal_scale: normal.map_or(1.0, |n| n.scale()),
        occlusion_strength: occlusion.map_or(1.0, |o| o.strength().clamp(0.0, 1.0)),
        alpha: f[3].clamp(0.0, 1.0),
        alpha_mode,
        unlit: m.unlit(),
    }
}

fn load_obj_scene(path: &Path) -> Result<Scene> {
    let (parts, _) = obj_load::load_obj_parts(path)?;
    let mut scene = Scene::default();
    for (mesh, mat) in parts {
        // map_Kd (the mesh's texture) becomes the material's base-colour map.
        scene.add_part(&mesh, &IDENTITY, obj_material(mat.as_ref()), false, None)?;
    }
    Ok(scene)
}

/// An MTL material: colours are already in the vertex colours (map_Kd is the part's base-colour
/// map); Ks gives a dielectric's specular
/// (none where absent or black), Ns the roughness (Blinn-Phong exponent to GGX), Ke the emission.
fn obj_material(m: Option<&tobj::Material>) -> Material {
    let Some(m) = m else {
        return Material {
            base_color: [1.0; 3],
            roughness: 1.0,
            specular: 0.0,
            ..Material::default()
        };
    };
    let ks = m.specular.unwrap_or([0.0; 3]);
    let ks = ks.iter().copied().fold(0.0f32, f32::max).clamp(0.0, 1.0);
    let ns = m.shininess.unwrap_or(0.0).max(0.0);
    let ke = m.emissive.unwrap_or([0.0; 3]).map(|v| v.max(0.0));
    Material {
        base_color: [1.0; 3],
        metallic: 0.0,
        roughness: (2.0 / (ns + 2.0)).sqrt().sqrt().clamp(0.0, 1.0),
        specular: (ks / 0.08).min(1.0) * if ks > 0.0 { 1.0 } else { 0.0 },
        emissive: ke,
        ..Material::default()
    }
}
