//! Procedural test assets: the bamboo, the grove of bamboo instances and their seeded random numbers.

pub mod bamboo;
pub mod grove;
pub mod rng;
