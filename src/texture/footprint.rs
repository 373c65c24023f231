//! What a pyramid will occupy on the device, counted exactly from its level-0 occupancy before
//! any payload work: a coarser voxel is occupied exactly where one of its eight children is, so
//! the brick and voxel counts of every level, and with them every array the build and the cone
//! march bind, follow from level 0's masks alone. The occupancy pass costs a small part of the
//! build, so a resolution that cannot run is refused (or, for `auto`, lowered) before the
//! payload, the reduction and the render are paid for.

use crate::build::pipelines::Pipelines;
use crate::error::{Error, Result};
use crate::gpu::context::{GpuContext, Profiler};
use crate::texture::brick_pool::{BrickPool, EMPTY};
use crate::texture::grid::{Grid, GridMesh, BRICK, BRICK_WORDS};
use crate::texture::mesh::Mesh;
use std::collections::HashMap;

/// One level's counts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LevelCount {
    /// The level's grid.
    pub grid: Grid,
    /// Allocated bricks.
    pub bricks: u64,
    /// Occupied voxels (each stores one payload entry).
    pub voxels: u64,
}

/// Every level's counts and the payload stride: what the pyramid will hold.
#[derive(Clone, Debug, PartialEq)]
pub struct Footprint {
    /// Finest first, as many levels as the pyramid will have.
    pub levels: Vec<LevelCount>,
    /// Payload words per voxel.
    pub stride: u32,
}

impl Footprint {
    /// Counts every level of the pyramid whose level-0 pool is `pool`.
    pub fn of(pool: &BrickPool, stride: u32) -> Self {
        let grid0 = pool.grid;
        let w = BRICK_WORDS as usize;
        // Per level: allocated brick coordinates → mask (bit x + 8(y + 8z) is voxel (x, y, z)).
        let bd = grid0.brick_dims();
        let mut bricks: HashMap<[u32; 3], [u32; BRICK_WORDS as usize]> = HashMap::new();
        for (b, &slot) in pool.index.iter().enumerate() {
            if slot == EMPTY {
                continue;
            }
            let b = b as u32;
            let at = [b % bd[0], (b / bd[0]) % bd[1], b / (bd[0] * bd[1])];
            let s = slot as usize * w;
            let mut m = [0u32; BRICK_WORDS as usize];
            m.copy_from_slice(&pool.masks[s..s + w]);
            bricks.insert(at, m);
        }
        let count = |g: Grid, bricks: &HashMap<[u32; 3], [u32; BRICK_WORDS as usize]>| {
            let voxels = bricks
                .values()
                .map(|m| m.iter().map(|x| x.count_ones() as u64).sum::<u64>())
                .sum::<u64>();
            LevelCount {
                grid: g,
                bricks: bricks.len() as u64,
                voxels,
            }
        };
        let n = crate::texture::pyramid::level_count(grid0);
        let mut levels = vec![count(grid0, &bricks)];
        for k in 1..n {
            let mut parent: HashMap<[u32; 3], [u32; BRICK_WORDS as usize]> = HashMap::new();
            for (at, m) in &bricks {
                // A parent brick is allocated under every child slot, empty masks included
                // (a brick the voxelizer flagged may hold no voxel).
                parent
                    .entry(at.map(|c| c / 2))
                    .or_insert([0; BRICK_WORDS as usize]);
                for (wi, &word) in m.iter().enumerate() {
                    let mut word = word;
                    while word != 0 {
                        let bit = wi as u32 * 32 + word.trailing_zeros();
                        word &= word - 1;
                        let local = [bit % BRICK, (bit / BRICK) % BRICK, bit / (BRICK * BRICK)];
                        let v = [0, 1, 2].map(|a| (at[a] * BRICK + local[a]) >> 1);
                        let pb = v.map(|c| c / BRICK);
                        let pl = v.map(|c| c % BRICK);
                        let pbit = pl[0] + BRICK * (pl[1] + BRICK * pl[2]);
                        parent.entry(pb).or_insert([0; BRICK_WORDS as usize])
                            [(pbit / 32) as usize] |= 1 << (pbit % 32);
                    }
                }
            }
            bricks = parent;
            levels.push(count(grid0.level(k), &bricks));
        }
        Self { levels, stride }
    }

    /// Occupied voxels over all levels.
    pub fn voxels(&self) -> u64 {
        self.levels.iter().map(|l| l.voxels).sum()
    }

    /// The arrays the cone march binds, in bytes, as a scene of this one pyramid concatenates its
    /// levels (`ConeMarch::upload_built`); each is also at least what any build stage binds of it
    /// (one level's share), so these bound the build as well.
    pub fn arrays(&self) -> [(&'static str, u64); 5] {
        let index: u64 = self.levels.iter().map(|l| l.grid.brick_count() * 4).sum();
        let masks: u64 = self
            .levels
            .iter()
            .map(|l| l.bricks * BRICK_WORDS as u64 * 4)
            .sum();
        let payload = self.voxels() * self.stride as u64 * 4;
        [
            ("brick index", index),
            ("occupancy masks", masks),
            ("payload masks", masks),
            ("payload ranks", masks),
            ("payload", payload),
        ]
    }

    /// The first array over `limit` bytes, if any: (what, bytes).
    pub fn over(&self, limit: u64) -> Option<(&'static str, u64)> {
        self.arrays().into_iter().find(|&(_, b)| b > limit)
    }

    /// The typed error for a footprint over `limit` (None when it fits).
    pub fn check(&self, limit: u64) -> Result<()> {
        match self.over(limit) {
            None => Ok(()),
            Some((what, bytes)) => Err(Error::DoesNotFit {
                what: format!("the pyramid's {what}"),
                bytes,
                limit,
                resolution: None,
                largest: None,
            }),
        }
    }
}

/// Whether an error says the grid is too large for this device (so a smaller one may fit).
pub fn is_too_large(e: &Error) -> bool {
    matches!(e, Error::DoesNotFit { .. } | Error::GridTooLarge(_))
}

/// Counts the pyramid of `mesh` at resolution `n`: fit, voxelize, count (no payload work).
pub fn probe(ctx: &GpuContext, pipes: &Pipelines, mesh: &Mesh, n: u32) -> Result<Footprint> {
    let gm = GridMesh::fit(mesh, n)?;
    let stride =
        crate::texture::format::stride(crate::texture::pyramid::triangle_albedo(&gm).is_some());
    let mut prof = Profiler::new(ctx, 0);
    let vox = crate::build::voxelize::voxelize(ctx, pipes, &gm, &mut prof)?;
    let pool = vox.level.download_pool(ctx)?;
    Ok(Footprint::of(&pool, stride))
}

/// The largest resolution below `n` (which does not fit) whose pyramid fits `ctx`, found by
/// counting: a first guess from how the failing array grows (as n², surfaces), then bisection
/// between a resolution that fits and one that does not. `bytes` is what the failing array of
/// `n` needed. None when not even resolution 8 fits.
pub fn largest_fitting(
    ctx: &GpuContext,
    pipes: &Pipelines,
    mesh: &Mesh,
    n: u32,
    bytes: u64,
) -> Result<Option<u32>> {
    let limit = ctx.max_binding();
    let fits = |m: u32| -> Result<std::result::Result<(), u64>> {
        match probe(ctx, pipes, mesh, m) {
            Ok(f) => Ok(f.over(limit).map_or(Ok(()), |(_, b)| Err(b))),
            Err(Error::DoesNotFit { bytes, .. }) => Ok(Err(bytes)),
            Err(e) if is_too_large(&e) => Ok(Err(u64::MAX)),
            Err(e) => Err(e),
        }
    };
    let guess = |m: u32, b: u64| -> u32 {
        let g = (m as f64 * (limit as f64 / b as f64).sqrt() * 0.99).floor() as u32;
        g.clamp(1, m.saturating_sub(1).max(1))
    };
    // Down from n until something fits.
    let (mut hi, mut lo) = (n, guess(n, bytes));
    loop {
        if lo < 8 {
            return Ok(None);
        }
        match fits(lo)? {
            Ok(()) => break,
            Err(b) => {
                hi = lo;
                lo = if b == u64::MAX { lo / 2 } else { guess(lo, b) };
            }
        }
    }
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        match fits(mid)? {
            Ok(()) => lo = mid,
            Err(_) => hi = mid,
        }
    }
    Ok(Some(lo))
}

/// A pyramid built at a resolution that fits the device.
pub struct Fitted {
    /// The pyramid, resident on the GPU.
    pub pyramid: crate::texture::pyramid::GpuPyramid,
    /// The mesh in the grid it was built on.
    pub mesh: GridMesh,
    /// The resolution it was built at.
    pub resolution: u32,
    /// When `n` did not fit and a lower resolution was taken: why ("{n} would suit, but …").
    pub lowered: Option<String>,
}

/// Builds the pyramid of `mesh` at resolution `n` where it fits the device. Where it does not
/// (counted before any payload work), `lower` takes the largest resolution below `n` that fits
/// (what `auto` does) and otherwise fails with `Error::DoesNotFit` naming that resolution.
pub fn build_fitting(
    ctx: &GpuContext,
    pipes: &Pipelines,
    mesh: &Mesh,
    n: u32,
    lower: bool,
) -> Result<Fitted> {
    let gm = GridMesh::fit(mesh, n)?;
    let (what, bytes, limit) = match crate::texture::pyramid::build(ctx, pipes, &gm) {
        Ok(pyramid) => {
            return Ok(Fitted {
                pyramid,
                mesh: gm,
                resolution: n,
                lowered: None,
            })
        }
        Err(Error::DoesNotFit {
            what, bytes, limit, ..
        }) => (what, bytes, limit),
        Err(e) => return Err(e),
    };
    let largest = largest_fitting(ctx, pipes, mesh, n, bytes)?;
    match (lower, largest) {
        (true, Some(m)) => {
            let gm = GridMesh::fit(mesh, m)?;
            let pyramid = crate::texture::pyramid::build(ctx, pipes, &gm)?;
            Ok(Fitted {
                pyramid,
                mesh: gm,
                resolution: m,
                lowered: Some(format!(
                    "{n} would suit, but there {what} would need {} in one storage \
                     binding, over this device's {}; {m} is the largest resolution that fits",
                    crate::error::size(bytes, true),
                    crate::error::size(limit, false)
                )),
            })
        }
        _ => Err(Error::DoesNotFit {
            what,
            bytes,
            limit,
            resolution: Some(n),
            largest: Some(largest),
        }),
    }
}
