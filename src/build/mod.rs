//! Building a pyramid on the GPU: voxelize the mesh into a brick pool, compute the level-0 payload, reduce it level by level, cull hidden voxels.

pub mod cull;
pub mod payload;
pub mod pipelines;
pub mod pool;
pub mod reduce;
pub mod scan;
pub mod voxelize;
