//! Output files appear whole or not at all: written to a temporary file beside the target, then
//! renamed over it.

use crate::error::Result;
use anyhow::Context as _;
use std::path::Path;

/// Writes `bytes` to a temporary file beside `path`, then renames it: a failure leaves no half-written file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let tmp = dir.join(format!(
        ".{}.tmp{}",
        path.file_name().and_then(|n| n.to_str()).unwrap_or("out"),
        std::process::id()
    ));
    let res = std::fs::write(&tmp, bytes).and_then(|_| std::fs::rename(&tmp, path));
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    Ok(res.with_context(|| format!("cannot write {}", path.display()))?)
}
