//! The GPU context over a wgpu device, and the compiled shader stages.

pub mod context;
pub mod paged;
pub mod pages;
pub mod shaders;
