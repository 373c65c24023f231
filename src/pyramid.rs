//! The hierarchical 3D texture: level 0 from the mesh (voxelize + payload), then levels reduced
//! 2×2×2 until one brick holds everything (DESIGN steps 3–6).

use crate::brick_pool::BrickPool;
use crate::gpu::{GpuContext, Profiler};
use crate::grid::{Grid, GridMesh};
use crate::pool::GpuLevel;
use crate::voxelize::Pipelines;
use anyhow::Result;
use std::time::Instant;

/// One level on the CPU: the brick pool plus its compact voxel payload (stride words per voxel,
/// in slot order, then bit order within the brick).
#[derive(Clone, Debug, PartialEq)]
pub struct Level {
    pub pool: BrickPool,
    pub stride: u32,
    pub payload: Vec<u32>,
}

impl Level {
    pub fn grid(&self) -> Grid {
        self.pool.grid
    }
    pub fn voxels(&self) -> usize {
        self.payload.len() / self.stride.max(1) as usize
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Pyramid {
    pub levels: Vec<Level>,
    /// Hidden voxels were culled (a camera inside the grid is then refused).
    pub culled: bool,
}

impl Pyramid {
    pub fn has_albedo(&self) -> bool {
        self.levels
            .first()
            .is_some_and(|l| l.stride > crate::cpu::format::PAYLOAD_WORDS)
    }
}

/// The pyramid resident on the GPU, with what building it cost.
pub struct GpuPyramid {
    pub levels: Vec<GpuLevel>,
    pub pairs: u64,
    /// GPU ms per pass, summed over levels.
    pub gpu_ms: Vec<(String, f64)>,
    /// Wall ms per stage: voxelize, payload, reduce.
    pub wall_ms: Vec<(String, f64)>,
}

/// Number of levels for a level-0 grid: until one brick holds everything.
pub fn level_count(grid: Grid) -> u32 {
    let mut k = 0;
    while grid.level(k).brick_count() > 1 {
        k += 1;
    }
    k + 1
}

/// Per-triangle RGBA8 albedo, or None when it is uniform (no albedo channel is then stored).
pub fn triangle_albedo(mesh: &GridMesh) -> Option<Vec<u32>> {
    let uniform = mesh.face_albedo.windows(2).all(|w| w[0] == w[1]);
    (!uniform).then(|| {
        mesh.face_albedo
            .iter()
            .map(|a| crate::cpu::format::pack_rgba8(a.map(f64::from)))
            .collect()
    })
}

pub fn build(ctx: &GpuContext, pipes: &Pipelines, mesh: &GridMesh) -> Result<GpuPyramid> {
    let mut prof = Profiler::new(ctx, 512);
    let mut wall = Vec::new();
    prof.scope = "L0/".into();
    let t = Instant::now();
    let mut vox = crate::voxelize::voxelize(ctx, pipes, mesh, &mut prof)?;
    ctx.wait()?;
    wall.push(("voxelize".to_string(), t.elapsed().as_secs_f64() * 1e3));
    let t = Instant::now();
    let albedo = triangle_albedo(mesh);
    crate::payload::compute(ctx, pipes, mesh, &mut vox, albedo.as_deref(), &mut prof)?;
    ctx.wait()?;
    wall.push(("payload".to_string(), t.elapsed().as_secs_f64() * 1e3));
    let t = Instant::now();
    let pairs = vox.pairs;
    let mut levels = vec![vox.level];
    for k in 1..level_count(mesh.grid) {
        prof.scope = format!("L{k}/");
        let next =
            crate::reduce::reduce(ctx, pipes, levels.last().unwrap(), k, mesh.grid, &mut prof)?;
        levels.push(next);
    }
    ctx.wait()?;
    wall.push(("reduce".to_string(), t.elapsed().as_secs_f64() * 1e3));
    let gpu_ms = prof.finish(ctx)?;
    Ok(GpuPyramid {
        levels,
        pairs,
        gpu_ms,
        wall_ms: wall,
    })
}

impl GpuLevel {
    pub fn download(&self, ctx: &GpuContext) -> Result<Level> {
        let index = ctx.read_u32s(&self.index, 0, self.grid.brick_count())?;
        let masks = ctx.read_u32s(
            &self.masks,
            0,
            self.bricks as u64 * crate::grid::BRICK_WORDS as u64,
        )?;
        let payload = ctx.read_u32s(&self.payload, 0, self.voxels as u64 * self.stride as u64)?;
        Ok(Level {
            pool: BrickPool {
                grid: self.grid,
                index,
                masks,
            },
            stride: self.stride,
            payload,
        })
    }
}

impl GpuPyramid {
    pub fn download(&self, ctx: &GpuContext) -> Result<Pyramid> {
        let levels = self
            .levels
            .iter()
            .map(|l| l.download(ctx))
            .collect::<Result<_>>()?;
        Ok(Pyramid {
            levels,
            culled: false,
        })
    }
}

impl Level {
    /// Slot → brick table and per-slot voxel offsets, as the GPU keeps them.
    pub fn tables(&self) -> (Vec<u32>, Vec<u32>) {
        let slots = self.pool.bricks();
        let mut slot_brick = vec![0u32; slots];
        for (b, &s) in self.pool.index.iter().enumerate() {
            if s != crate::brick_pool::EMPTY {
                slot_brick[s as usize] = b as u32;
            }
        }
        let mut offsets = Vec::with_capacity(slots);
        let mut run = 0u32;
        for s in 0..slots {
            offsets.push(run);
            let w = crate::grid::BRICK_WORDS as usize;
            run += self.pool.masks[s * w..(s + 1) * w]
                .iter()
                .map(|m| m.count_ones())
                .sum::<u32>();
        }
        (slot_brick, offsets)
    }

    pub fn upload(&self, ctx: &GpuContext) -> Result<GpuLevel> {
        let (slot_brick, offsets) = self.tables();
        for (what, words) in [
            ("brick index", self.pool.index.len()),
            ("payload", self.payload.len()),
        ] {
            ctx.check_binding(&format!("the {what}"), words as u64 * 4)?;
        }
        Ok(GpuLevel {
            grid: self.grid(),
            bricks: self.pool.bricks() as u32,
            voxels: self.voxels() as u32,
            stride: self.stride,
            index: ctx.storage_init("brick index", bytemuck::cast_slice(&self.pool.index)),
            masks: ctx.storage_init("brick masks", bytemuck::cast_slice(&self.pool.masks)),
            slot_brick: ctx.storage_init("slot brick", bytemuck::cast_slice(&slot_brick)),
            offsets: ctx.storage_init("voxel offsets", bytemuck::cast_slice(&offsets)),
            payload: ctx.storage_init("payload", bytemuck::cast_slice(&self.payload)),
        })
    }
}

impl Pyramid {
    pub fn upload(&self, ctx: &GpuContext) -> Result<GpuPyramid> {
        let levels = self
            .levels
            .iter()
            .map(|l| l.upload(ctx))
            .collect::<Result<_>>()?;
        Ok(GpuPyramid {
            levels,
            pairs: 0,
            gpu_ms: Vec::new(),
            wall_ms: Vec::new(),
        })
    }
}
