//! Models shared by the GPU stages and their mirrors: the separating-axis test, the surface slab and beam compositing.

pub mod composite;
pub mod march;
pub mod sat;
pub mod slab;
