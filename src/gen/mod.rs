//! Procedural test assets: the bamboo, the grove of bamboo instances, gratings and their seeded random numbers.

pub mod bamboo;
pub mod grating;
pub mod grove;
pub mod rng;
