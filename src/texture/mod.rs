//! The hierarchical 3D texture and what it is made from: mesh, grid, brick pool, payload format, pyramid and its file.

pub mod albedo_map;
pub mod asset_file;
pub mod brick_pool;
pub mod fit;
pub mod footprint;
pub mod format;
pub mod grid;
pub mod htex;
pub mod mesh;
pub mod pairs;
pub mod pyramid;
