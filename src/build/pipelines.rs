//! Every compute pipeline of the build, compiled once per device (lavapipe compiles slowly), and
//! the bind-group layout of each stage in one table that a test checks against naga's reflection.

use crate::build::scan::ScanPipelines;
use crate::error::Result;
use crate::gpu::context::{Bind, GpuContext, Stage};

/// (stage, its bindings in order, its entry points).
pub type Layout = (&'static str, &'static [Bind], &'static [&'static str]);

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
            Uniform, Read, Read, ReadWrite, ReadWrite, ReadWrite, ReadWrite, ReadWrite,
        ],
        &["count_pairs", "mark_bricks", "fill_bricks"],
    ),
    (
        "payload",
        // bindings 0-3: the pair walk
        &[
            Uniform, Read, Read, ReadWrite, // pair walk
            Read, Read, Read, ReadWrite, ReadWrite, Read, ReadWrite, Uniform, ReadWrite, Read,
        ],
        &[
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
            ReadWrite,
        ],
        &["reduce_mark", "reduce_occupancy", "reduce_payload"],
    ),
];

/// All compiled pipelines, built once per device (lavapipe compiles slowly).
pub struct Pipelines {
    /// The prefix sum.
    pub scan: ScanPipelines,
    /// Brick-pool bookkeeping (slots, voxel offsets).
    pub pool: Stage,
    /// Pair counting and the conservative voxelization.
    pub voxelize: Stage,
    /// The level-0 payload.
    pub payload: Stage,
    /// One level from the one below.
    pub reduce: Stage,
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
                payload: stage(2),
                reduce: stage(3),
            })
        })
    }
}
