//! CPU mirrors of the GPU stages: plain loops in f64, the executable spec the GPU is tested against.

pub mod cone_march;
pub mod payload;
pub mod reduce;
pub mod voxelize;
