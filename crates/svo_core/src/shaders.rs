//! WGSL sources. Each stage is one file in `shaders/`; the shared files in `shaders/common/` are
//! prepended (WGSL has no imports), so every module is valid WGSL on its own and naga-checked.

const GRID: &str = include_str!("../../../shaders/common/grid.wgsl");
const TRIANGLE: &str = include_str!("../../../shaders/common/triangle.wgsl");
const OCTREE: &str = include_str!("../../../shaders/common/octree.wgsl");
const OCTREE_LOOKUP: &str = include_str!("../../../shaders/common/octree_lookup.wgsl");
const BRICK_FETCH: &str = include_str!("../../../shaders/common/brick_fetch.wgsl");
const RADIANCE_FETCH: &str = include_str!("../../../shaders/common/radiance_fetch.wgsl");
const NODES_PAGE: &str = include_str!("../../../shaders/common/nodes_page.wgsl");
const NODES_GET: &str = include_str!("../../../shaders/common/nodes_get.wgsl");
const NODE_VALUES: &str = include_str!("../../../shaders/common/node_values.wgsl");
const NODES_READ: &str = include_str!("../../../shaders/common/nodes_read.wgsl");
const NODES_RW: &str = include_str!("../../../shaders/common/nodes_rw.wgsl");
const NODES_ATOMIC: &str = include_str!("../../../shaders/common/nodes_atomic.wgsl");
const RADIANCE_VALUES: &str = include_str!("../../../shaders/common/radiance_values.wgsl");
const LIGHTS: &str = include_str!("../../../shaders/common/lights.wgsl");
const CONES: &str = include_str!("../../../shaders/common/cones.wgsl");
const LEAF_TILES: &str = include_str!("../../../shaders/common/leaf_tiles.wgsl");
const MATERIALS: &str = include_str!("../../../shaders/common/materials.wgsl");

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

/// Where `SVO_SHADER_PATCH` names a file, the text replacements it holds are applied to every
/// stage's source as pipelines are made: pairs `old` `\n----\n` `new`, separated by `\n====\n`.
/// For development: a Renderer made with one patch and another made without it, in the same
/// process, compare shader variants without rebuilding (lavapipe's timings drift between
/// processes by more than most changes move them).
fn patched(source: String, patch: &str) -> String {
    patch
        .split("\n====\n")
        .filter_map(|pair| pair.split_once("\n----\n"))
        .fold(source, |s, (old, new)| s.replace(old, new))
}

impl Stage {
    pub fn source(&self) -> String {
        let mut s = String::new();
        for c in self.common {
            s.push_str(c);
            s.push('\n');
        }
        s.push_str(self.body);
        match std::env::var_os("SVO_SHADER_PATCH").map(std::fs::read_to_string) {
            Some(Ok(patch)) => patched(s, &patch),
            Some(Err(e)) => {
                eprintln!("svo: SVO_SHADER_PATCH: {e}; shaders left as they are");
                s
            }
            None => s,
        }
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
    common: &[GRID, TRIANGLE],
    body: include_str!("../../../shaders/voxelize_raster.wgsl"),
};
pub const INDIRECT_ARGS: Stage = Stage {
    name: "indirect_args",
    common: &[GRID],
    body: include_str!("../../../shaders/indirect_args.wgsl"),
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
    common: &[GRID, NODES_PAGE, NODES_READ, NODES_GET],
    body: include_str!("../../../shaders/voxels_merge.wgsl"),
};
pub const VOXELS_COMPACT: Stage = Stage {
    name: "voxels_compact",
    common: &[GRID],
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
pub const BRICKS_WRITE: Stage = Stage {
    name: "bricks_write",
    common: &[GRID, OCTREE, NODES_PAGE, NODES_READ, NODES_GET, NODE_VALUES],
    body: include_str!("../../../shaders/bricks_write.wgsl"),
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
    common: &[GRID, OCTREE, NODES_PAGE, NODES_READ, NODES_GET, RADIANCE_VALUES],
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
    common: &[],
    body: include_str!("../../../shaders/render_shadow.wgsl"),
};
pub const RENDER_GBUFFER: Stage = Stage {
    name: "render_gbuffer",
    common: &[MATERIALS],
    body: include_str!("../../../shaders/render_gbuffer.wgsl"),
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
    /// The shader module of a render (vertex + fragment) stage.
    pub fn module(&self, ctx: &crate::gpu::Context) -> wgpu::ShaderModule {
        ctx.device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(&self.label()),
            source: wgpu::ShaderSource::Wgsl(self.source().into()),
        })
    }

    /// A render pipeline of this stage's `vs` (and `fs` writing `targets`, where given) with a
    /// less-than depth test and depth writes in `depth`; vertex pulling (no vertex buffers),
    /// both faces drawn.
    pub fn depth_pipeline(
        &self,
        ctx: &crate::gpu::Context,
        depth: wgpu::TextureFormat,
        targets: Option<&[Option<wgpu::ColorTargetState>]>,
    ) -> wgpu::RenderPipeline {
        let module = self.module(ctx);
        ctx.device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(&self.label()),
            layout: None,
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: Some(wgpu::DepthStencilState {
                format: depth,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: targets.map(|targets| wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs"),
                compilation_options: Default::default(),
                targets,
            }),
            multiview_mask: None,
            cache: None,
        })
    }

    /// The compute pipeline of entry point `entry`, with the device's node-pool page size.
    pub fn compute_pipeline(&self, ctx: &crate::gpu::Context, entry: &str) -> wgpu::ComputePipeline {
        self.specialized_pipeline(ctx, entry, &[])
    }

    /// The same with these pipeline-overridable constants set (besides `NODE_SHIFT`, which
    /// every stage that reads the node pool gets).
    pub fn specialized_pipeline(
        &self,
        ctx: &crate::gpu::Context,
        entry: &str,
        constants: &[(&str, f64)],
    ) -> wgpu::ComputePipeline {
        let module = self.module(ctx);
        let mut constants = constants.to_vec();
        if self.common.contains(&NODES_PAGE) {
            constants.push(("NODE_SHIFT", ctx.node_page_tiles().trailing_zeros() as f64 + 3.0));
        }
        ctx.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(&self.label()),
            layout: None,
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

/// Every stage, for validation.
pub const ALL: &[&Stage] = &[
    &VOXELIZE_SETUP,
    &VOXELIZE_RASTER,
    &INDIRECT_ARGS,
    &OCTREE_FLAG,
    &OCTREE_CREATE,
    &OCTREE_INIT,
    &VOXELS_MERGE,
    &VOXELS_COMPACT,
    &OCTREE_LEVELS,
    &OCTREE_MIPMAP,
    &BRICKS_WRITE,
    &OCTREE_SAMPLE,
    &OCTREE_LEAF_NORMALS,
    &OCTREE_RAYCAST,
    &RADIANCE_MIPMAP,
    &RADIANCE_BRICKS,
    &LIGHT_INJECT,
    &LIGHT_BOUNCE,
    &RENDER_SHADOW,
    &RENDER_GBUFFER,
    &RENDER_SHADE,
];

#[cfg(test)]
mod tests {
    #[test]
    fn patches_replace_each_old_text_with_its_new_one() {
        let src = "let a = 1;\nlet b = 2;\nlet c = a;".to_string();
        let patch = "let a = 1;\n----\nlet a = 7;\n====\nlet c = a;\n----\nlet c = b;\n====\nno separator";
        assert_eq!(super::patched(src, patch), "let a = 7;\nlet b = 2;\nlet c = b;");
    }

    #[test]
    fn every_shader_validates_with_naga() {
        for stage in super::ALL {
            let module = naga::front::wgsl::parse_str(&stage.source())
                .unwrap_or_else(|e| panic!("{}: {}", stage.name, e.emit_to_string(&stage.source())));
            naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
                .validate(&module)
                .unwrap_or_else(|e| panic!("{}: {}", stage.name, e.emit_to_string(&stage.source())));
        }
    }
}
