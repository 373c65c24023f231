//! CPU mirrors of the GPU stages: plain loops in f64, the executable spec the GPU is tested against.

pub mod composite;
pub mod cone_march;
pub mod format;
pub mod payload;
pub mod rays;
pub mod reduce;
pub mod sat;
pub mod slab;
pub mod voxelize;
