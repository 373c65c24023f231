//! What a pyramid will occupy on the device, counted exactly from its level-0 occupancy before
//! any payload work: a coarser voxel is occupied exactly where one of its eight children is, so
//! the brick and voxel counts of every level, and with them every array the build and the cone
//! march bind, follow from level 0's masks alone. The occupancy pass costs a small part of the
//! build, so a resolution that cannot run is refused (or, for `auto`, lowered) before the
//! payload, the reduction and the render are paid for.

use crate::error::{Error, Result};
use crate::gpu::context::GpuContext;
use crate::texture::brick_pool::{BrickPool, EMPTY};
use crate::texture::grid::{Grid, BRICK, BRICK_WORDS};
use std::collections::HashMap;

/// Number of levels for a level-0 grid: until one brick holds everything.
pub fn level_count(grid: Grid) -> u32 {
    let mut k = 0;
    while grid.level(k).brick_count() > 1 {
        k += 1;
    }
    k + 1
}

/// Bytes of the brick index over every level of a pyramid on level-0 grid `grid0` (dense at
/// brick resolution: it depends on the grid alone, not on what the grid holds).
pub fn index_bytes(grid0: Grid) -> u64 {
    (0..level_count(grid0))
        .map(|k| grid0.level(k).brick_count() * 4)
        .sum()
}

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
        let n = level_count(grid0);
        let mut levels = vec![count(grid0, &bricks)];
        for k in 1..n {
            let mut parent: HashMap<[u32; 3], [u32; BRICK_WORDS as usize]> = HashMap::new();
            for (at, m) in &bricks {
                // A child brick covers one octant of its parent brick (4³ parent voxels): its
                // bits are gathered there first, so the map is touched once per brick.
                const _: () = assert!((BRICK / 2).pow(3) <= 64, "an octant is one u64");
                let h = BRICK / 2;
                let mut octant = 0u64;
                for (wi, &word) in m.iter().enumerate() {
                    let mut word = word;
                    while word != 0 {
                        let bit = wi as u32 * 32 + word.trailing_zeros();
                        word &= word - 1;
                        let l = [bit % BRICK, (bit / BRICK) % BRICK, bit / (BRICK * BRICK)];
                        octant |= 1 << ((l[0] >> 1) + h * ((l[1] >> 1) + h * (l[2] >> 1)));
                    }
                }
                // A parent brick is allocated under every child slot, empty masks included
                // (a brick the voxelizer flagged may hold no voxel).
                let pm = parent
                    .entry(at.map(|c| c / 2))
                    .or_insert([0; BRICK_WORDS as usize]);
                let off = at.map(|c| (c % 2) * h);
                while octant != 0 {
                    let o = octant.trailing_zeros();
                    octant &= octant - 1;
                    let pl = [off[0] + o % h, off[1] + (o / h) % h, off[2] + o / (h * h)];
                    let pbit = pl[0] + BRICK * (pl[1] + BRICK * pl[2]);
                    pm[(pbit / 32) as usize] |= 1 << (pbit % 32);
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
        let index = index_bytes(self.levels[0].grid);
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

    /// The first array over its limit on `ctx`, if any: (what, bytes, limit). The payload may
    /// span pages (`GpuContext::paged_limit`); every other array is one binding.
    pub fn over(&self, ctx: &GpuContext) -> Option<(&'static str, u64, u64)> {
        self.arrays().into_iter().find_map(|(what, b)| {
            let limit = if what == "payload" {
                ctx.paged_limit()
            } else {
                ctx.max_binding()
            };
            (b > limit).then_some((what, b, limit))
        })
    }

    /// `Error::DoesNotFit` for the first array over its limit on `ctx`.
    pub fn check(&self, ctx: &GpuContext) -> Result<()> {
        match self.over(ctx) {
            None => Ok(()),
            Some((what, bytes, limit)) => Err(Error::DoesNotFit {
                what: if what == "payload" {
                    ctx.in_pages("the pyramid's payload")
                } else {
                    format!("the pyramid's {what} (in one storage binding)")
                },
                bytes,
                limit,
                resolution: None,
                largest: None,
            }),
        }
    }
}
