//! Level-0 voxel payload on the GPU (`shaders/payload.wgsl`): directional union density,
//! coverage masks, per-axis visible normals and (when the scene needs it) albedo, from the
//! triangle pieces clipped to each voxel. Mirror: `src/cpu/payload.rs`.

use crate::build::pipelines::Pipelines;
use crate::build::voxelize::Voxelized;
use crate::error::Result;
use crate::gpu::context::{GpuContext, Profiler};
use crate::gpu::paged::Paged;
use crate::texture::format::{COVERAGE_WORDS, SUM_MOMENTS, SUM_WORDS};
use crate::texture::grid::GridMesh;

/// Uniform block of `payload.wgsl` (`PayloadParams`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct PayloadParams {
    /// First slot of this dispatch's batch.
    pub slot_lo: u32,
    /// One past the batch's last slot.
    pub slot_hi: u32,
    /// First voxel of the batch.
    pub voxel_lo: u32,
    /// Voxels in the batch.
    pub voxel_count: u32,
    /// Payload words per voxel.
    pub stride: u32,
    /// 1 when the payload carries albedo.
    pub has_albedo: u32,
    /// Capacity of the triangle×voxel hit list.
    pub hit_capacity: u32,
    /// Pairs of this window in the pair list (from `list_lo`); 0: walk every pair.
    pub listed: u32,
    /// This window's first entry in the pair list.
    pub list_lo: u32,
    /// This window's first hit in the hit list.
    pub hit_lo: u32,
    /// 1 when the hit list holds each hit's voxel (the walk writes it); 0: the raster fills it in.
    pub ranked: u32,
    /// Sum-scratch words per voxel: the 9 moments, then area and albedo·area where albedo is
    /// carried (`SUM_WORDS`).
    pub sum_stride: u32,
}

/// Computes the level-0 payload into `vox.level.payload`. `albedo`: per-triangle RGBA8, or None
/// when the scene's albedo is uniform (the pyramid then carries no albedo channel). `ranks`:
/// level 0's word ranks (`pool::word_ranks`).
pub fn compute(
    ctx: &GpuContext,
    pipes: &Pipelines,
    mesh: &GridMesh,
    vox: &mut Voxelized,
    ranks: &wgpu::Buffer,
    albedo: Option<&[u32]>,
    prof: &mut Profiler,
) -> Result<()> {
    let has_albedo = albedo.is_some();
    let stride = crate::texture::format::stride(has_albedo);
    let level = &mut vox.level;
    level.stride = stride;
    let voxels = level.voxels as u64;
    let bytes = voxels * stride as u64 * 4;
    // `pyramid::build` counted the footprint of every level before this; a caller building level
    // 0 alone still gets the typed error.
    if bytes > ctx.paged_limit() {
        return Err(crate::error::Error::DoesNotFit {
            what: "the level-0 payload".to_string(),
            bytes,
            limit: ctx.paged_limit(),
            resolution: None,
            largest: None,
        });
    }
    let pages = ctx.pages_for(voxels * stride as u64);
    pipes.with_pages(ctx, pages, |stage, _| {
    ctx.scoped("voxel payload", || -> anyhow::Result<()> {
        let payload = Paged::written(ctx, "payload", voxels * stride as u64, ctx.page_shift());
        let tri_albedo = ctx.storage_init(
            "triangle albedo",
            bytemuck::cast_slice(albedo.unwrap_or(&[])),
        );
        // Windows of slots whose scratch and hit list fit one binding each.
        let vbudget = (ctx.max_binding() / (COVERAGE_WORDS * 4)).clamp(BRICK_VOXELS, 1 << 20);
        let hbudget = (ctx.max_binding() / 12 - 1).min(1 << 23);
        let offsets = ctx.read_u32s(&level.offsets, 0, level.bricks as u64)?;
        let slot_hits = ctx.read_u32s(&vox.slot_hits, 0, level.bricks as u64)?;
        let mut windows = Vec::new();
        let mut s0 = 0usize;
        while s0 < offsets.len() {
            let v0 = offsets[s0] as u64;
            let mut h = slot_hits[s0] as u64;
            let mut s1 = s0 + 1;
            while s1 < offsets.len()
                && offsets[s1] as u64 - v0 <= vbudget - BRICK_VOXELS
                && h + slot_hits[s1] as u64 <= hbudget
            {
                h += slot_hits[s1] as u64;
                s1 += 1;
            }
            if h > hbudget {
                anyhow::bail!("one brick has {h} triangle×voxel overlaps, over the {hbudget} one pass can hold");
            }
            let v1 = offsets.get(s1).map_or(voxels, |&o| o as u64);
            windows.push((s0 as u32, s1 as u32, v0, v1 - v0, h));
            s0 = s1;
        }
        let max_v = windows.iter().map(|w| w.3).max().unwrap_or(1).max(1);
        let max_h = windows.iter().map(|w| w.4).max().unwrap_or(1).max(1);
        // Zeroed per window by payload_clear.
        let coverage = ctx.storage_written("coverage scratch", max_v * COVERAGE_WORDS * 4);
        let sum_stride = if has_albedo { SUM_WORDS } else { SUM_MOMENTS };
        let sums = ctx.storage_written("sum scratch", max_v * sum_stride * 4);
        // Overlaps the voxelization recorded in full need no walk: one window takes the list as
        // it is, several take it regrouped by window (each its own range of it).
        let counts: Vec<u64> = windows.iter().map(|w| w.4).collect();
        let total_hits: u64 = counts.iter().sum();
        let recorded = vox.hits.take().filter(|(_, cap)| total_hits <= *cap);
        let walk = recorded.is_none();
        let hits = match recorded {
            Some((list, _)) if windows.len() > 1 => {
                let slot_hi: Vec<u32> = windows.iter().map(|w| w.1).collect();
                crate::build::voxelize::scatter_by_window(
                    ctx, pipes, &vox.inputs, &list, &slot_hi, &counts, prof,
                )
            }
            Some((list, _)) => list,
            None => ctx.storage_written("hit list", 3 * max_h * 4),
        };
        let mut hit_lo = 0u64;
        // Two slab words per voxel, then the hit count.
        let slab_bounds = ctx.storage("slab scratch", (max_v * 2 + 1) * 4);
        let i = &vox.inputs;
        // With more than one window, each walks only the pairs of its own bricks.
        let lists = if walk && windows.len() > 1 && i.pairs * 4 <= ctx.max_binding() {
            let index = ctx.read_u32s(&level.index, 0, level.grid.brick_count())?;
            Some(window_pairs(mesh, &index, &windows, i.pairs))
        } else {
            None
        };
        let list_buf = match &lists {
            Some((list, _)) => ctx.storage_init("window pairs", bytemuck::cast_slice(list)),
            None => ctx.storage("no window pairs", 4),
        };
        for (w, (slot_lo, slot_hi, voxel_lo, count, nhits)) in windows.into_iter().enumerate() {
            let (list_lo, listed) = lists.as_ref().map_or((0, 0), |l| l.1[w]);
            let wp = PayloadParams {
                slot_lo,
                slot_hi,
                voxel_lo: voxel_lo as u32,
                voxel_count: count as u32,
                stride,
                has_albedo: has_albedo as u32,
                hit_capacity: nhits as u32,
                listed,
                list_lo,
                hit_lo: if walk { 0 } else { hit_lo as u32 },
                ranked: walk as u32,
                sum_stride: sum_stride as u32,
            };
            hit_lo += nhits;
            let wbuf = ctx.uniform("payload window", &wp);
            let bg = stage.bind_paged(
                ctx,
                &[
                    &i.params, &i.vertices, &i.indices, &i.offsets, &level.index, &level.masks,
                    ranks, &coverage, &sums, &tri_albedo, payload.page(0), &wbuf, &hits,
                    &level.slot_brick, &list_buf, &coverage, &sums, &slab_bounds,
                ],
                &[&payload.bound(stage.pages)],
            );
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            stage.dispatch(&mut enc, prof, "payload_clear", &bg, count);
            enc.clear_buffer(&slab_bounds, 0, None);
            if walk {
                let walked = if lists.is_some() { listed as u64 } else { i.pairs };
                stage.dispatch(&mut enc, prof, "payload_pairs", &bg, walked);
            }
            stage.dispatch(&mut enc, prof, "payload_raster", &bg, nhits);
            stage.dispatch(&mut enc, prof, "payload_finalize", &bg, count);
            stage.dispatch(&mut enc, prof, "payload_slab", &bg, nhits);
            stage.dispatch(&mut enc, prof, "payload_slab_pack", &bg, count);
            ctx.queue.submit([enc.finish()]);
        }
        level.payload = payload;
        Ok(())
    })
    })??;
    Ok(())
}

const BRICK_VOXELS: u64 = crate::texture::grid::BRICK_VOXELS as u64;

/// The pairs of each window (slot ranges `windows`), in the walk's numbering and order, all
/// windows' lists concatenated, with each window's (start, count). A pair belongs to the window
/// of its brick's slot; a pair whose brick holds no slot belongs to none. Walking every pair in
/// every window made the payload pass grow with windows × pairs.
fn window_pairs(
    mesh: &GridMesh,
    index: &[u32],
    windows: &[(u32, u32, u64, u64, u64)],
    pairs: u64,
) -> (Vec<u32>, Vec<(u32, u32)>) {
    use crate::texture::pairs::{triangle_voxel_range, verts};
    let slots = windows.last().map_or(0, |w| w.1) as usize;
    let mut window_of = vec![0u32; slots];
    for (w, win) in windows.iter().enumerate() {
        window_of[win.0 as usize..win.1 as usize].fill(w as u32);
    }
    let mut lists: Vec<Vec<u32>> = vec![Vec::new(); windows.len()];
    let (dims, bd) = (mesh.grid.dims, mesh.grid.brick_dims());
    let b = crate::texture::grid::BRICK as i64;
    let mut p = 0u64;
    for t in 0..mesh.triangles.len() {
        let v = verts(mesh, t);
        let Some((lo, hi)) = triangle_voxel_range(v, dims) else {
            continue;
        };
        let (blo, bhi) = (lo.map(|c| c / b), hi.map(|c| c / b));
        for z in blo[2]..=bhi[2] {
            for y in blo[1]..=bhi[1] {
                for x in blo[0]..=bhi[0] {
                    let brick =
                        x as usize + bd[0] as usize * (y as usize + bd[1] as usize * z as usize);
                    let slot = index[brick];
                    if slot != crate::texture::brick_pool::EMPTY {
                        lists[window_of[slot as usize] as usize].push(p as u32);
                    }
                    p += 1;
                }
            }
        }
    }
    debug_assert_eq!(p, pairs);
    let mut out = Vec::with_capacity(lists.iter().map(Vec::len).sum());
    let mut spans = Vec::with_capacity(lists.len());
    for l in lists {
        spans.push((out.len() as u32, l.len() as u32));
        out.extend(l);
    }
    (out, spans)
}
