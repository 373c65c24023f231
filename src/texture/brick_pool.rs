//! The sparse brick pool of level 0: a dense index at brick resolution (u32 slot or EMPTY) and one
//! 512-bit occupancy mask per allocated brick, slots in brick order.

use crate::texture::grid::{Grid, BRICK, BRICK_WORDS};

/// The index value of a brick that holds no surface.
pub const EMPTY: u32 = u32::MAX;

#[derive(Clone, Debug, PartialEq)]
/// A level's sparse brick pool on the CPU.
pub struct BrickPool {
    /// The level's grid.
    pub grid: Grid,
    /// Slot per brick (x fastest), EMPTY where the brick holds no surface.
    pub index: Vec<u32>,
    /// BRICK_WORDS words per slot; bit x + 8(y + 8z) of a brick is its voxel (x, y, z).
    pub masks: Vec<u32>,
}

impl BrickPool {
    /// Builds the pool from sorted, deduplicated linear voxel indices (x fastest).
    pub fn from_voxels(grid: Grid, voxels: &[u64]) -> Self {
        let [dx, dy, _] = grid.dims.map(|d| d as u64);
        let bd = grid.brick_dims().map(|d| d as u64);
        let mut per_brick: Vec<(u64, u32)> = voxels
            .iter()
            .map(|&v| {
                let (x, y, z) = (v % dx, (v / dx) % dy, v / (dx * dy));
                let b = x / BRICK as u64 + bd[0] * (y / BRICK as u64 + bd[1] * (z / BRICK as u64));
                let bit = (x % 8) + 8 * ((y % 8) + 8 * (z % 8));
                (b, bit as u32)
            })
            .collect();
        per_brick.sort_unstable();
        let mut index = vec![EMPTY; grid.brick_count() as usize];
        let mut masks = Vec::new();
        let mut last = u64::MAX;
        for (b, bit) in per_brick {
            if b != last {
                index[b as usize] = (masks.len() / BRICK_WORDS as usize) as u32;
                masks.extend(std::iter::repeat_n(0, BRICK_WORDS as usize));
                last = b;
            }
            let base = masks.len() - BRICK_WORDS as usize;
            masks[base + (bit >> 5) as usize] |= 1 << (bit & 31);
        }
        Self { grid, index, masks }
    }

    /// Allocated bricks.
    pub fn bricks(&self) -> usize {
        self.masks.len() / BRICK_WORDS as usize
    }

    /// Occupied voxels.
    pub fn voxel_count(&self) -> u64 {
        self.masks.iter().map(|w| w.count_ones() as u64).sum()
    }

    /// Occupied voxels as sorted linear indices (x fastest).
    pub fn voxels(&self) -> Vec<u64> {
        let [dx, dy, _] = self.grid.dims.map(|d| d as u64);
        let bd = self.grid.brick_dims().map(|d| d as u64);
        let mut out = Vec::with_capacity(self.voxel_count() as usize);
        for (b, &slot) in self.index.iter().enumerate() {
            if slot == EMPTY {
                continue;
            }
            let b = b as u64;
            let (bx, by, bz) = (b % bd[0], (b / bd[0]) % bd[1], b / (bd[0] * bd[1]));
            let words = &self.masks[slot as usize * BRICK_WORDS as usize..][..BRICK_WORDS as usize];
            for (w, &word) in words.iter().enumerate() {
                let mut m = word;
                while m != 0 {
                    let bit = (w as u64) * 32 + m.trailing_zeros() as u64;
                    m &= m - 1;
                    let (x, y, z) = (bx * 8 + bit % 8, by * 8 + (bit / 8) % 8, bz * 8 + bit / 64);
                    out.push(x + dx * (y + dy * z));
                }
            }
        }
        out.sort_unstable();
        out
    }
}

/// Voxels of the pool in payload order (slot, then bit), as grid coordinates.
pub fn payload_order(pool: &BrickPool) -> Vec<[i64; 3]> {
    let bd = pool.grid.brick_dims();
    let mut slots: Vec<(u32, u32)> = pool
        .index
        .iter()
        .enumerate()
        .filter(|(_, &s)| s != crate::texture::brick_pool::EMPTY)
        .map(|(b, &s)| (s, b as u32))
        .collect();
    slots.sort_unstable();
    let mut out = Vec::new();
    for (s, b) in slots {
        let (bx, by, bz) = (b % bd[0], (b / bd[0]) % bd[1], b / (bd[0] * bd[1]));
        for w in 0..crate::texture::grid::BRICK_WORDS {
            let mut m = pool.masks[(s * crate::texture::grid::BRICK_WORDS + w) as usize];
            while m != 0 {
                let bit = w * 32 + m.trailing_zeros();
                m &= m - 1;
                out.push([
                    (bx * BRICK + bit % 8) as i64,
                    (by * BRICK + (bit / 8) % 8) as i64,
                    (bz * BRICK + bit / 64) as i64,
                ]);
            }
        }
    }
    out
}
