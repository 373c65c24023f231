//! Every compute pipeline of the build, compiled once per device (lavapipe compiles slowly), and
//! the bind-group layout of each stage in one table that a test checks against naga's reflection.

use crate::build::scan::ScanPipelines;
use crate::error::Result;
use crate::gpu::context::{made_once, Bind, GpuContext, Stage};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

pub use crate::gpu::context::Layout;

use Bind::*;

/// The bind-group layouts of the build's stages, binding 0 first.
pub const LAYOUTS: [Layout; 4] = [
    (
        "pool",
        &[
            Uniform, ReadWrite, ReadWrite, ReadWrite, ReadWrite, ReadWrite,
        ],
        &["assign_slots", "count_voxels"],
    ),
    (
        "voxelize",
        &[
            Uniform, Read, Read, ReadWrite, ReadWrite, ReadWrite, ReadWrite, ReadWrite, ReadWrite,
            ReadWrite, ReadWrite, Read, ReadWrite,
        ],
        &["count_pairs", "mark_bricks", "fill_bricks", "scatter_hits"],
    ),
    (
        "payload",
        // bindings 0-3: the pair walk
        &[
            Uniform, Read, Read, ReadWrite, // pair walk
            Read, Read, Read, ReadWrite, ReadWrite, Read, ReadWrite, Uniform, ReadWrite, Read,
            Read, ReadWrite, ReadWrite, ReadWrite,
        ],
        &[
            "payload_clear",
            "payload_pairs",
            "payload_raster",
            "payload_finalize",
            "payload_slab",
            "payload_slab_pack",
        ],
    ),
    (
        "reduce",
        &[
            Uniform, Read, Read, Read, Read, Read, ReadWrite, Read, ReadWrite, Read, Read,
            ReadWrite, ReadWrite, ReadWrite,
        ],
        &[
            "reduce_mark",
            "reduce_occupancy",
            "reduce_cells",
            "reduce_payload",
        ],
    ),
];

/// The paged arrays of the payload stage (page 0's binding and access): the level-0 payload.
pub const PAYLOAD_PAGED: &[(u32, Bind)] = &[(10, ReadWrite)];
/// The paged arrays of the reduction: the child level's payload, the parent's.
pub const REDUCE_PAGED: &[(u32, Bind)] = &[(5, Read), (11, ReadWrite)];

/// The payload and reduction stages compiled for one page count.
pub struct PagedStages {
    /// The level-0 payload.
    pub payload: Stage,
    /// One level from the one below.
    pub reduce: Stage,
}

/// All compiled pipelines, built once per device (lavapipe compiles slowly).
pub struct Pipelines {
    /// The prefix sum.
    pub scan: ScanPipelines,
    /// Brick-pool bookkeeping (slots, voxel offsets).
    pub pool: Stage,
    /// Pair counting and the conservative voxelization.
    pub voxelize: Stage,
    /// Per-word voxel numbers of a level (`crate::build::pool::word_ranks`).
    pub ranks: Stage,
    /// The level-0 payload.
    pub payload: Stage,
    /// One level from the one below.
    pub reduce: Stage,
    /// The payload and reduction stages for more than one page, compiled on first use:
    /// (pages, page shift) → stages.
    paged: Mutex<HashMap<(u32, u32), Arc<PagedStages>>>,
}

impl Pipelines {
    /// Compiles every stage (the context checked the device's limits when it was made).
    pub fn new(ctx: &GpuContext) -> Result<Self> {
        let stage = |i: usize| {
            let (name, binds, entries) = LAYOUTS[i];
            Stage::new(ctx, name, binds, entries)
        };
        ctx.scoped("compiling shaders", || {
            Ok(Self {
                scan: ScanPipelines::new(ctx),
                pool: stage(0),
                voxelize: stage(1),
                ranks: {
                    let (name, binds, entries) = crate::build::pool::RANKS_LAYOUT;
                    Stage::new(ctx, name, binds, entries)
                },
                payload: stage(2),
                reduce: stage(3),
                paged: Mutex::new(HashMap::new()),
            })
        })
    }

    /// Runs `f` with the payload and reduction stages that bind `pages` pages of the device's
    /// page size (the one-page stages for 1).
    pub fn with_pages<R>(
        &self,
        ctx: &GpuContext,
        pages: u32,
        f: impl FnOnce(&Stage, &Stage) -> R,
    ) -> Result<R> {
        if pages <= 1 {
            return Ok(f(&self.payload, &self.reduce));
        }
        let key = (pages, ctx.page_shift());
        let stages = made_once(ctx, &self.paged, key, "compiling paged shaders", || {
            let make = |i: usize, paged| {
                let (name, binds, entries) = LAYOUTS[i];
                Stage::new_paged(ctx, name, binds, entries, paged, key.0, key.1)
            };
            PagedStages {
                payload: make(2, PAYLOAD_PAGED),
                reduce: make(3, REDUCE_PAGED),
            }
        })?;
        Ok(f(&stages.payload, &stages.reduce))
    }
}
