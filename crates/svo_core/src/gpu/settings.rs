//! Development and test settings of a context: read once from the environment when the context is
//! made (the environment is how a user sets them from a shell), then overridable by tests through
//! [`super::Context::set_settings`]. Nothing deeper in the core reads the environment.

use crate::error::{Result, SvoError};
use std::sync::Arc;

/// Knobs for tests and shader development; the defaults are what users run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Settings {
    /// Fragments one fragment list holds, at most (`SVO_FRAGMENT_LIMIT`; None: what one storage
    /// binding holds). Small limits exercise chunking and triangle splitting on small meshes.
    pub fragment_limit: Option<u32>,
    /// Triangles whose pixel footprint is at most this many pixels are voxelized by the compute
    /// pass, the rest by the rasterizer (`SVO_SMALL_TRIANGLE_PIXELS`; None: the measured
    /// default). 0 sends every triangle to the rasterizer, `u32::MAX` every one whose fragment
    /// bound lavapipe's loops allow to compute: both give the same voxels.
    pub small_triangle_pixels: Option<u32>,
    /// Node tiles one page of the node pool holds, at most, rounded up to a power of two
    /// (`SVO_NODE_PAGE_TILES`; None: what one binding holds). Pipelines are specialised on the page
    /// size, so it is fixed when the context is made.
    pub node_page_tiles: Option<u32>,
    /// Bytes one range of the brick pass's staging buffer holds, at most, and the node values of
    /// the radiance pools the renderer's brick pass writes at once (`SVO_BRICK_STAGING_BYTES`;
    /// None: one binding).
    pub brick_staging_bytes: Option<u64>,
    /// Text replacements applied to every stage's WGSL as pipelines are made: pairs `old`
    /// `\n----\n` `new`, separated by `\n====\n` (`SVO_SHADER_PATCH` names a file holding them).
    /// Renderers made with and without a patch, in one process, compare shader variants without
    /// a rebuild (lavapipe's timings drift between processes by more than most changes move them).
    pub shader_patch: Option<Arc<str>>,
    /// Print wall-clock milliseconds at each step of a build to stderr (`SVO_TRACE`).
    pub trace: bool,
}

impl Settings {
    /// The settings the environment gives; a value that does not parse is an `InvalidArgument`
    /// error naming the variable.
    pub fn from_env() -> Result<Settings> {
        fn parsed<T: std::str::FromStr>(name: &str) -> Result<Option<T>> {
            match std::env::var(name) {
                Err(_) => Ok(None),
                Ok(v) => v.trim().parse().map(Some).map_err(|_| {
                    SvoError::InvalidArgument(format!("{name}={v:?} is not a positive integer: unset it or fix it"))
                }),
            }
        }
        let shader_patch = match std::env::var_os("SVO_SHADER_PATCH") {
            None => None,
            Some(path) => Some(Arc::from(
                std::fs::read_to_string(&path)
                    .map_err(|e| SvoError::io(std::path::Path::new(&path), e))?
                    .as_str(),
            )),
        };
        Ok(Settings {
            fragment_limit: parsed("SVO_FRAGMENT_LIMIT")?,
            small_triangle_pixels: parsed("SVO_SMALL_TRIANGLE_PIXELS")?,
            node_page_tiles: parsed("SVO_NODE_PAGE_TILES")?,
            brick_staging_bytes: parsed("SVO_BRICK_STAGING_BYTES")?,
            shader_patch,
            trace: std::env::var_os("SVO_TRACE").is_some(),
        })
    }

    /// `source` with the shader patch's replacements applied.
    pub fn patched(&self, source: String) -> String {
        match &self.shader_patch {
            None => source,
            Some(patch) => patch
                .split("\n====\n")
                .filter_map(|pair| pair.split_once("\n----\n"))
                .fold(source, |s, (old, new)| s.replace(old, new)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patches_replace_each_old_text_with_its_new_one() {
        let settings = Settings {
            shader_patch: Some(
                "let a = 1;\n----\nlet a = 7;\n====\nlet c = a;\n----\nlet c = b;\n====\nno separator".into(),
            ),
            ..Settings::default()
        };
        let src = "let a = 1;\nlet b = 2;\nlet c = a;".to_string();
        assert_eq!(settings.patched(src.clone()), "let a = 7;\nlet b = 2;\nlet c = b;");
        assert_eq!(Settings::default().patched(src.clone()), src);
    }
}
