//! Measurements: beam transmittance, image metrics, per-level statistics and the speed-error report.

pub mod beams;
pub mod bench;
pub mod metrics;
pub mod plot;
pub mod rays;
pub mod row;
pub mod stats;
