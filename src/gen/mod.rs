//! Procedural test assets: the bamboo and its seeded random numbers.

pub mod bamboo;
pub mod rng;
