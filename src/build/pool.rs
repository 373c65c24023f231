//! GPU bookkeeping of a brick pool (`shaders/pool.wgsl`), the same at every level: slots from
//! the scanned brick flags (brick order), the slot → brick table, and per-slot voxel offsets of
//! the compact voxel lists.

use crate::build::scan::ScanPipelines;
use crate::error::Result;
use crate::gpu::context::{Bind, GpuContext, Layout, Profiler, Stage};
use crate::texture::grid::{Grid, BRICK_WORDS};

/// Uniform block of `pool.wgsl` (`PoolParams`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct PoolParams {
    /// xyz: brick dims; w: allocated slots.
    pub brick_dims: [u32; 4],
}

/// Bindings of `shaders/ranks.wgsl`.
pub const RANKS_LAYOUT: Layout = (
    "ranks",
    &[Bind::Uniform, Bind::Read, Bind::Read, Bind::ReadWrite],
    &["mask_ranks"],
);

/// Uniform block of `ranks.wgsl` (`RankParams`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct RankParams {
    /// Slots of the level.
    pub slots: u32,
    /// Texture-local number of the level's first voxel.
    pub voxel_base: u32,
    /// First rank of the level in the scene's array.
    pub out_base: u32,
    /// Padding to 16 bytes.
    pub _pad: u32,
}

/// One level of the pyramid, resident on the GPU.
pub struct GpuLevel {
    /// The level's grid.
    pub grid: Grid,
    /// Allocated bricks (slots).
    pub bricks: u32,
    /// Stored voxels.
    pub voxels: u32,
    /// Payload words per voxel.
    pub stride: u32,
    /// Slot per brick (dense at brick resolution), or EMPTY.
    pub index: wgpu::Buffer,
    /// BRICK_WORDS occupancy words per slot.
    pub masks: wgpu::Buffer,
    /// Brick per slot.
    pub slot_brick: wgpu::Buffer,
    /// First compact-list entry of each slot.
    pub offsets: wgpu::Buffer,
    /// `stride` words per stored voxel, in slot then bit order, in pages.
    pub payload: crate::gpu::paged::Paged,
}

impl GpuLevel {
    /// Bytes of the brick index.
    pub fn index_bytes(&self) -> u64 {
        self.grid.brick_count() * 4
    }
    /// Bytes of the occupancy masks.
    pub fn mask_bytes(&self) -> u64 {
        self.bricks as u64 * BRICK_WORDS as u64 * 4
    }
    /// Bytes of the payload.
    pub fn payload_bytes(&self) -> u64 {
        self.voxels as u64 * self.stride as u64 * 4
    }
    /// Index + masks + slot table + offsets + payload.
    pub fn total_bytes(&self) -> u64 {
        self.index_bytes() + self.mask_bytes() + 8 * self.bricks as u64 + self.payload_bytes()
    }
}

/// Brick flags scanned into `index`; what `allocate` needs to finish the pool.
pub struct Flagged {
    /// One flag per brick: does it hold surface.
    pub flags: wgpu::Buffer,
    /// Slot per brick after the scan (EMPTY where unflagged).
    pub index: wgpu::Buffer,
    /// The slot count, where the scan leaves it.
    pub total: wgpu::Buffer,
}

/// Records: copy `flags` into a fresh index buffer and scan it (exclusive): slots in brick order.
pub fn scan_flags(
    ctx: &GpuContext,
    scan: &ScanPipelines,
    enc: &mut wgpu::CommandEncoder,
    prof: &mut Profiler,
    grid: &Grid,
    flags: wgpu::Buffer,
) -> Flagged {
    let nb = grid.brick_count();
    let index = ctx.storage("brick index", nb * 4);
    enc.copy_buffer_to_buffer(&flags, 0, &index, 0, nb * 4);
    let total = scan.scan(ctx, enc, prof, "scan_bricks", &index, nb);
    Flagged {
        flags,
        index,
        total,
    }
}

/// Masks, slot table and offsets of a pool whose flags were scanned; `fill` records what writes
/// the occupancy masks (it gets the masks buffer and the slot count). Returns the level without
/// payload.
pub fn allocate(
    ctx: &GpuContext,
    pool_stage: &Stage,
    scan: &ScanPipelines,
    prof: &mut Profiler,
    grid: Grid,
    flagged: Flagged,
    fill: impl FnOnce(&mut wgpu::CommandEncoder, &mut Profiler, &wgpu::Buffer, u32),
) -> Result<(GpuLevel, wgpu::Buffer)> {
    let bricks = ctx.read_u32s(&flagged.total, 0, 1)?[0];
    let limit = ctx.max_binding();
    let mask_bytes = bricks as u64 * BRICK_WORDS as u64 * 4;
    if mask_bytes > limit {
        return Err(crate::error::Error::DoesNotFit {
            what: format!("the level's brick masks ({bricks} bricks)"),
            bytes: mask_bytes,
            limit,
            resolution: None,
            largest: None,
        });
    }
    let masks = ctx.storage("brick masks", mask_bytes);
    let slot_brick = ctx.storage("slot brick", bricks as u64 * 4);
    let offsets = ctx.storage("voxel offsets", bricks as u64 * 4);
    let bd = grid.brick_dims();
    let params = ctx.uniform(
        "pool params",
        &PoolParams {
            brick_dims: [bd[0], bd[1], bd[2], bricks],
        },
    );
    let bg = pool_stage.bind(
        ctx,
        &[
            &params,
            &flagged.flags,
            &flagged.index,
            &slot_brick,
            &masks,
            &offsets,
        ],
    );
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    pool_stage.dispatch(&mut enc, prof, "assign_slots", &bg, grid.brick_count());
    enc.clear_buffer(&masks, 0, None);
    fill(&mut enc, prof, &masks, bricks);
    pool_stage.dispatch(&mut enc, prof, "count_voxels", &bg, bricks as u64);
    let total = scan.scan(ctx, &mut enc, prof, "scan_voxels", &offsets, bricks as u64);
    ctx.queue.submit([enc.finish()]);
    let voxels = ctx.read_u32s(&total, 0, 1)?[0];
    let level = GpuLevel {
        grid,
        bricks,
        voxels,
        stride: 0,
        index: flagged.index,
        masks,
        slot_brick,
        offsets,
        payload: crate::gpu::paged::Paged::new(ctx, "payload (none yet)", 1, ctx.page_shift()),
    };
    Ok((level, flagged.flags))
}

/// Runs the ranks pass over `level` alone: per slot and mask word, the number of the word's
/// first voxel in the level's compact list, so a voxel's number is one lookup plus the rank of
/// its bit within its word (the payload's overlaps, the reduction's children and its voxel list;
/// a loop over the words before it cost each of them up to 16 loads). Made once per level: the
/// level's payload and reduction both take it.
pub fn word_ranks(
    ctx: &GpuContext,
    ranks_stage: &Stage,
    prof: &mut Profiler,
    level: &GpuLevel,
) -> wgpu::Buffer {
    let out = ctx.storage_written("word ranks", level.mask_bytes());
    let rp = ctx.uniform(
        "rank params",
        &RankParams {
            slots: level.bricks,
            ..Default::default()
        },
    );
    let bg = ranks_stage.bind(ctx, &[&rp, &level.masks, &level.offsets, &out]);
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    ranks_stage.dispatch(&mut enc, prof, "mask_ranks", &bg, level.bricks as u64);
    ctx.queue.submit([enc.finish()]);
    out
}
