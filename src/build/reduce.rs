//! Level k+1 from level k on the GPU (`shaders/reduce.wgsl`): occupancy OR, union directional
//! density, OR-ed masks, coverage-weighted normals and albedo. Mirror: `src/cpu/reduce.rs`.

use crate::build::pipelines::Pipelines;
use crate::build::pool::{allocate, scan_flags, GpuLevel};
use crate::error::Result;
use crate::gpu::context::{GpuContext, Profiler};
use crate::gpu::paged::Paged;

/// Uniform block of `reduce.wgsl` (`ReduceParams`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ReduceParams {
    /// xyz: the child level's brick dims; w: its slots.
    pub child_bricks: [u32; 4],
    /// xyz: the parent level's brick dims.
    pub parent_bricks: [u32; 4],
    /// xyz: the child level's voxel dims; w: payload stride.
    pub child_dims: [u32; 4],
    /// x: 1 when albedo is carried; y: the parent level's voxels.
    pub flags: [u32; 4],
}

/// Reduces `child` (level k, whose word ranks are `child_ranks`: `pool::word_ranks`) into level
/// k+1 of the same origin; returns it with its own word ranks, for the next level.
pub fn reduce(
    ctx: &GpuContext,
    pipes: &Pipelines,
    child: &GpuLevel,
    child_ranks: &wgpu::Buffer,
    k1: u32,
    level0: crate::texture::grid::Grid,
    prof: &mut Profiler,
) -> Result<(GpuLevel, wgpu::Buffer)> {
    let pgrid = level0.level(k1);
    let has_albedo = child.stride > crate::texture::format::PAYLOAD_WORDS;
    // A parent level has no more voxels than its child, so the child's page count serves both.
    let pages = child.payload.pages.len() as u32;
    let shift = child.payload.shift;
    pipes.with_pages(ctx, pages, |_, stage| {
        ctx.scoped(&format!("reducing to level {k1}"), || {
            let cb = child.grid.brick_dims();
            let pb = pgrid.brick_dims();
            let mut params = ReduceParams {
                child_bricks: [cb[0], cb[1], cb[2], child.bricks],
                parent_bricks: [pb[0], pb[1], pb[2], 0],
                child_dims: [
                    child.grid.dims[0],
                    child.grid.dims[1],
                    child.grid.dims[2],
                    child.stride,
                ],
                flags: [has_albedo as u32, 0, 0, 0],
            };
            let nb = pgrid.brick_count();
            let flags = ctx.storage("parent flags", nb * 4);
            // Unused bindings get placeholders; read and read-write ones must be distinct buffers.
            let none_r = ctx.storage("none (read)", 64);
            let none_w = ctx.storage("none (write)", 64);
            let none_paged = Paged::new(ctx, "none (write)", 16, shift);
            let pbuf = ctx.uniform("reduce params", &params);
            let no_cells = ctx.storage("no cells yet", 64);
            let bind =
                |p: &wgpu::Buffer, l: [&wgpu::Buffer; 4], out: &Paged, cells: &wgpu::Buffer| {
                    stage.bind_paged(
                        ctx,
                        &[
                            p,
                            &child.index,
                            &child.masks,
                            &child.slot_brick,
                            child_ranks,
                            child.payload.page(0),
                            &flags,
                            l[0],
                            l[1],
                            l[2],
                            l[3],
                            out.page(0),
                            l[1],
                            cells,
                        ],
                        &[&child.payload.bound(stage.pages), &out.bound(stage.pages)],
                    )
                };
            let bg = bind(
                &pbuf,
                [&none_r, &none_w, &none_r, &none_r],
                &none_paged,
                &no_cells,
            );
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            enc.clear_buffer(&flags, 0, None);
            stage.dispatch(&mut enc, prof, "reduce_mark", &bg, child.bricks as u64);
            let flagged = scan_flags(ctx, &pipes.scan, &mut enc, prof, &pgrid, flags.clone());
            ctx.queue.submit([enc.finish()]);
            let pindex = flagged.index.clone();
            let (mut level, _) = allocate(
                ctx,
                &pipes.pool,
                &pipes.scan,
                prof,
                pgrid,
                flagged,
                |enc, prof, masks, _| {
                    let bg = bind(
                        &pbuf,
                        [&pindex, masks, &none_r, &none_r],
                        &none_paged,
                        &no_cells,
                    );
                    stage.dispatch(enc, prof, "reduce_occupancy", &bg, child.bricks as u64);
                },
            )?;
            level.stride = child.stride;
            level.payload = Paged::written(
                ctx,
                "payload",
                level.voxels as u64 * child.stride as u64,
                shift,
            );
            let ranks = crate::build::pool::word_ranks(ctx, &pipes.ranks, prof, &level);
            params.parent_bricks[3] = level.bricks;
            params.flags[1] = level.voxels;
            let pbuf = ctx.uniform("reduce params", &params);
            // Every voxel's (slot, bit): written before it is read.
            let cells = ctx.storage_written("parent cells", level.voxels as u64 * 4);
            let bg = bind(
                &pbuf,
                [&level.index, &level.masks, &level.slot_brick, &ranks],
                &level.payload,
                &cells,
            );
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            let words = level.bricks as u64 * crate::texture::grid::BRICK_WORDS as u64;
            stage.dispatch(&mut enc, prof, "reduce_cells", &bg, words);
            stage.dispatch(&mut enc, prof, "reduce_payload", &bg, level.voxels as u64);
            ctx.queue.submit([enc.finish()]);
            Ok((level, ranks))
        })
    })?
}
