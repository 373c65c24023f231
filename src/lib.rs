//! hitex: a hierarchical 3D texture (Shinya, "Hierarchical 3D-Texture", GI '92) built from a
//! triangle mesh with wgpu compute shaders and rendered by marching digitized cones through it.
//! The folders follow the pipeline: `texture` (mesh → grid → pyramid), `build` (the GPU stages
//! that make it), `render` (cone march and baselines), `report` (measurements); `cpu` holds the
//! CPU mirrors of the GPU stages, `model` what both sides share.

// The CPU mirrors index axes and words the way the shaders do; iterator rewrites would hide that.
#![allow(clippy::needless_range_loop)]

pub mod auto;
pub mod build;
pub mod cpu;
pub mod error;
pub mod gen;
pub mod gpu;
pub mod model;
pub mod output;
pub mod render;
pub mod report;
pub mod texture;
#[cfg(feature = "viewer")]
pub mod viewer;
