//! Explicit bind-group layouts read from the WGSL that declares them (naga reflection, as wgpu
//! derives implicit layouts), so a binding number is written once, in the shader: a pipeline's
//! layout holds its entry point's own bindings (group 0) and the shared groups it uses, whose
//! layouts come from one cache per device, so one bind group made by the owner of a shared
//! resource set (the node pool, an octree's bricks, the lights) fits every pipeline that reads it.

use super::Context;
use naga::valid::{ModuleInfo, ValidationFlags};
use std::collections::{HashMap, HashSet};
use std::sync::Mutex;

/// A parsed and validated WGSL module, for its bindings.
pub struct Reflection {
    module: naga::Module,
    info: ModuleInfo,
    /// Textures some function samples with a filtering sampler (their layouts say filterable).
    filtered: HashSet<naga::Handle<naga::GlobalVariable>>,
}

impl Reflection {
    /// Parses and validates `src` as `ctx`'s device will (its features and downlevel flags).
    /// The crate's tests validate every stage; invalid WGSL (a test's shader patch) is the error
    /// message, which wgpu then reports as the module's error.
    pub fn new(ctx: &Context, label: &str, src: &str) -> std::result::Result<Reflection, String> {
        let module = naga::front::wgsl::parse_str(src).map_err(|e| format!("{label}: {}", e.emit_to_string(src)))?;
        let info =
            wgpu_naga_bridge::create_validator(ctx.device.features(), ctx.downlevel_flags(), ValidationFlags::all())
                .validate(&module)
                .map_err(|e| format!("{label}: {}", e.emit_to_string(src)))?;
        let mut filtered = HashSet::new();
        let functions = module.functions.iter().map(|(h, _)| &info[h]);
        let entries = (0..module.entry_points.len()).map(|i| info.get_entry_point(i));
        for f in functions.chain(entries) {
            for key in &f.sampling_set {
                let sampler = &module.types[module.global_variables[key.sampler].ty].inner;
                if matches!(sampler, naga::TypeInner::Sampler { comparison: false }) {
                    filtered.insert(key.image);
                }
            }
        }
        Ok(Reflection { module, info, filtered })
    }

    /// The groups that entry point `entry` uses, ascending.
    pub fn groups_used(&self, entry: &str) -> Vec<u32> {
        let mut g: Vec<u32> = self
            .used(entry)
            .filter_map(|(_, v)| v.binding.as_ref())
            .map(|b| b.group)
            .collect();
        g.sort_unstable();
        g.dedup();
        g
    }

    /// The layout entries of `group` that the entry points `used_by` use, each visible to the
    /// stages of the entry points that use it (as wgpu derives implicit layouts).
    pub fn used_entries(&self, group: u32, used_by: &[(&str, wgpu::ShaderStages)]) -> Vec<wgpu::BindGroupLayoutEntry> {
        let mut out: Vec<wgpu::BindGroupLayoutEntry> = Vec::new();
        for (entry, stage) in used_by {
            for e in self.layout_entries(group, self.used(entry), *stage) {
                match out.iter_mut().find(|o| o.binding == e.binding) {
                    Some(o) => o.visibility |= *stage,
                    None => out.push(e),
                }
            }
        }
        out.sort_by_key(|e| e.binding);
        out
    }

    /// The layout entries of every binding of `group` the module declares (a shared group is
    /// bound whole), visible to `visibility`.
    pub fn declared_entries(&self, group: u32, visibility: wgpu::ShaderStages) -> Vec<wgpu::BindGroupLayoutEntry> {
        self.layout_entries(group, self.module.global_variables.iter(), visibility)
    }

    fn layout_entries<'a>(
        &'a self,
        group: u32,
        globals: impl Iterator<Item = (naga::Handle<naga::GlobalVariable>, &'a naga::GlobalVariable)>,
        visibility: wgpu::ShaderStages,
    ) -> Vec<wgpu::BindGroupLayoutEntry> {
        let mut out: Vec<wgpu::BindGroupLayoutEntry> = globals
            .filter_map(|(h, v)| {
                let b = v.binding.as_ref().filter(|b| b.group == group)?;
                Some(wgpu::BindGroupLayoutEntry {
                    binding: b.binding,
                    visibility,
                    ty: self.binding_type(h, v),
                    count: None,
                })
            })
            .collect();
        out.sort_by_key(|e| e.binding);
        out
    }

    /// The globals with bindings that entry point `entry` (or a function it calls) uses.
    fn used<'a>(
        &'a self,
        entry: &str,
    ) -> impl Iterator<Item = (naga::Handle<naga::GlobalVariable>, &'a naga::GlobalVariable)> {
        let index = self
            .module
            .entry_points
            .iter()
            .position(|e| e.name == entry)
            .unwrap_or_else(|| panic!("no entry point {entry}"));
        let f = self.info.get_entry_point(index);
        self.module
            .global_variables
            .iter()
            .filter(move |(h, v)| v.binding.is_some() && !f[*h].is_empty())
    }

    fn binding_type(&self, h: naga::Handle<naga::GlobalVariable>, v: &naga::GlobalVariable) -> wgpu::BindingType {
        use naga::{ImageClass, ImageDimension as D, ScalarKind, TypeInner};
        let buffer = |ty| wgpu::BindingType::Buffer {
            ty,
            has_dynamic_offset: false,
            min_binding_size: None,
        };
        match (v.space, &self.module.types[v.ty].inner) {
            (naga::AddressSpace::Storage { access }, _) => buffer(wgpu::BufferBindingType::Storage {
                read_only: !access.contains(naga::StorageAccess::STORE),
            }),
            (naga::AddressSpace::Uniform, _) => buffer(wgpu::BufferBindingType::Uniform),
            (_, TypeInner::Sampler { comparison: true }) => {
                wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Comparison)
            }
            (_, TypeInner::Sampler { comparison: false }) => {
                wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering)
            }
            (_, TypeInner::Image { dim, arrayed, class }) => {
                let view_dimension = match (dim, arrayed) {
                    (D::D1, _) => wgpu::TextureViewDimension::D1,
                    (D::D2, false) => wgpu::TextureViewDimension::D2,
                    (D::D2, true) => wgpu::TextureViewDimension::D2Array,
                    (D::D3, _) => wgpu::TextureViewDimension::D3,
                    (D::Cube, false) => wgpu::TextureViewDimension::Cube,
                    (D::Cube, true) => wgpu::TextureViewDimension::CubeArray,
                };
                match class {
                    ImageClass::Sampled { kind, multi } => wgpu::BindingType::Texture {
                        sample_type: match kind {
                            ScalarKind::Sint => wgpu::TextureSampleType::Sint,
                            ScalarKind::Uint => wgpu::TextureSampleType::Uint,
                            _ => wgpu::TextureSampleType::Float {
                                filterable: self.filtered.contains(&h),
                            },
                        },
                        view_dimension,
                        multisampled: *multi,
                    },
                    ImageClass::Depth { multi } => wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Depth,
                        view_dimension,
                        multisampled: *multi,
                    },
                    ImageClass::Storage { format, access } => wgpu::BindingType::StorageTexture {
                        access: match (
                            access.contains(naga::StorageAccess::LOAD),
                            access.contains(naga::StorageAccess::STORE),
                        ) {
                            (true, true) => wgpu::StorageTextureAccess::ReadWrite,
                            (true, false) => wgpu::StorageTextureAccess::ReadOnly,
                            _ => wgpu::StorageTextureAccess::WriteOnly,
                        },
                        format: wgpu_naga_bridge::map_storage_format_from_naga(*format),
                        view_dimension,
                    },
                    other => panic!("{:?}: unsupported image class {other:?}", v.name),
                }
            }
            (space, ty) => panic!("{:?}: unsupported binding {space:?} {ty:?}", v.name),
        }
    }
}

/// One bind-group layout per distinct set of entries, for the device's lifetime; and the layout of
/// each shared group by its declaring source, so owners do not parse it at every bind.
#[derive(Default)]
pub struct LayoutCache {
    by_entries: Mutex<HashMap<Vec<wgpu::BindGroupLayoutEntry>, wgpu::BindGroupLayout>>,
    by_source: Mutex<HashMap<String, wgpu::BindGroupLayout>>,
}

impl Context {
    /// The device's layout of `entries` (made on first use).
    pub fn group_layout(&self, entries: &[wgpu::BindGroupLayoutEntry]) -> wgpu::BindGroupLayout {
        let mut cache = self.layouts.by_entries.lock().unwrap_or_else(|p| p.into_inner());
        cache
            .entry(entries.to_vec())
            .or_insert_with(|| {
                self.device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                    label: Some("svo.layout"),
                    entries,
                })
            })
            .clone()
    }

    /// The layout of the group `src` declares, reflected by `entries` on first use.
    pub fn shared_layout(
        &self,
        src: &str,
        entries: impl FnOnce() -> Vec<wgpu::BindGroupLayoutEntry>,
    ) -> wgpu::BindGroupLayout {
        if let Some(l) = self
            .layouts
            .by_source
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .get(src)
        {
            return l.clone();
        }
        let layout = self.group_layout(&entries());
        self.layouts
            .by_source
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .insert(src.to_string(), layout.clone());
        layout
    }

    /// A bind group of `layout` with `entries` at their bindings.
    pub fn bind_group(
        &self,
        layout: &wgpu::BindGroupLayout,
        label: &str,
        entries: &[(u32, wgpu::BindingResource<'_>)],
    ) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = entries
            .iter()
            .map(|(binding, resource)| wgpu::BindGroupEntry {
                binding: *binding,
                resource: resource.clone(),
            })
            .collect();
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(label),
            layout,
            entries: &entries,
        })
    }
}
