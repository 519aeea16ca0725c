//! glTF animations: node translation, rotation and scale channels with STEP, LINEAR (rotations
//! by spherical interpolation) and CUBICSPLINE samplers, evaluated in double precision through the
//! node hierarchy; what follows the nodes (parts by name, lights by index, the camera) is posed
//! from the resulting world matrices. Morph-target weights and skins are not animated: such
//! meshes stay in their rest pose.

use super::scene::{Light, Scene};
use crate::camera::Camera;
use crate::error::{Result, SvoError};
use glam::{DMat4, DQuat, DVec3};

/// What a channel animates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Property {
    Translation,
    Rotation,
    Scale,
}

/// How a sampler interpolates between its keyframes (glTF's names).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interpolation {
    Step,
    Linear,
    CubicSpline,
}

/// One channel: a node's property over keyframe `times` (ascending); `values` holds a vector
/// (xyz, or a quaternion's xyzw) per keyframe, or for CUBICSPLINE an (in-tangent, value,
/// out-tangent) triple per keyframe.
#[derive(Clone, Debug)]
pub struct Channel {
    pub node: usize,
    pub property: Property,
    pub interpolation: Interpolation,
    pub times: Vec<f64>,
    pub values: Vec<[f64; 4]>,
}

/// A named set of channels; its duration is its last keyframe.
#[derive(Clone, Debug)]
pub struct Clip {
    pub name: String,
    pub channels: Vec<Channel>,
}

impl Clip {
    pub fn duration(&self) -> f64 {
        self.channels
            .iter()
            .filter_map(|c| c.times.last())
            .fold(0.0, |a, &t| a.max(t))
    }
}

/// A node's rest pose and its parent.
#[derive(Clone, Debug)]
pub struct Node {
    pub parent: Option<usize>,
    pub translation: DVec3,
    pub rotation: DQuat,
    pub scale: DVec3,
}

/// The animated side of a scene: the node hierarchy, the clips, and what the nodes carry.
#[derive(Clone, Debug, Default)]
pub struct Animations {
    pub nodes: Vec<Node>,
    pub clips: Vec<Clip>,
    /// (part name, node): parts whose vertices are in their node's space.
    pub parts: Vec<(String, usize)>,
    /// (light index, node): lights at their node's origin, shining along its -z.
    pub lights: Vec<(usize, usize)>,
    /// The camera's node: at its origin, looking along -z, y up.
    pub camera: Option<usize>,
}

impl Animations {
    /// The longest clip's duration (0 without clips).
    pub fn duration(&self) -> f64 {
        self.clips.iter().map(Clip::duration).fold(0.0, f64::max)
    }

    pub fn is_empty(&self) -> bool {
        self.clips.is_empty()
    }

    /// Every node's world matrix at time `t` (seconds) with every clip playing; a channel holds
    /// its first value before its first keyframe and its last after its last.
    pub fn world_matrices(&self, t: f64) -> Result<Vec<DMat4>> {
        if !t.is_finite() {
            return Err(SvoError::InvalidArgument(format!(
                "the animation time must be finite seconds, not {t}"
            )));
        }
        let mut trs: Vec<(DVec3, DQuat, DVec3)> = self
            .nodes
            .iter()
            .map(|n| (n.translation, n.rotation, n.scale))
            .collect();
        for c in self.clips.iter().flat_map(|clip| &clip.channels) {
            let v = sample(c, t);
            let node = &mut trs[c.node];
            match c.property {
                Property::Translation => node.0 = DVec3::new(v[0], v[1], v[2]),
                Property::Rotation => node.1 = DQuat::from_xyzw(v[0], v[1], v[2], v[3]).normalize(),
                Property::Scale => node.2 = DVec3::new(v[0], v[1], v[2]),
            }
        }
        let local: Vec<DMat4> = trs
            .iter()
            .map(|&(t, r, s)| DMat4::from_scale_rotation_translation(s, r, t))
            .collect();
        // Parents come before their children in no particular order: resolve each chain once.
        let mut world: Vec<Option<DMat4>> = vec![None; local.len()];
        for i in 0..local.len() {
            let mut chain = vec![i];
            while let Some(p) = self.nodes[*chain.last().expect("non-empty")].parent {
                if world[p].is_some() {
                    break;
                }
                chain.push(p);
            }
            for &n in chain.iter().rev() {
                let parent = self.nodes[n].parent.and_then(|p| world[p]).unwrap_or(DMat4::IDENTITY);
                world[n] = Some(parent * local[n]);
            }
        }
        Ok(world.into_iter().map(|m| m.expect("resolved")).collect())
    }

    /// `scene` posed at time `t`: its animated parts' transforms, lights and camera (an error
    /// where a pose flattens a part).
    pub fn posed(&self, scene: &Scene, t: f64) -> Result<Scene> {
        let world = self.world_matrices(t)?;
        let mut posed = scene.clone();
        for (name, node) in &self.parts {
            if let Ok(i) = posed.part_index(super::scene::PartKey::Name(name)) {
                posed.set_transform(i, &rows(&world[*node]))?;
            }
        }
        for &(i, node) in &self.lights {
            if let Some(light) = posed.lights.get(i) {
                let m = world[node];
                posed.lights[i] = Light {
                    position: m.transform_point3(DVec3::ZERO).as_vec3().into(),
                    direction: m.transform_vector3(DVec3::NEG_Z).as_vec3().into(),
                    ..*light
                }
                .validated()?;
            }
        }
        if let (Some(node), Some(cam)) = (self.camera, posed.camera) {
            let m = world[node];
            let eye = m.transform_point3(DVec3::ZERO);
            posed.camera = Some(Camera {
                eye: eye.as_vec3().into(),
                target: (eye + m.transform_vector3(DVec3::NEG_Z).normalize()).as_vec3().into(),
                up: m.transform_vector3(DVec3::Y).normalize().as_vec3().into(),
                ..cam
            });
        }
        Ok(posed)
    }
}

/// A matrix as the rows [`Scene::add_part`] takes.
pub fn rows(m: &DMat4) -> [[f64; 4]; 4] {
    let c = m.to_cols_array_2d();
    std::array::from_fn(|r| std::array::from_fn(|k| c[k][r]))
}

/// A channel's value at `t`.
fn sample(c: &Channel, t: f64) -> [f64; 4] {
    let n = c.times.len();
    let key = |k: usize| match c.interpolation {
        Interpolation::CubicSpline => c.values[3 * k + 1],
        _ => c.values[k],
    };
    if n == 1 || t <= c.times[0] {
        return key(0);
    }
    if t >= c.times[n - 1] {
        return key(n - 1);
    }
    let k = c.times.partition_point(|&x| x <= t) - 1;
    let (t0, t1) = (c.times[k], c.times[k + 1]);
    let s = (t - t0) / (t1 - t0);
    let (a, b) = (key(k), key(k + 1));
    match (c.interpolation, c.property) {
        (Interpolation::Step, _) => a,
        (Interpolation::Linear, Property::Rotation) => {
            let q = DQuat::from_array(a).slerp(DQuat::from_array(b), s);
            q.to_array()
        }
        (Interpolation::Linear, _) => std::array::from_fn(|i| a[i] + (b[i] - a[i]) * s),
        (Interpolation::CubicSpline, _) => {
            // Hermite: the value and out-tangent of k, the in-tangent and value of k + 1, the
            // tangents scaled by the keyframes' spacing (glTF 2.0, Appendix C).
            let d = t1 - t0;
            let (out_a, in_b) = (c.values[3 * k + 2], c.values[3 * (k + 1)]);
            let (s2, s3) = (s * s, s * s * s);
            std::array::from_fn(|i| {
                (2.0 * s3 - 3.0 * s2 + 1.0) * a[i]
                    + (s3 - 2.0 * s2 + s) * d * out_a[i]
                    + (-2.0 * s3 + 3.0 * s2) * b[i]
                    + (s3 - s2) * d * in_b[i]
            })
        }
    }
}

/// The clips of a glTF document (channels on morph-target weights are left out: such meshes
/// keep their rest pose).
pub(crate) fn read_clips(doc: &gltf::Document, buffers: &[gltf::buffer::Data]) -> Result<Vec<Clip>> {
    use gltf::animation::util::ReadOutputs;
    let mut clips = Vec::new();
    for (i, a) in doc.animations().enumerate() {
        let mut channels = Vec::new();
        for ch in a.channels() {
            let reader = ch.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
            let bad = |what: &str| SvoError::Format(format!("glTF animation {i}: a channel's {what} cannot be read"));
            let times: Vec<f64> = reader
                .read_inputs()
                .ok_or_else(|| bad("times"))?
                .map(f64::from)
                .collect();
            let widen = |v: &[f32]| std::array::from_fn(|k| v.get(k).copied().unwrap_or(0.0) as f64);
            let (property, values): (Property, Vec<[f64; 4]>) =
                match reader.read_outputs().ok_or_else(|| bad("values"))? {
                    ReadOutputs::Translations(v) => (Property::Translation, v.map(|x| widen(&x)).collect()),
                    ReadOutputs::Rotations(v) => (Property::Rotation, v.into_f32().map(|x| widen(&x)).collect()),
                    ReadOutputs::Scales(v) => (Property::Scale, v.map(|x| widen(&x)).collect()),
                    ReadOutputs::MorphTargetWeights(_) => continue,
                };
            let interpolation = match ch.sampler().interpolation() {
                gltf::animation::Interpolation::Step => Interpolation::Step,
                gltf::animation::Interpolation::Linear => Interpolation::Linear,
                gltf::animation::Interpolation::CubicSpline => Interpolation::CubicSpline,
            };
            let per_key = if interpolation == Interpolation::CubicSpline {
                3
            } else {
                1
            };
            if times.is_empty() || values.len() != per_key * times.len() || times.windows(2).any(|w| w[1] < w[0]) {
                return Err(SvoError::Format(format!(
                    "glTF animation {i}: a channel needs ascending times and {per_key} value(s) per time"
                )));
            }
            if times.iter().chain(values.iter().flatten()).any(|v| !v.is_finite()) {
                return Err(SvoError::Format(format!(
                    "glTF animation {i}: a channel holds values that are not finite"
                )));
            }
            channels.push(Channel {
                node: ch.target().node().index(),
                property,
                interpolation,
                times,
                values,
            });
        }
        if !channels.is_empty() {
            clips.push(Clip {
                name: a.name().map_or_else(|| format!("animation{i}"), str::to_string),
                channels,
            });
        }
    }
    Ok(clips)
}

/// The document's nodes: rest poses and parents.
pub(crate) fn read_nodes(doc: &gltf::Document) -> Vec<Node> {
    let mut nodes: Vec<Node> = doc
        .nodes()
        .map(|n| {
            let (t, r, s) = n.transform().decomposed();
            Node {
                parent: None,
                translation: DVec3::from(t.map(f64::from)),
                rotation: DQuat::from_array(r.map(f64::from)).normalize(),
                scale: DVec3::from(s.map(f64::from)),
            }
        })
        .collect();
    for n in doc.nodes() {
        for c in n.children() {
            nodes[c.index()].parent = Some(n.index());
        }
    }
    nodes
}

/// Whether `node` or one of its ancestors is animated by `clips`.
pub(crate) fn moves(nodes: &[Node], clips: &[Clip], node: usize) -> bool {
    let animated: std::collections::HashSet<usize> = clips.iter().flat_map(|c| &c.channels).map(|c| c.node).collect();
    let mut at = Some(node);
    while let Some(n) = at {
        if animated.contains(&n) {
            return true;
        }
        at = nodes[n].parent;
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    fn channel(property: Property, interpolation: Interpolation, times: &[f64], values: &[[f64; 4]]) -> Channel {
        Channel {
            node: 0,
            property,
            interpolation,
            times: times.to_vec(),
            values: values.to_vec(),
        }
    }

    #[test]
    fn samplers_interpolate_as_gltf_says() {
        let lin = channel(
            Property::Translation,
            Interpolation::Linear,
            &[1.0, 3.0],
            &[[0.0; 4], [4.0, 2.0, 0.0, 0.0]],
        );
        assert_eq!(sample(&lin, 2.0), [2.0, 1.0, 0.0, 0.0]);
        assert_eq!(sample(&lin, 0.0), [0.0; 4]);
        assert_eq!(sample(&lin, 9.0), [4.0, 2.0, 0.0, 0.0]);
        let step = Channel {
            interpolation: Interpolation::Step,
            ..lin.clone()
        };
        assert_eq!(sample(&step, 2.9), [0.0; 4]);
        // Rotation: half way from identity to 90 degrees about z is 45 degrees.
        let (a, b) = (DQuat::IDENTITY, DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2));
        let rot = channel(
            Property::Rotation,
            Interpolation::Linear,
            &[0.0, 1.0],
            &[a.to_array(), b.to_array()],
        );
        let q = DQuat::from_array(sample(&rot, 0.5));
        assert!(q.angle_between(DQuat::from_rotation_z(std::f64::consts::FRAC_PI_4)) < 1e-12);
        // Cubic spline with zero tangents: smoothstep between the values.
        let z = [0.0; 4];
        let cubic = channel(
            Property::Scale,
            Interpolation::CubicSpline,
            &[0.0, 2.0],
            &[z, [1.0; 4], z, z, [3.0; 4], z],
        );
        let s = 0.25f64;
        let want = 1.0 + 2.0 * (3.0 * s * s - 2.0 * s * s * s);
        assert!((sample(&cubic, 0.5)[0] - want).abs() < 1e-12);
    }

    #[test]
    fn world_matrices_follow_the_hierarchy() {
        let node = |parent, t: [f64; 3]| Node {
            parent,
            translation: DVec3::from(t),
            rotation: DQuat::IDENTITY,
            scale: DVec3::ONE,
        };
        let anim = Animations {
            nodes: vec![node(None, [1.0, 0.0, 0.0]), node(Some(0), [0.0, 2.0, 0.0])],
            clips: vec![Clip {
                name: "move".into(),
                channels: vec![channel(
                    Property::Translation,
                    Interpolation::Linear,
                    &[0.0, 1.0],
                    &[[1.0, 0.0, 0.0, 0.0], [3.0, 0.0, 0.0, 0.0]],
                )],
            }],
            ..Animations::default()
        };
        let w = anim.world_matrices(0.5).unwrap();
        assert_eq!(w[1].transform_point3(DVec3::ZERO), DVec3::new(2.0, 2.0, 0.0));
        assert!(anim.world_matrices(f64::NAN).is_err());
        assert_eq!(anim.clips[0].duration(), 1.0);
        assert!(moves(&anim.nodes, &anim.clips, 1));
    }
}
