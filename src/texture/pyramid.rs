//! The hierarchical 3D texture: level 0 from the mesh (voxelize + payload), then levels reduced
//! 2×2×2 until one brick holds everything (DESIGN steps 3–6).

use crate::build::pipelines::Pipelines;
use crate::build::pool::GpuLevel;
use crate::error::Result;
use crate::gpu::context::{GpuContext, Profiler};
use crate::texture::brick_pool::BrickPool;
use crate::texture::footprint::Footprint;
use crate::texture::grid::{Grid, GridMesh, BRICK};
use std::time::Instant;

/// One level on the CPU: the brick pool plus its compact voxel payload (stride words per voxel,
/// in slot order, then bit order within the brick).
#[derive(Clone, Debug, PartialEq)]
pub struct Level {
    /// Occupancy: what empty-space skipping sees (culling leaves it as built).
    pub pool: BrickPool,
    /// Payload words per voxel.
    pub stride: u32,
    /// The stored voxels' payload, slot then bit order.
    pub payload: Vec<u32>,
    /// After culling: per slot, the voxels that kept their payload (a subset of the occupancy);
    /// None when nothing was culled (the occupancy then says which voxels have payload).
    pub kept: Option<Vec<u32>>,
}

impl Level {
    /// A level with every occupied voxel's payload.
    pub fn new(pool: BrickPool, stride: u32, payload: Vec<u32>) -> Self {
        Self {
            pool,
            stride,
            payload,
            kept: None,
        }
    }
    /// The level's grid.
    pub fn grid(&self) -> Grid {
        self.pool.grid
    }
    /// Stored voxels.
    pub fn voxels(&self) -> usize {
        self.payload.len() / self.stride.max(1) as usize
    }
    /// The masks whose set bits have payload, per slot.
    pub fn payload_masks(&self) -> &[u32] {
        self.kept.as_deref().unwrap_or(&self.pool.masks)
    }
    /// Grid coordinates of the payload entries, in payload order.
    pub fn payload_coords(&self) -> Vec<[i64; 3]> {
        match &self.kept {
            None => crate::texture::brick_pool::payload_order(&self.pool),
            Some(k) => crate::texture::brick_pool::payload_order(&BrickPool {
                grid: self.pool.grid,
                index: self.pool.index.clone(),
                masks: k.clone(),
            }),
        }
    }
    /// Whether empty-space skipping must treat voxel `x` as non-empty.
    pub fn occupied(&self, x: [i64; 3]) -> bool {
        self.locate(x, &self.pool.masks).is_some()
    }
    /// (slot, bit) of voxel `x` if `masks` has it set.
    pub fn locate(&self, x: [i64; 3], masks: &[u32]) -> Option<(usize, usize)> {
        let g = self.grid();
        if (0..3).any(|a| x[a] < 0 || x[a] >= g.dims[a] as i64) {
            return None;
        }
        let bd = g.brick_dims();
        let b = BRICK as i64;
        let bi = (x[0] / b) as usize
            + bd[0] as usize * ((x[1] / b) as usize + bd[1] as usize * (x[2] / b) as usize);
        let slot = self.pool.index[bi];
        if slot == crate::texture::brick_pool::EMPTY {
            return None;
        }
        let bit = ((x[0] % b) + b * ((x[1] % b) + b * (x[2] % b))) as usize;
        let w = masks[slot as usize * crate::texture::grid::BRICK_WORDS as usize + bit / 32];
        (w & (1 << (bit % 32)) != 0).then_some((slot as usize, bit))
    }
}

#[derive(Clone, Debug, PartialEq)]
/// The hierarchical 3D texture on the CPU: levels 0..K.
pub struct Pyramid {
    /// Finest first.
    pub levels: Vec<Level>,
    /// The scene's albedo where the payload carries none (it was uniform).
    pub albedo: [f32; 3],
    /// Hidden voxels were culled (a camera inside the grid is then refused).
    pub culled: bool,
}

impl Pyramid {
    /// Whether the payload carries albedo.
    pub fn has_albedo(&self) -> bool {
        self.levels
            .first()
            .is_some_and(|l| l.stride > crate::texture::format::PAYLOAD_WORDS)
    }
}

/// The pyramid resident on the GPU, with what building it cost.
pub struct GpuPyramid {
    /// Finest first.
    pub levels: Vec<GpuLevel>,
    /// The scene's albedo where the payload carries none.
    pub albedo: [f32; 3],
    /// Triangle×brick pairs the voxelizer walked.
    pub pairs: u64,
    /// GPU ms per pass, summed over levels.
    pub gpu_ms: Vec<(String, f64)>,
    /// Wall ms per stage: voxelize, payload, reduce.
    pub wall_ms: Vec<(String, f64)>,
}

pub use crate::texture::footprint::level_count;

/// Per-triangle RGBA8 albedo, or None when it is uniform (no albedo channel is then stored).
pub fn triangle_albedo(mesh: &GridMesh) -> Option<Vec<u32>> {
    let uniform = mesh.face_albedo.windows(2).all(|w| w[0] == w[1]);
    (!uniform).then(|| {
        mesh.face_albedo
            .iter()
            .map(|a| crate::texture::format::pack_rgba8(a.map(f64::from)))
            .collect()
    })
}

/// Builds the pyramid of `mesh` on the GPU: voxelize, payload, every level; it stays there.
pub fn build(ctx: &GpuContext, pipes: &Pipelines, mesh: &GridMesh) -> Result<GpuPyramid> {
    let mut prof = Profiler::new(ctx, 512);
    let mut wall = Vec::new();
    prof.scope = "L0/".into();
    let t = Instant::now();
    let mut vox = crate::build::voxelize::voxelize(ctx, pipes, mesh, &mut prof)?;
    let albedo = triangle_albedo(mesh);
    let stride = crate::texture::format::stride(albedo.is_some());
    Footprint::of(&vox.level.download_pool(ctx)?, stride).check(ctx)?;
    wall.push(("voxelize".to_string(), t.elapsed().as_secs_f64() * 1e3));
    let t = Instant::now();
    let mut ranks = crate::build::pool::word_ranks(ctx, &pipes.ranks, &mut prof, &vox.level);
    crate::build::payload::compute(
        ctx,
        pipes,
        mesh,
        &mut vox,
        &ranks,
        albedo.as_deref(),
        &mut prof,
    )?;
    ctx.wait()?;
    wall.push(("payload".to_string(), t.elapsed().as_secs_f64() * 1e3));
    let t = Instant::now();
    let pairs = vox.pairs;
    let mut levels = vec![vox.level];
    for k in 1..level_count(mesh.grid) {
        prof.scope = format!("L{k}/");
        let (next, next_ranks) = crate::build::reduce::reduce(
            ctx,
            pipes,
            levels.last().unwrap(),
            &ranks,
            k,
            mesh.grid,
            &mut prof,
        )?;
        levels.push(next);
        ranks = next_ranks;
    }
    ctx.wait()?;
    wall.push(("reduce".to_string(), t.elapsed().as_secs_f64() * 1e3));
    let gpu_ms = prof.finish(ctx)?;
    let albedo = mesh
        .face_albedo
        .first()
        .copied()
        .unwrap_or(crate::texture::mesh::DEFAULT_ALBEDO);
    Ok(GpuPyramid {
        levels,
        albedo,
        pairs,
        gpu_ms,
        wall_ms: wall,
    })
}

impl GpuLevel {
    /// The level's occupancy (index and masks) read back to the CPU.
    pub fn download_pool(&self, ctx: &GpuContext) -> Result<BrickPool> {
        let index = ctx.read_u32s(&self.index, 0, self.grid.brick_count())?;
        let masks = ctx.read_u32s(
            &self.masks,
            0,
            self.bricks as u64 * crate::texture::grid::BRICK_WORDS as u64,
        )?;
        Ok(BrickPool {
            grid: self.grid,
            index,
            masks,
        })
    }

    /// The level read back to the CPU.
    pub fn download(&self, ctx: &GpuContext) -> Result<Level> {
        let payload = self
            .payload
            .read(ctx, 0, self.voxels as u64 * self.stride as u64)?;
        Ok(Level::new(self.download_pool(ctx)?, self.stride, payload))
    }
}

impl GpuPyramid {
    /// The pyramid read back to the CPU.
    pub fn download(&self, ctx: &GpuContext) -> Result<Pyramid> {
        let levels = self
            .levels
            .iter()
            .map(|l| l.download(ctx))
            .collect::<Result<_>>()?;
        Ok(Pyramid {
            levels,
            albedo: self.albedo,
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
            if s != crate::texture::brick_pool::EMPTY {
                slot_brick[s as usize] = b as u32;
            }
        }
        let mut offsets = Vec::with_capacity(slots);
        let mut run = 0u32;
        for s in 0..slots {
            offsets.push(run);
            let w = crate::texture::grid::BRICK_WORDS as usize;
            run += self.payload_masks()[s * w..(s + 1) * w]
                .iter()
                .map(|m| m.count_ones())
                .sum::<u32>();
        }
        (slot_brick, offsets)
    }

    /// The level on the GPU.
    pub fn upload(&self, ctx: &GpuContext) -> Result<GpuLevel> {
        let (slot_brick, offsets) = self.tables();
        ctx.check_binding("the brick index", self.pool.index.len() as u64 * 4)?;
        ctx.check_paged("the payload", self.payload.len() as u64 * 4)?;
        Ok(GpuLevel {
            grid: self.grid(),
            bricks: self.pool.bricks() as u32,
            voxels: self.voxels() as u32,
            stride: self.stride,
            index: ctx.storage_init("brick index", bytemuck::cast_slice(&self.pool.index)),
            masks: ctx.storage_init("brick masks", bytemuck::cast_slice(&self.pool.masks)),
            slot_brick: ctx.storage_init("slot brick", bytemuck::cast_slice(&slot_brick)),
            offsets: ctx.storage_init("voxel offsets", bytemuck::cast_slice(&offsets)),
            payload: crate::gpu::paged::Paged::init(
                ctx,
                "payload",
                &self.payload,
                ctx.page_shift(),
            ),
        })
    }
}

impl Pyramid {
    /// The pyramid on the GPU.
    pub fn upload(&self, ctx: &GpuContext) -> Result<GpuPyramid> {
        let levels = self
            .levels
            .iter()
            .map(|l| l.upload(ctx))
            .collect::<Result<_>>()?;
        Ok(GpuPyramid {
            levels,
            albedo: self.albedo,
            pairs: 0,
            gpu_ms: Vec::new(),
            wall_ms: Vec::new(),
        })
    }
}

/// Random access to a level's payload: the per-slot offsets computed once.
pub struct LevelIndex<'a> {
    /// The level.
    pub level: &'a Level,
    offsets: Vec<u32>,
}

impl<'a> LevelIndex<'a> {
    /// The offsets of `level`'s slots.
    pub fn new(level: &'a Level) -> Self {
        Self {
            level,
            offsets: level.tables().1,
        }
    }

    /// The decoded payload of voxel `x`, if it has one.
    pub fn voxel(&self, x: [i64; 3]) -> Option<crate::texture::format::Voxel> {
        let l = self.level;
        let masks = l.payload_masks();
        let (slot, bit) = l.locate(x, masks)?;
        let w = crate::texture::grid::BRICK_WORDS as usize;
        let m = &masks[slot * w..(slot + 1) * w];
        let below: u32 = m[..bit / 32].iter().map(|x| x.count_ones()).sum::<u32>()
            + (m[bit / 32] & ((1u32 << (bit % 32)) - 1)).count_ones();
        let s = l.stride as usize;
        let i = (self.offsets[slot] + below) as usize * s;
        Some(crate::texture::format::decode(&l.payload[i..i + s]))
    }
}
