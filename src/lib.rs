//! hitex: a hierarchical 3D texture (Shinya, "Hierarchical 3D-Texture", GI '92) built from a
//! triangle mesh with wgpu compute shaders, stage by stage as the files are named:
//! mesh → grid → voxelize (brick pool) → … Each GPU stage has a CPU mirror in `cpu/`.

// The CPU mirrors index axes and words the way the shaders do; iterator rewrites would hide that.
#![allow(clippy::needless_range_loop)]

pub mod bamboo;
pub mod beams;
pub mod bench;
pub mod brick_pool;
pub mod camera;
pub mod cone_march;
pub mod cpu;
pub mod cull;
pub mod gpu;
pub mod grid;
pub mod htex;
pub mod image_out;
pub mod light;
pub mod mesh;
pub mod metrics;
pub mod output;
pub mod payload;
pub mod plot;
pub mod pool;
pub mod pyramid;
pub mod raster;
pub mod reduce;
pub mod reference;
pub mod rng;
pub mod scan;
pub mod scene;
pub mod shaders;
pub mod stats;
pub mod viewer;
pub mod voxelize;
