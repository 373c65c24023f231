//! GPU voxelization (`shaders/pairs.wgsl` + `shaders/voxelize.wgsl`) into the level-0 brick pool.
//!
//! Scheme: triangle×brick pairs via a prefix sum. Each triangle owns the bricks of its integer voxel
//! range; one invocation per pair tests only the voxels of that brick near the triangle's plane.
//! Why: one triangle spanning the grid becomes thousands of small, equal jobs instead of one
//! invocation looping over millions of voxels, and the work per pair is a brick face (O(B²)), so
//! total time grows with surface area (n²), not volume. Brick slots come from a prefix sum over
//! the brick flags in brick order, so the pool is byte-identical run to run.

use crate::build::pipelines::Pipelines;
use crate::build::pool::{allocate, scan_flags, GpuLevel};
use crate::error::Result;
use crate::gpu::context::{GpuContext, Profiler};
use crate::texture::grid::GridMesh;
use crate::texture::pairs::pair_counts;

/// Uniform block of `pairs.wgsl` (`VoxelizeParams`); a test checks the layout against naga.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct VoxelizeParams {
    /// xyz: level-0 dims; w: triangle count.
    pub dims: [u32; 4],
    /// xyz: brick dims; w: triangle×brick pair count.
    pub brick_dims: [u32; 4],
    /// x: capacity of the overlap list fill_bricks records (0: none).
    pub hits: [u32; 4],
}

/// Pair totals beyond this are refused (u32 offsets, with headroom).
const MAX_PAIRS: u64 = 1 << 31;

/// The triangles on the GPU, as the pair walk reads them (bindings 0–3 of pairs.wgsl).
pub struct PairInputs {
    /// The pair walk's uniform block.
    pub params: wgpu::Buffer,
    /// Grid-space vertices.
    pub vertices: wgpu::Buffer,
    /// Triangle indices.
    pub indices: wgpu::Buffer,
    /// Exclusive prefix sum of the pairs per triangle.
    pub offsets: wgpu::Buffer,
    /// Triangle×brick pairs in all.
    pub pairs: u64,
}

/// The level-0 pool (payload not yet computed) and what the payload pass needs again.
pub struct Voxelized {
    /// The level-0 pool, its payload still to compute.
    pub level: GpuLevel,
    /// The triangles as the payload pass reads them again.
    pub inputs: PairInputs,
    /// Triangle×brick pairs in all.
    pub pairs: u64,
    /// Triangle×voxel overlaps per slot.
    pub slot_hits: wgpu::Buffer,
    /// The overlaps fill_bricks recorded, in the payload stage's hit format, and how many the
    /// list holds (more overlaps than that: none is recorded past it, and the payload walks the
    /// pairs again).
    pub hits: Option<(wgpu::Buffer, u64)>,
}

/// Overlaps per pair the recorded list is sized for: the bunny at 512³ has 6.6, thin foliage
/// 3.4; a mesh of large triangles that exceeds it falls back to the payload stage's own walk.
const HITS_PER_PAIR: u64 = 16;

/// Voxelizes `mesh` on the GPU into the level-0 brick pool, recording the triangle×voxel
/// overlaps for the payload stage.
pub fn voxelize(
    ctx: &GpuContext,
    pipes: &Pipelines,
    mesh: &GridMesh,
    prof: &mut Profiler,
) -> Result<Voxelized> {
    voxelize_as(ctx, pipes, mesh, prof, true)
}

/// The occupancy alone (what the fit counts): no overlap list.
pub fn occupancy(
    ctx: &GpuContext,
    pipes: &Pipelines,
    mesh: &GridMesh,
    prof: &mut Profiler,
) -> Result<Voxelized> {
    voxelize_as(ctx, pipes, mesh, prof, false)
}

fn voxelize_as(
    ctx: &GpuContext,
    pipes: &Pipelines,
    mesh: &GridMesh,
    prof: &mut Profiler,
    record: bool,
) -> Result<Voxelized> {
    let grid = mesh.grid;
    let nb = grid.brick_count();
    let limit = ctx.max_binding();
    if nb * 4 > limit {
        return Err(crate::error::Error::DoesNotFit {
            what: format!("the brick index of a {:?} grid", grid.dims),
            bytes: nb * 4,
            limit,
            resolution: None,
            largest: None,
        });
    }
    let pairs: u64 = pair_counts(mesh).iter().sum();
    if pairs >= MAX_PAIRS {
        return Err(crate::error::Error::GridTooLarge(format!(
            "the mesh needs {pairs} triangle×brick pairs on this grid, over the {MAX_PAIRS} supported"
        )));
    }
    let tris = mesh.triangles.len() as u64;
    ctx.check_binding("the vertex buffer", mesh.vertices.len() as u64 * 32)?;
    ctx.check_binding("the index buffer", tris * 12)?;

    ctx.scoped("voxelization", || {
        let st = &pipes.voxelize;
        let bd = grid.brick_dims();
        // Three words per overlap, within one binding.
        let capacity = if record {
            (pairs * HITS_PER_PAIR)
                .min((limit / 4 - 1) / 3)
                .min(u32::MAX as u64)
        } else {
            0
        };
        let params = VoxelizeParams {
            dims: [grid.dims[0], grid.dims[1], grid.dims[2], tris as u32],
            brick_dims: [bd[0], bd[1], bd[2], pairs as u32],
            hits: [capacity as u32, 0, 0, 0],
        };
        let inputs = PairInputs {
            params: ctx.uniform("voxelize params", &params),
            vertices: ctx.storage_init("vertices", bytemuck::cast_slice(&mesh.vertices)),
            indices: ctx.storage_init("indices", bytemuck::cast_slice(&mesh.triangles)),
            offsets: ctx.storage("pair offsets", tris * 4),
            pairs,
        };
        let flags = ctx.storage("brick flags", nb * 4);
        let no_index = ctx.storage("no index yet", 4);
        let no_pool = ctx.storage("no pool yet", 64);
        let no_hits = ctx.storage("no hits yet", 64);
        let pair_hits = ctx.storage_written("overlap list", 3 * capacity * 4);
        let hit_count = ctx.storage("overlap count", 4);
        let no_windows = ctx.storage("no windows yet", 64);
        let no_bounds = ctx.storage("no window bounds yet", 64);
        let bind = |index: &wgpu::Buffer, pool: &wgpu::Buffer, hits: &wgpu::Buffer| {
            let i = &inputs;
            let bufs = [
                &i.params,
                &i.vertices,
                &i.indices,
                &i.offsets,
                &flags,
                index,
                pool,
                hits,
                &pair_hits,
                &hit_count,
                &no_windows,
                &no_bounds,
                &no_windows,
            ];
            st.bind(ctx, &bufs)
        };
        let bg = bind(&no_index, &no_pool, &no_hits);
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        enc.clear_buffer(&flags, 0, None);
        enc.clear_buffer(&hit_count, 0, None);
        st.dispatch(&mut enc, prof, "count_pairs", &bg, tris);
        pipes
            .scan
            .scan(ctx, &mut enc, prof, "scan_pairs", &inputs.offsets, tris);
        st.dispatch(&mut enc, prof, "mark_bricks", &bg, pairs);
        let flagged = scan_flags(ctx, &pipes.scan, &mut enc, prof, &grid, flags.clone());
        ctx.queue.submit([enc.finish()]);
        let index = flagged.index.clone();
        let mut slot_hits = None;
        let fill = |enc: &mut wgpu::CommandEncoder,
                    prof: &mut Profiler,
                    masks: &wgpu::Buffer,
                    slots: u32| {
            let hits = ctx.storage("slot hits", slots as u64 * 4);
            enc.clear_buffer(&hits, 0, None);
            let bg = bind(&index, masks, &hits);
            st.dispatch(enc, prof, "fill_bricks", &bg, pairs);
            slot_hits = Some(hits);
        };
        let (level, _) = allocate(ctx, &pipes.pool, &pipes.scan, prof, grid, flagged, fill)?;
        let slot_hits = slot_hits.expect("allocate runs the fill");
        Ok(Voxelized {
            level,
            inputs,
            pairs,
            slot_hits,
            hits: record.then_some((pair_hits, capacity)),
        })
    })
}

/// The overlaps the voxelization recorded (`list`; `i` its inputs), regrouped by payload
/// window: window w (the slots below `slot_hi[w]` and from the previous window's) gets
/// `counts[w]` of them, from the sum of the counts before it. For a payload of several windows, so that each takes its own overlaps
/// instead of walking its pairs again.
pub fn scatter_by_window(
    ctx: &GpuContext,
    pipes: &Pipelines,
    i: &PairInputs,
    list: &wgpu::Buffer,
    slot_hi: &[u32],
    counts: &[u64],
    prof: &mut Profiler,
) -> wgpu::Buffer {
    let total: u64 = counts.iter().sum();
    let mut bounds = vec![total as u32, slot_hi.len() as u32];
    bounds.extend_from_slice(slot_hi);
    let starts: Vec<u32> = counts
        .iter()
        .scan(0u64, |a, &c| {
            let s = *a;
            *a += c;
            Some(s as u32)
        })
        .collect();
    let out = ctx.storage_written("overlaps by window", 3 * total * 4);
    let bounds = ctx.storage_init("window bounds", bytemuck::cast_slice(&bounds));
    let cursor = ctx.storage_init("window cursors", bytemuck::cast_slice(&starts));
    let none = ctx.storage("unused", 64);
    let bg = pipes.voxelize.bind(
        ctx,
        &[
            &i.params,
            &i.vertices,
            &i.indices,
            &i.offsets,
            &none,
            &none,
            &none,
            &none,
            list,
            &none,
            &out,
            &bounds,
            &cursor,
        ],
    );
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    pipes
        .voxelize
        .dispatch(&mut enc, prof, "scatter_hits", &bg, total);
    ctx.queue.submit([enc.finish()]);
    out
}
