//! Arrays larger than one storage binding, split into pages: page p holds words
//! [p·2^shift, (p + 1)·2^shift), each page its own buffer and binding. A shader addresses the
//! array by its global word index through one generated accessor (`NAME_load(i)`,
//! `NAME_store(i, v)`, `src/gpu/shaders.rs`) that picks the page by `i >> shift`; with one page
//! it is the plain array. A power-of-two page keeps that a shift and a mask, and the contents do
//! not depend on the page size: an array split into pages holds the same words in the same
//! order as one buffer would.

use crate::error::{Error, Result};

/// The environment variable that sets the page size in bytes (a power of two), so the
/// multi-page path runs on small grids; unset: the largest power of two one binding holds.
pub const PAGE_BYTES_VAR: &str = "HITEX_PAGE_BYTES";
/// The smallest page accepted (bytes): a few hundred voxels' payload.
pub const MIN_PAGE_BYTES: u64 = 4096;
/// Most pages any stage binds of one array, so the accessor's switch stays small; the device's
/// storage buffers per stage usually bound it first (lavapipe's 32 allow 11: the reduction binds
/// the child's pages and the parent's).
pub const MAX_PAGES: u32 = 16;
/// The word shift of a stage compiled for one page: its page is the whole array (any index of
/// a u32 word array below 2^31 lies in page 0).
pub const ONE_PAGE_SHIFT: u32 = 31;
/// First binding number of a paged array's pages after its first (role r: 32·(r + 1) + page).
pub const PAGE_BINDING_BASE: u32 = 32;

/// Per paged stage: (stage, storage buffers it binds besides its paged arrays, paged arrays).
/// A test checks these against the stages' layouts.
pub const PAGED_STAGES: [(&str, u32, u32); 3] =
    [("payload", 15, 1), ("reduce", 11, 2), ("cone_march", 6, 1)];

/// Pages of one array that every paged stage can bind within the device's storage buffers per
/// stage (at least 1, at most `MAX_PAGES`).
pub fn max_pages(limits: &wgpu::Limits) -> u32 {
    PAGED_STAGES
        .iter()
        .map(|&(_, fixed, n)| {
            limits
                .max_storage_buffers_per_shader_stage
                .saturating_sub(fixed)
                / n
        })
        .min()
        .unwrap_or(1)
        .clamp(1, MAX_PAGES)
}

/// `HITEX_PAGE_BYTES` as bytes (a power of two of at least `MIN_PAGE_BYTES`), None when unset.
pub fn page_bytes_from_env() -> Result<Option<u64>> {
    let Ok(v) = std::env::var(PAGE_BYTES_VAR) else {
        return Ok(None);
    };
    match v.trim().parse::<u64>() {
        Ok(b) if b >= MIN_PAGE_BYTES && b.is_power_of_two() => Ok(Some(b)),
        _ => Err(Error::Input(format!(
            "{PAGE_BYTES_VAR}={v}: expected a page size in bytes, a power of two of at least \
             {MIN_PAGE_BYTES}"
        ))),
    }
}

/// The binding number of page `page` of the stage's paged array `role` (page 0 keeps the
/// array's own binding).
pub fn page_binding(first: u32, role: u32, page: u32) -> u32 {
    if page == 0 {
        first
    } else {
        PAGE_BINDING_BASE * (role + 1) + page
    }
}
