//! WGSL sources. Each stage is one file in `shaders/`; the shared files in `shaders/common/` are
//! prepended (WGSL has no imports), so every module is valid WGSL on its own and naga-checked.
//! Pipelines have explicit layouts read from the WGSL (`gpu::layouts`): group 0 holds a stage's
//! own bindings; groups 1-3 are the [`SharedGroup`]s, bound by the owners of their resources.

use crate::gpu::{Context, Reflection};

const GRID: &str = include_str!("../../../shaders/common/grid.wgsl");
const TRIANGLE: &str = include_str!("../../../shaders/common/triangle.wgsl");
const OCTREE: &str = include_str!("../../../shaders/common/octree.wgsl");
const OCTREE_LOOKUP: &str = include_str!("../../../shaders/common/octree_lookup.wgsl");
const BRICK_FETCH: &str = include_str!("../../../shaders/common/brick_fetch.wgsl");
const RADIANCE_FETCH: &str = include_str!("../../../shaders/common/radiance_fetch.wgsl");
const NODES_PAGE: &str = include_str!("../../../shaders/common/nodes_page.wgsl");
const NODES_GET: &str = include_str!("../../../shaders/common/nodes_get.wgsl");
const NODE_VALUES: &str = include_str!("../../../shaders/common/node_values.wgsl");
const VOXEL_MEANS: &str = include_str!("../../../shaders/common/voxel_means.wgsl");
const BRICK_BLOCK: &str = include_str!("../../../shaders/common/brick_block.wgsl");
const NODES_READ: &str = include_str!("../../../shaders/common/nodes_read.wgsl");
const NODES_RW: &str = include_str!("../../../shaders/common/nodes_rw.wgsl");
const NODES_ATOMIC: &str = include_str!("../../../shaders/common/nodes_atomic.wgsl");
const RADIANCE_VALUES: &str = include_str!("../../../shaders/common/radiance_values.wgsl");
const NORMAL_VALUES: &str = include_str!("../../../shaders/common/normal_values.wgsl");
const LIGHTS: &str = include_str!("../../../shaders/common/lights.wgsl");
const CONES: &str = include_str!("../../../shaders/common/cones.wgsl");
const LEAF_TILES: &str = include_str!("../../../shaders/common/leaf_tiles.wgsl");
const MATERIALS: &str = include_str!("../../../shaders/common/materials.wgsl");
const TEXTURES: &str = include_str!("../../../shaders/common/textures.wgsl");
const VOXEL_FRAGMENTS: &str = include_str!("../../../shaders/common/voxel_fragments.wgsl");

/// What a stage that samples a built octree's albedo bricks includes.
const ALBEDO_LOOKUP: &[&str] = &[
    GRID,
    OCTREE,
    OCTREE_LOOKUP,
    BRICK_FETCH,
    NODES_PAGE,
    NODES_READ,
    NODES_GET,
];

/// A pipeline stage: its label (`svo.<stage>`) and its full WGSL source.
pub struct Stage {
    pub name: &'static str,
    common: &'static [&'static str],
    body: &'static str,
}

impl Stage {
    pub fn source(&self) -> String {
        let mut s = String::new();
        for c in self.common {
            s.push_str(c);
            s.push('\n');
        }
        s.push_str(self.body);
        s
    }

    pub fn label(&self) -> String {
        format!("svo.{}", self.name)
    }
}

pub const VOXELIZE_SETUP: Stage = Stage {
    name: "voxelize_setup",
    common: &[GRID, TRIANGLE],
    body: include_str!("../../../shaders/voxelize_setup.wgsl"),
};
pub const VOXELIZE_RASTER: Stage = Stage {
    name: "voxelize_raster",
    common: &[GRID, TRIANGLE, TEXTURES, VOXEL_FRAGMENTS],
    body: include_str!("../../../shaders/voxelize_raster.wgsl"),
};
pub const VOXELIZE_COMPUTE: Stage = Stage {
    name: "voxelize_compute",
    common: &[GRID, TRIANGLE, TEXTURES, VOXEL_FRAGMENTS],
    body: include_str!("../../../shaders/voxelize_compute.wgsl"),
};
pub const INDIRECT_ARGS: Stage = Stage {
    name: "indirect_args",
    common: &[GRID],
    body: include_str!("../../../shaders/indirect_args.wgsl"),
};
pub const OCTREE_UNIQUE: Stage = Stage {
    name: "octree_unique",
    common: &[GRID],
    body: include_str!("../../../shaders/octree_unique.wgsl"),
};
pub const OCTREE_FLAG: Stage = Stage {
    name: "octree_flag",
    common: &[GRID, NODES_PAGE, NODES_ATOMIC],
    body: include_str!("../../../shaders/octree_flag.wgsl"),
};
pub const OCTREE_CREATE: Stage = Stage {
    name: "octree_create",
    common: &[GRID, NODES_PAGE, NODES_ATOMIC],
    body: include_str!("../../../shaders/octree_create.wgsl"),
};
pub const OCTREE_INIT: Stage = Stage {
    name: "octree_init",
    common: &[GRID, NODES_PAGE, NODES_RW, NODES_GET],
    body: include_str!("../../../shaders/octree_init.wgsl"),
};
pub const VOXELS_MERGE: Stage = Stage {
    name: "voxels_merge",
    common: &[GRID, NODES_PAGE, NODES_READ, NODES_GET, VOXEL_MEANS],
    body: include_str!("../../../shaders/voxels_merge.wgsl"),
};
pub const VOXELS_COMPACT: Stage = Stage {
    name: "voxels_compact",
    common: &[GRID, VOXEL_MEANS],
    body: include_str!("../../../shaders/voxels_compact.wgsl"),
};

pub const OCTREE_LEVELS: Stage = Stage {
    name: "octree_levels",
    common: &[GRID, OCTREE],
    body: include_str!("../../../shaders/octree_levels.wgsl"),
};
pub const OCTREE_MIPMAP: Stage = Stage {
    name: "octree_mipmap",
    common: &[GRID, OCTREE, NODES_PAGE, NODES_READ, NODES_GET, NODE_VALUES],
    body: include_str!("../../../shaders/octree_mipmap.wgsl"),
};
/// The interior nodes' normals of a tiled build's tiles (the MIP-map's body over normals).
pub const OCTREE_NORMALS: Stage = Stage {
    name: "octree_normals",
    common: &[GRID, OCTREE, NODES_PAGE, NODES_READ, NODES_GET, NORMAL_VALUES],
    body: include_str!("../../../shaders/octree_mipmap.wgsl"),
};
pub const BRICKS_WRITE: Stage = Stage {
    name: "bricks_write",
    common: &[
        GRID,
        OCTREE,
        NODES_PAGE,
        NODES_READ,
        NODES_GET,
        NODE_VALUES,
        BRICK_BLOCK,
    ],
    body: include_str!("../../../shaders/bricks_write.wgsl"),
};
pub const BRICKS_UPDATE: Stage = Stage {
    name: "bricks_update",
    common: &[
        GRID,
        OCTREE,
        NODES_PAGE,
        NODES_READ,
        NODES_GET,
        NODE_VALUES,
        BRICK_BLOCK,
    ],
    body: include_str!("../../../shaders/bricks_update.wgsl"),
};
pub const OCTREE_SAMPLE: Stage = Stage {
    name: "octree_sample",
    common: ALBEDO_LOOKUP,
    body: include_str!("../../../shaders/octree_sample.wgsl"),
};

pub const OCTREE_LEAF_NORMALS: Stage = Stage {
    name: "octree_leaf_normals",
    common: &[GRID, OCTREE, NODES_PAGE, NODES_RW, NODES_GET],
    body: include_str!("../../../shaders/octree_leaf_normals.wgsl"),
};
pub const OCTREE_RAYCAST: Stage = Stage {
    name: "octree_raycast",
    common: ALBEDO_LOOKUP,
    body: include_str!("../../../shaders/octree_raycast.wgsl"),
};

// The renderer's stages (crate::render).
pub const RADIANCE_MIPMAP: Stage = Stage {
    name: "radiance_mipmap",
    common: &[GRID, OCTREE, NODES_PAGE, NODES_READ, NODES_GET, RADIANCE_VALUES],
    body: include_str!("../../../shaders/octree_mipmap.wgsl"),
};
pub const RADIANCE_BRICKS: Stage = Stage {
    name: "radiance_bricks",
    common: &[
        GRID,
        OCTREE,
        NODES_PAGE,
        NODES_READ,
        NODES_GET,
        RADIANCE_VALUES,
        BRICK_BLOCK,
    ],
    body: include_str!("../../../shaders/bricks_write.wgsl"),
};
pub const LIGHT_INJECT: Stage = Stage {
    name: "light_inject",
    common: &[GRID, OCTREE, NODES_PAGE, NODES_READ, NODES_GET, LIGHTS, LEAF_TILES],
    body: include_str!("../../../shaders/light_inject.wgsl"),
};
pub const LIGHT_BOUNCE: Stage = Stage {
    name: "light_bounce",
    common: &[
        GRID,
        OCTREE,
        OCTREE_LOOKUP,
        RADIANCE_FETCH,
        NODES_PAGE,
        NODES_READ,
        NODES_GET,
        CONES,
        LEAF_TILES,
    ],
    body: include_str!("../../../shaders/light_bounce.wgsl"),
};
pub const RENDER_SHADOW: Stage = Stage {
    name: "render_shadow",
    common: &[MATERIALS, TEXTURES],
    body: include_str!("../../../shaders/render_shadow.wgsl"),
};
pub const RENDER_FACES: Stage = Stage {
    name: "render_faces",
    common: &[GRID],
    body: include_str!("../../../shaders/render_faces.wgsl"),
};
pub const RENDER_GBUFFER: Stage = Stage {
    name: "render_gbuffer",
    common: &[MATERIALS, TEXTURES],
    body: include_str!("../../../shaders/render_gbuffer.wgsl"),
};
pub const VIEW_BLIT: Stage = Stage {
    name: "view_blit",
    common: &[],
    body: include_str!("../../../shaders/view_blit.wgsl"),
};
pub const RENDER_SHADE: Stage = Stage {
    name: "render_shade",
    common: &[
        GRID,
        OCTREE,
        OCTREE_LOOKUP,
        RADIANCE_FETCH,
        NODES_PAGE,
        NODES_READ,
        NODES_GET,
        LIGHTS,
        CONES,
        MATERIALS,
    ],
    body: include_str!("../../../shaders/render_shade.wgsl"),
};

impl Stage {
    /// This stage's source as the device compiles it (with the settings' shader patch).
    fn patched(&self, ctx: &Context) -> String {
        ctx.settings().patched(self.source())
    }

    /// The shader module of a render (vertex + fragment) stage.
    pub fn module(&self, ctx: &Context) -> wgpu::ShaderModule {
        ctx.device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(&self.label()),
            source: wgpu::ShaderSource::Wgsl(self.patched(ctx).into()),
        })
    }

    /// The explicit layout of a pipeline of `entries` (entry point, stage): group 0 the bindings
    /// they use, every shared group they touch as the device's one layout of that group
    /// ([`SharedGroup::layout`]), and no layout for groups they leave out. None where the WGSL
    /// does not validate (a shader patch): the module's creation then reports the error.
    fn pipeline_layout(&self, ctx: &Context, entries: &[(&str, wgpu::ShaderStages)]) -> Option<wgpu::PipelineLayout> {
        let r = Reflection::new(ctx, &self.label(), &self.patched(ctx)).ok()?;
        let mut groups: Vec<u32> = entries.iter().flat_map(|(e, _)| r.groups_used(e)).collect();
        groups.sort_unstable();
        groups.dedup();
        // Shared groups are visible to every stage of the pipeline (a render pipeline's both).
        let stages = entries.iter().fold(wgpu::ShaderStages::NONE, |a, (_, s)| a | *s);
        let layouts: Vec<Option<wgpu::BindGroupLayout>> = (0..groups.last().map_or(0, |g| g + 1))
            .map(|g| match g {
                _ if !groups.contains(&g) => None,
                0 => Some(ctx.group_layout(&r.used_entries(0, entries))),
                _ => Some(ctx.group_layout(&r.declared_entries(g, stages))),
            })
            .collect();
        let refs: Vec<Option<&wgpu::BindGroupLayout>> = layouts.iter().map(Option::as_ref).collect();
        Some(ctx.device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(&self.label()),
            bind_group_layouts: &refs,
            immediate_size: 0,
        }))
    }

    /// A render pipeline of this stage's `vs` and, where given, a fragment entry point writing
    /// its targets; vertex pulling (no vertex buffers), both faces drawn.
    pub fn render_pipeline(
        &self,
        ctx: &Context,
        fragment: Option<(&str, &[Option<wgpu::ColorTargetState>])>,
        depth_stencil: Option<wgpu::DepthStencilState>,
    ) -> wgpu::RenderPipeline {
        self.specialized_render_pipeline(ctx, fragment, depth_stencil, &[], None)
    }

    /// The same with the pipeline-overridable `constants` set (both stages), culling `cull`
    /// faces (counter-clockwise ones are the front, as glTF's).
    pub fn specialized_render_pipeline(
        &self,
        ctx: &Context,
        fragment: Option<(&str, &[Option<wgpu::ColorTargetState>])>,
        depth_stencil: Option<wgpu::DepthStencilState>,
        constants: &[(&str, f64)],
        cull: Option<wgpu::Face>,
    ) -> wgpu::RenderPipeline {
        let module = self.module(ctx);
        let mut entries = vec![("vs", wgpu::ShaderStages::VERTEX)];
        entries.extend(fragment.map(|f| (f.0, wgpu::ShaderStages::FRAGMENT)));
        let layout = self.pipeline_layout(ctx, &entries);
        ctx.device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(&self.label()),
            layout: layout.as_ref(),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs"),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants,
                    ..Default::default()
                },
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState {
                cull_mode: cull,
                ..Default::default()
            },
            depth_stencil,
            multisample: Default::default(),
            fragment: fragment.map(|(entry, targets)| wgpu::FragmentState {
                module: &module,
                entry_point: Some(entry),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants,
                    ..Default::default()
                },
                targets,
            }),
            multiview_mask: None,
            cache: None,
        })
    }

    /// [`Stage::render_pipeline`] with `fs` writing `targets` (where given) and a less-than depth
    /// test with depth writes in `depth`.
    pub fn depth_pipeline(
        &self,
        ctx: &Context,
        depth: wgpu::TextureFormat,
        targets: Option<&[Option<wgpu::ColorTargetState>]>,
    ) -> wgpu::RenderPipeline {
        self.depth_pipeline_with(ctx, depth, targets, &[], None)
    }

    /// [`Stage::depth_pipeline`] with the overridable `constants` set, culling `cull` faces.
    pub fn depth_pipeline_with(
        &self,
        ctx: &Context,
        depth: wgpu::TextureFormat,
        targets: Option<&[Option<wgpu::ColorTargetState>]>,
        constants: &[(&str, f64)],
        cull: Option<wgpu::Face>,
    ) -> wgpu::RenderPipeline {
        let depth = wgpu::DepthStencilState {
            format: depth,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: Default::default(),
        };
        self.specialized_render_pipeline(ctx, targets.map(|t| ("fs", t)), Some(depth), constants, cull)
    }

    /// The compute pipeline of entry point `entry`, with the device's node-pool page size.
    pub fn compute_pipeline(&self, ctx: &Context, entry: &str) -> wgpu::ComputePipeline {
        self.specialized_pipeline(ctx, entry, &[])
    }

    /// The same with these pipeline-overridable constants set (besides `NODE_SHIFT`, which
    /// every stage that reads the node pool gets).
    pub fn specialized_pipeline(&self, ctx: &Context, entry: &str, constants: &[(&str, f64)]) -> wgpu::ComputePipeline {
        let module = self.module(ctx);
        let mut constants = constants.to_vec();
        if self.common.contains(&NODES_PAGE) {
            constants.push(("NODE_SHIFT", ctx.node_page_tiles().trailing_zeros() as f64 + 3.0));
        }
        let layout = self.pipeline_layout(ctx, &[(entry, wgpu::ShaderStages::COMPUTE)]);
        ctx.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(&self.label()),
            layout: layout.as_ref(),
            module: &module,
            entry_point: Some(entry),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants: &constants,
                ..Default::default()
            },
            cache: None,
        })
    }
}

/// A bind group that stages share (groups 1 and up), made once by the owner of its resources
/// and bound whole: the shared files that declare it (with what they need to parse), its index.
pub struct SharedGroup {
    pub name: &'static str,
    pub index: u32,
    declared_by: &'static [&'static str],
}

/// The node pool, read-only (group 1 of `common/nodes_read.wgsl`).
pub const NODES_READ_GROUP: SharedGroup = SharedGroup {
    name: "nodes_read",
    index: 1,
    declared_by: &[NODES_PAGE, NODES_READ],
};
/// The node pool, writable (`common/nodes_rw.wgsl`; `nodes_atomic.wgsl` binds alike).
pub const NODES_WRITE_GROUP: SharedGroup = SharedGroup {
    name: "nodes_write",
    index: 1,
    declared_by: &[NODES_PAGE, NODES_RW],
};
/// A built octree's layout, trilinear sampler and albedo bricks (group 2 of
/// `common/octree_lookup.wgsl` and `common/brick_fetch.wgsl`).
pub const ALBEDO_GROUP: SharedGroup = SharedGroup {
    name: "albedo",
    index: 2,
    declared_by: ALBEDO_LOOKUP,
};
/// The same octree's radiance pools and the cone settings (`common/radiance_fetch.wgsl`,
/// `common/cones.wgsl`), in place of its albedo: as the stages tracing cones include them.
pub const RADIANCE_GROUP: SharedGroup = SharedGroup {
    name: "radiance",
    index: 2,
    declared_by: LIGHT_BOUNCE.common,
};
/// The lights and their shadow maps (group 3 of `common/lights.wgsl`).
pub const LIGHTS_GROUP: SharedGroup = SharedGroup {
    name: "lights",
    index: 3,
    declared_by: &[LIGHTS],
};
/// The material textures' atlas (group 1 of `common/textures.wgsl`).
pub const TEXTURES_GROUP: SharedGroup = SharedGroup {
    name: "textures",
    index: 1,
    declared_by: &[TEXTURES],
};

/// Every shared group, for the layout test.
pub const SHARED: &[&SharedGroup] = &[
    &TEXTURES_GROUP,
    &NODES_READ_GROUP,
    &NODES_WRITE_GROUP,
    &ALBEDO_GROUP,
    &RADIANCE_GROUP,
    &LIGHTS_GROUP,
];

impl SharedGroup {
    fn source(&self) -> String {
        self.declared_by.join("\n")
    }

    /// The device's one layout of this group, read from its declarations.
    pub fn layout(&self, ctx: &Context) -> wgpu::BindGroupLayout {
        let src = ctx.settings().patched(self.source());
        ctx.shared_layout(&src, || {
            // Invalid declarations (a shader patch) give an empty layout: binding to it fails
            // with wgpu's error, as the stages' modules do.
            Reflection::new(ctx, self.name, &src)
                .map(|r| r.declared_entries(self.index, wgpu::ShaderStages::COMPUTE))
                .unwrap_or_default()
        })
    }

    /// This group holding `resources` at bindings 0, 1, ... in declaration order.
    pub fn bind<'a>(
        &self,
        ctx: &Context,
        resources: impl IntoIterator<Item = wgpu::BindingResource<'a>>,
    ) -> wgpu::BindGroup {
        let entries: Vec<(u32, wgpu::BindingResource)> =
            resources.into_iter().enumerate().map(|(i, r)| (i as u32, r)).collect();
        ctx.bind_group(&self.layout(ctx), &format!("svo.{}", self.name), &entries)
    }
}

/// Every stage, for validation.
pub const ALL: &[&Stage] = &[
    &VOXELIZE_SETUP,
    &VOXELIZE_RASTER,
    &VOXELIZE_COMPUTE,
    &INDIRECT_ARGS,
    &OCTREE_UNIQUE,
    &OCTREE_FLAG,
    &OCTREE_CREATE,
    &OCTREE_INIT,
    &VOXELS_MERGE,
    &VOXELS_COMPACT,
    &OCTREE_LEVELS,
    &OCTREE_MIPMAP,
    &OCTREE_NORMALS,
    &BRICKS_WRITE,
    &BRICKS_UPDATE,
    &OCTREE_SAMPLE,
    &OCTREE_LEAF_NORMALS,
    &OCTREE_RAYCAST,
    &RADIANCE_MIPMAP,
    &RADIANCE_BRICKS,
    &LIGHT_INJECT,
    &LIGHT_BOUNCE,
    &RENDER_SHADOW,
    &RENDER_FACES,
    &RENDER_GBUFFER,
    &RENDER_SHADE,
    &VIEW_BLIT,
];

/// A Rust struct that mirrors a WGSL struct, for the layout test: the WGSL name, a stage that
/// declares it, the Rust size and its members' names and offsets (padding left out).
#[cfg(test)]
pub(crate) struct Mirror {
    pub rust: &'static str,
    pub wgsl: &'static str,
    pub stage: &'static Stage,
    pub size: usize,
    pub members: Vec<(&'static str, usize)>,
}

/// `mirror!(RustType => "WgslName" in STAGE; field, ...)`: the [`Mirror`] of a `#[repr(C)]` struct.
#[cfg(test)]
macro_rules! mirror {
    ($ty:ty => $wgsl:literal in $stage:expr; $($field:ident),+ $(,)?) => {
        $crate::shaders::Mirror {
            rust: stringify!($ty),
            wgsl: $wgsl,
            stage: &$stage,
            size: std::mem::size_of::<$ty>(),
            members: vec![$((stringify!($field), std::mem::offset_of!($ty, $field))),+],
        }
    };
}
#[cfg(test)]
pub(crate) use mirror;

/// A Rust constant that a WGSL stage declares too: its name there, the stage, its value.
#[cfg(test)]
pub(crate) type SharedConstant = (&'static str, &'static Stage, f64);

#[cfg(test)]
mod tests {
    use super::{
        SharedGroup, Stage, ALBEDO_GROUP, ALL, LIGHTS_GROUP, NODES_READ_GROUP, NODES_WRITE_GROUP, RADIANCE_GROUP,
        RENDER_SHADE, SHARED,
    };
    use crate::gpu::Reflection;
    use naga::valid::{ValidationFlags, Validator};
    use std::path::Path;

    fn parse(stage: &Stage) -> naga::Module {
        let src = stage.source();
        naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("{}: {}", stage.name, e.emit_to_string(&src)))
    }

    #[test]
    fn every_shader_validates_with_the_capabilities_the_device_is_given() {
        let ctx = crate::Context::shared().expect("a GPU adapter (lavapipe in CI)");
        // As wgpu validates a device's shaders: its features and downlevel flags, mapped by the
        // bridge crate wgpu uses.
        let caps = wgpu_naga_bridge::features_to_naga_capabilities(ctx.device.features(), ctx.downlevel_flags());
        for stage in ALL {
            let module = parse(stage);
            Validator::new(ValidationFlags::all(), caps)
                .validate(&module)
                .unwrap_or_else(|e| panic!("{}: {}", stage.name, e.emit_to_string(&stage.source())));
            let storage = module
                .global_variables
                .iter()
                .filter(|(_, g)| matches!(g.space, naga::AddressSpace::Storage { .. }))
                .count() as u32;
            assert!(
                storage <= ctx.limits.max_storage_buffers_per_shader_stage,
                "{}: {storage} storage buffers, more than the device binds in a stage",
                stage.name
            );
        }
    }

    /// lavapipe (Mesa 22.3) inlines uniform-buffer values that reach control flow into a clone of
    /// the shader at every dispatch and never frees it (0.2-0.5 MiB a call): parameters live in
    /// read-only storage buffers instead.
    #[test]
    fn no_shader_reads_a_uniform_buffer() {
        for stage in ALL {
            let module = parse(stage);
            for (_, g) in module.global_variables.iter() {
                assert!(
                    g.space != naga::AddressSpace::Uniform,
                    "{}: {:?} is a uniform; declare it var<storage, read>",
                    stage.name,
                    g.name
                );
            }
        }
    }

    /// Every file in `shaders/` is a stage's body, every file in `shaders/common/` is included by
    /// a stage, and every stage is in `ALL`: a file that is not registered is never validated.
    #[test]
    fn every_shader_file_is_registered() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shaders");
        let read = |d: &Path| -> Vec<(String, String)> {
            let mut v: Vec<_> = std::fs::read_dir(d)
                .unwrap()
                .map(|e| e.unwrap().path())
                .filter(|p| p.extension().is_some_and(|x| x == "wgsl"))
                .map(|p| (p.display().to_string(), std::fs::read_to_string(&p).unwrap()))
                .collect();
            v.sort();
            v
        };
        let stages = read(&dir);
        assert!(stages.len() >= 19, "{} stage files", stages.len());
        for (path, text) in &stages {
            assert!(
                ALL.iter().any(|s| s.body == text),
                "{path} is no stage's body in shaders.rs ALL"
            );
        }
        for (path, text) in read(&dir.join("common")) {
            assert!(
                ALL.iter().any(|s| s.common.contains(&text.as_str())),
                "{path} is included by no stage in shaders.rs ALL"
            );
        }
    }

    fn struct_layout(module: &naga::Module, name: &str) -> Option<(u32, Vec<(String, u32)>)> {
        module.types.iter().find_map(|(_, t)| match (&t.name, &t.inner) {
            (Some(n), naga::TypeInner::Struct { members, span }) if n == name => Some((
                *span,
                members
                    .iter()
                    .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                    .collect(),
            )),
            _ => None,
        })
    }

    /// Every Rust struct that mirrors a WGSL struct has its size and its members' names and
    /// offsets, as naga lays the WGSL out; padding may be split differently.
    #[test]
    fn mirrored_structs_match_their_wgsl_layouts() {
        let mirrors: Vec<_> = [
            crate::voxelize::mirrors(),
            crate::octree::mirrors(),
            crate::render::mirrors(),
            vec![crate::build::shared().0],
        ]
        .into_iter()
        .flatten()
        .collect();
        for m in &mirrors {
            let module = parse(m.stage);
            let (span, members) = struct_layout(&module, m.wgsl)
                .unwrap_or_else(|| panic!("{} declares no struct {}", m.stage.name, m.wgsl));
            assert_eq!(span as usize, m.size, "{} ({}) size", m.rust, m.wgsl);
            let named: Vec<(&str, usize)> = members
                .iter()
                .filter(|(n, _)| !n.starts_with('_'))
                .map(|(n, o)| (n.as_str(), *o as usize))
                .collect();
            assert_eq!(named, m.members, "{} against {} in {}", m.rust, m.wgsl, m.stage.name);
        }
        // Every struct documented as a mirror is checked here.
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
        let mut documented = Vec::new();
        let mut dirs = vec![src];
        while let Some(d) = dirs.pop() {
            for e in std::fs::read_dir(d).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    dirs.push(p);
                } else if p.extension().is_some_and(|x| x == "rs") {
                    let text = std::fs::read_to_string(&p).unwrap();
                    for line in text.lines().filter(|l| l.trim_start().starts_with("/// Mirrors `")) {
                        let name = line.split('`').nth(1).unwrap().to_string();
                        documented.push((p.display().to_string(), name));
                    }
                }
            }
        }
        assert!(documented.len() >= 10, "{documented:?}");
        for (file, name) in documented {
            assert!(
                mirrors.iter().any(|m| m.wgsl == name),
                "{file}: `{name}` is mirrored but not checked"
            );
        }
    }

    /// Every Rust constant that a shader declares too has the shader's value.
    #[test]
    fn shared_constants_match_their_wgsl_values() {
        let mut shared = [crate::voxelize::constants(), crate::render::constants()].concat();
        shared.push(crate::build::shared().1);
        assert!(shared.len() >= 10);
        for (name, stage, value) in shared {
            let module = parse(stage);
            let init = module
                .constants
                .iter()
                .find(|(_, c)| c.name.as_deref() == Some(name))
                .map(|(_, c)| c.init)
                .or_else(|| {
                    module
                        .overrides
                        .iter()
                        .find(|(_, o)| o.name.as_deref() == Some(name))
                        .and_then(|(_, o)| o.init)
                })
                .unwrap_or_else(|| panic!("{} declares no constant {name}", stage.name));
            let wgsl = match module.global_expressions[init] {
                naga::Expression::Literal(naga::Literal::U32(v)) => v as f64,
                naga::Expression::Literal(naga::Literal::I32(v)) => v as f64,
                naga::Expression::Literal(naga::Literal::F32(v)) => v as f64,
                ref e => panic!("{name} in {}: not a literal ({e:?})", stage.name),
            };
            assert_eq!(wgsl, value, "{name} in {}", stage.name);
        }
    }

    /// Every shared group (1 and up) a stage declares is one [`SharedGroup`]'s layout, so the
    /// bind group its owner makes fits the stage's pipeline; no stage needs more than WebGPU's
    /// four groups; every shared group is bound by some stage.
    #[test]
    fn every_shared_group_a_stage_declares_is_one_shared_group() {
        let ctx = crate::Context::shared().expect("a GPU adapter (lavapipe in CI)");
        let c = wgpu::ShaderStages::COMPUTE;
        let shared: Vec<_> = SHARED
            .iter()
            .map(|g| {
                (
                    g,
                    Reflection::new(&ctx, g.name, &g.source())
                        .unwrap()
                        .declared_entries(g.index, c),
                )
            })
            .collect();
        let mut bound = vec![false; shared.len()];
        for stage in ALL {
            let r = Reflection::new(&ctx, stage.name, &stage.source()).unwrap();
            for group in 1..8 {
                let e = r.declared_entries(group, c);
                if e.is_empty() {
                    continue;
                }
                assert!(group < 4, "{}: group {group}; WebGPU guarantees 4", stage.name);
                let found = shared.iter().position(|(g, s)| g.index == group && *s == e);
                let Some(i) = found else {
                    panic!("{}: group {group} is no SharedGroup: {e:?}", stage.name)
                };
                bound[i] = true;
            }
        }
        for ((g, _), b) in shared.iter().zip(bound) {
            assert!(b, "no stage binds {}", g.name);
        }
    }

    /// Binding types as WGSL declares them: storage access, filterable only where a filtering
    /// sampler samples the texture, depth textures and comparison samplers, per-entry use.
    #[test]
    fn layouts_read_from_wgsl_have_the_declared_types() {
        use wgpu::{BindingType as B, BufferBindingType as Bb, TextureSampleType as T, TextureViewDimension as D};
        let ctx = crate::Context::shared().expect("a GPU adapter (lavapipe in CI)");
        let c = wgpu::ShaderStages::COMPUTE;
        let types = |g: &SharedGroup| -> Vec<B> {
            Reflection::new(&ctx, g.name, &g.source())
                .unwrap()
                .declared_entries(g.index, c)
                .iter()
                .map(|e| e.ty)
                .collect()
        };
        let storage = |read_only| B::Buffer {
            ty: Bb::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        };
        let texture = |sample_type, view_dimension| B::Texture {
            sample_type,
            view_dimension,
            multisampled: false,
        };
        assert_eq!(types(&NODES_READ_GROUP), vec![storage(true); 4]);
        assert_eq!(types(&NODES_WRITE_GROUP), vec![storage(false); 4]);
        assert_eq!(
            types(&LIGHTS_GROUP),
            vec![
                storage(true),
                storage(true),
                texture(T::Depth, D::D2Array),
                B::Sampler(wgpu::SamplerBindingType::Comparison)
            ]
        );
        let filterable = T::Float { filterable: true };
        assert_eq!(
            types(&ALBEDO_GROUP),
            vec![
                storage(true),
                B::Sampler(wgpu::SamplerBindingType::Filtering),
                texture(filterable, D::D3)
            ]
        );
        let radiance = types(&RADIANCE_GROUP);
        assert_eq!(radiance.len(), 11);
        assert!(radiance[2..8].iter().all(|t| *t == texture(filterable, D::D3)));
        // The sky's map and its sampler, after the cone settings.
        assert_eq!(
            radiance[9..],
            [
                texture(filterable, D::D2),
                B::Sampler(wgpu::SamplerBindingType::Filtering)
            ]
        );
        // The G-buffer (rgba32float) is loaded, never filtered; the diffuse entry point does not
        // read the albedo target (binding 3) the shading one does.
        let shade = Reflection::new(&ctx, "render_shade", &RENDER_SHADE.source()).unwrap();
        let own = |entry| shade.used_entries(0, &[(entry, c)]);
        let g_position = own("shade").into_iter().find(|e| e.binding == 1).expect("g_position");
        assert_eq!(g_position.ty, texture(T::Float { filterable: false }, D::D2));
        assert!(own("shade").iter().any(|e| e.binding == 3));
        assert!(!own("diffuse").iter().any(|e| e.binding == 3));
        assert_eq!(shade.groups_used("diffuse"), vec![0, 1, 2]);
        // The shading entry point reads the sky (group 2) for the background.
        assert_eq!(shade.groups_used("shade"), vec![0, 2, 3]);
    }

    #[test]
    fn triangle_records_have_the_rust_size() {
        let module = parse(&super::VOXELIZE_SETUP);
        let (span, _) = struct_layout(&module, "Tri").expect("Tri");
        assert_eq!(span as u64, crate::voxelize::TRI_BYTES);
    }
}
