//! Measurements: beam transmittance, image metrics, per-level statistics and the speed-error report.

pub mod beams;
#[cfg(feature = "report")]
pub mod bench;
#[cfg(feature = "report")]
pub mod metrics;
#[cfg(feature = "report")]
pub mod plot;
pub mod rays;
#[cfg(feature = "report")]
pub mod row;
pub mod stats;
