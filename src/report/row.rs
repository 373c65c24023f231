//! One measured row of the speed-error report: what the bench writes and the plot draws.

use crate::report::metrics::ImageError;

/// One row of the report.
#[derive(Clone, Debug)]
pub struct Row {
    /// The scene.
    pub scene: String,
    /// The camera.
    pub camera: String,
    /// The method (cone, raster, ablations).
    pub method: String,
    /// Its setting (bias, samples).
    pub variant: String,
    /// GPU ms, median of warm runs.
    pub gpu_ms: f64,
    /// The levels the cone used.
    pub levels: String,
    /// The image error against the reference.
    pub err: ImageError,
}
