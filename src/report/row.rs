//! One measured row of the speed-error report: what the bench writes and the plot draws.

use crate::report::metrics::ImageError;

/// One row of the report.
#[derive(Clone, Debug)]
pub struct Row {
    pub scene: String,
    pub camera: String,
    pub method: String,
    pub variant: String,
    pub gpu_ms: f64,
    pub levels: String,
    pub err: ImageError,
}
