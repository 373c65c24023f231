//! Procedural test assets: the bamboo (whole or its leaves), a clump of random leaves, the grove of
//! bamboo instances, gratings, a stand of thin culms and their seeded random numbers.

pub mod bamboo;
pub mod clump;
pub mod grating;
pub mod grove;
pub mod rng;
pub mod stand;
