//! Hidden-voxel culling (Shinya §3.1: "voxels completely occluded from all directions"), per
//! level, after reduction: a voxel keeps its payload only if some 6-connected path from outside
//! the grid reaches it with non-zero transmittance under the renderer's compositing.
//!
//! The flood reaches voxels from outside the grid face to face. A voxel holding one sheet of
//! surface is composited along the sheet's normal axis where a ray crosses the sheet: light does
//! not go on into an opaque one (ρ = 1 along that axis: T = 0 under both compositing models).
//! Beside the sheet nothing is met, except by a beam that has met a slab before and leaves by a
//! face of an axis the sheet closes; the flood lets light leave a sheet by the faces of its
//! non-opaque axes only: a beam that has met no slab has crossed no surface, so it is outside
//! every closed one and what it reaches past an opaque face is reached from outside anyway. A
//! thicker voxel stops nothing for sure (the march meets its projection along the ray's
//! dominant axis in one voxel per layer, which may be another): light leaves it by any face.
//! This keeps every voxel the renderer could reach, and possibly more. Since a ray may switch to
//! a coarser level mid-flight, every level-k voxel above a voxel reached at level k − 1 is seeded
//! as reached from anywhere. A reached voxel's 26 neighbours keep their payload too (the beam
//! reads its neighbours' masks where it overlaps them). Culled voxels keep their occupancy
//! (empty-space skipping still sees them) and drop their payload, so images from outside the
//! grid do not change.

use crate::error::Result;
use crate::texture::pyramid::Pyramid;
use std::collections::VecDeque;

/// Largest level-0 grid (voxels) the dense flood accepts: one byte of state per voxel.
pub const MAX_CULL_VOXELS: u64 = 1 << 28;

/// Culls `p` in place; returns the voxels culled per level.
pub fn cull(p: &mut Pyramid) -> Result<Vec<u64>> {
    if p.culled {
        crate::bail_input!("the pyramid is already culled");
    }
    let g0 = p.levels[0].grid();
    if g0.voxel_count() > MAX_CULL_VOXELS {
        return Err(crate::error::Error::GridTooLarge(format!(
            "culling a {:?} grid needs {} MiB of flood state, over the {} MiB supported (or build without culling)",
            g0.dims,
            g0.voxel_count() >> 20,
            MAX_CULL_VOXELS >> 20
        )));
    }
    let mut culled = Vec::new();
    let mut prev_reached: Option<(Vec<bool>, [u32; 3])> = None;
    let mut kept_all = Vec::new();
    for level in &p.levels {
        let g = level.grid();
        let d = g.dims.map(|x| x as usize);
        let n = d[0] * d[1] * d[2];
        // Per occupied voxel, the faces light cannot leave it by (bit a: the two faces of axis
        // a): those of a sheet's opaque axes (ρ_a = 1), none for a thicker voxel. And whether
        // light that enters it goes on at all: not into a sheet opaque along its normal axis.
        let mut blocks = vec![0u8; n];
        let mut stops = vec![false; n];
        for (i, x) in level.payload_coords().iter().enumerate() {
            let v = crate::texture::format::decode(
                &level.payload[i * level.stride as usize..(i + 1) * level.stride as usize],
            );
            let lin = x[0] as usize + d[0] * (x[1] as usize + d[1] * x[2] as usize);
            if crate::model::march::is_sheet(&v) {
                blocks[lin] = (0..3)
                    .filter(|&a| v.rho[a] >= 1.0)
                    .fold(0, |m, a| m | 1 << a);
                // The sheet's normal axis (the shader's dominant_axis of it; near a tie either).
                let nn = v.normal[v.slab_axis()].map(f64::abs);
                let top = nn[0].max(nn[1]).max(nn[2]);
                stops[lin] = (0..3).all(|a| nn[a] < top - 1.0e-4 || v.rho[a] >= 1.0);
            }
        }
        // Where light from outside reaches.
        let mut state = vec![false; n];
        let mut queue = VecDeque::new();
        let seed = |state: &mut Vec<bool>, lin: usize, queue: &mut VecDeque<usize>| {
            if !state[lin] {
                state[lin] = true;
                queue.push_back(lin);
            }
        };
        for z in 0..d[2] {
            for y in 0..d[1] {
                for x in 0..d[0] {
                    let c = [x, y, z];
                    if (0..3).any(|a| c[a] == 0 || c[a] == d[a] - 1) {
                        seed(&mut state, x + d[0] * (y + d[1] * z), &mut queue);
                    }
                }
            }
        }
        if let Some((prev, pd)) = &prev_reached {
            for z in 0..pd[2] as usize {
                for y in 0..pd[1] as usize {
                    for x in 0..pd[0] as usize {
                        if prev[x + pd[0] as usize * (y + pd[1] as usize * z)] {
                            seed(
                                &mut state,
                                x / 2 + d[0] * (y / 2 + d[1] * (z / 2)),
                                &mut queue,
                            );
                        }
                    }
                }
            }
        }
        while let Some(lin) = queue.pop_front() {
            if stops[lin] {
                continue;
            }
            let c = [lin % d[0], (lin / d[0]) % d[1], lin / (d[0] * d[1])];
            for b in 0..3 {
                if blocks[lin] & (1 << b) != 0 {
                    continue;
                }
                for dir in [-1i64, 1] {
                    let nb = c[b] as i64 + dir;
                    if nb < 0 || nb >= d[b] as i64 {
                        continue;
                    }
                    let mut cn = c;
                    cn[b] = nb as usize;
                    let ln = cn[0] + d[0] * (cn[1] + d[1] * cn[2]);
                    seed(&mut state, ln, &mut queue);
                }
            }
        }
        // Keep the payload of reached voxels.
        let w = crate::texture::grid::BRICK_WORDS as usize;
        let mut kept = vec![0u32; level.pool.masks.len()];
        let mut count = 0u64;
        for (b, &slot) in level.pool.index.iter().enumerate() {
            if slot == crate::texture::brick_pool::EMPTY {
                continue;
            }
            let bd = g.brick_dims().map(|x| x as usize);
            let bc = [b % bd[0], (b / bd[0]) % bd[1], b / (bd[0] * bd[1])];
            for word in 0..w {
                let mut m = level.pool.masks[slot as usize * w + word];
                while m != 0 {
                    let bit = word * 32 + m.trailing_zeros() as usize;
                    m &= m - 1;
                    let c = [
                        bc[0] * 8 + bit % 8,
                        bc[1] * 8 + (bit / 8) % 8,
                        bc[2] * 8 + bit / 64,
                    ];
                    if near_reached(&state, d, c) {
                        kept[slot as usize * w + word] |= 1 << (bit % 32);
                    } else {
                        count += 1;
                    }
                }
            }
        }
        culled.push(count);
        kept_all.push(kept);
        prev_reached = Some((state, g.dims));
    }
    for (level, kept) in p.levels.iter_mut().zip(kept_all) {
        let s = level.stride as usize;
        let mut payload = Vec::with_capacity(level.payload.len());
        let mut i = 0;
        for (&m, &k) in level.pool.masks.iter().zip(&kept) {
            let mut bits = m;
            while bits != 0 {
                let b = bits.trailing_zeros();
                bits &= bits - 1;
                if k & (1 << b) != 0 {
                    payload.extend_from_slice(&level.payload[i * s..(i + 1) * s]);
                }
                i += 1;
            }
        }
        level.payload = payload;
        level.kept = Some(kept);
    }
    p.culled = true;
    Ok(culled)
}

/// Whether voxel `c` or one of its 26 neighbours was reached: a beam marching a reached voxel
/// reads its neighbours' masks where it overlaps them (the cone march's gather), so they keep
/// their payload too.
fn near_reached(state: &[bool], d: [usize; 3], c: [usize; 3]) -> bool {
    let r = |a: usize| c[a].saturating_sub(1)..=(c[a] + 1).min(d[a] - 1);
    r(2).any(|z| r(1).any(|y| r(0).any(|x| state[x + d[0] * (y + d[1] * z)])))
}

/// Voxels per level that lost their payload to culling (0 for an unculled pyramid).
pub fn culled_per_level(p: &Pyramid) -> Vec<u64> {
    p.levels
        .iter()
        .map(|l| {
            let occ: u64 = l.pool.masks.iter().map(|w| w.count_ones() as u64).sum();
            occ - l.voxels() as u64
        })
        .collect()
}
