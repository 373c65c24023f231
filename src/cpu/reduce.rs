//! Mirror of `shaders/reduce.wgsl`: level k+1 from level k, 2×2×2 (see the shader for the model).

use super::format;
use crate::brick_pool::BrickPool;
use crate::grid::Grid;
use crate::pyramid::Level;
use std::collections::HashMap;

/// Union coverage of two children stacked along the axis, from their densities and 4×4 masks:
/// per mask cell each child is taken as uniformly covered at its mean fill, so identical masks
/// overlap fully (aligned plates) and scattered specks combine independently.
pub fn union_coverage(r0: f64, m0: u32, r1: f64, m1: u32) -> f64 {
    if r0 <= 0.0 || m0 == 0 {
        return r1;
    }
    if r1 <= 0.0 || m1 == 0 {
        return r0;
    }
    let c0 = (r0 * 16.0 / m0.count_ones() as f64).min(1.0);
    let c1 = (r1 * 16.0 / m1.count_ones() as f64).min(1.0);
    let overlap = (m0 & m1).count_ones() as f64 / 16.0 * c0 * c1;
    (r0 + r1 - overlap).clamp(r0.max(r1), (r0 + r1).min(1.0))
}

/// A child's 4×4 mask OR-downsampled into quadrant (qu, qv) of the parent's mask.
pub fn mask_to_quadrant(m: u32, qu: u32, qv: u32) -> u32 {
    let mut out = 0;
    for cv in 0..4 {
        for cu in 0..4 {
            if m & (1 << (cu + 4 * cv)) != 0 {
                out |= 1 << ((2 * qu + cu / 2) + 4 * (2 * qv + cv / 2));
            }
        }
    }
    out
}

/// Decoded voxels of a level by grid coordinates.
pub fn voxel_map(level: &Level) -> HashMap<[i64; 3], format::Voxel> {
    let order = super::payload::payload_order(&level.pool);
    let s = level.stride as usize;
    order
        .into_iter()
        .enumerate()
        .map(|(i, x)| (x, format::decode(&level.payload[i * s..(i + 1) * s])))
        .collect()
}

pub fn reduce(child: &Level, parent_grid: Grid) -> Level {
    let cg = child.grid();
    let kids = voxel_map(child);
    // Occupancy: OR.
    let [dx, dy, _] = parent_grid.dims.map(|d| d as u64);
    let mut occ: Vec<u64> = kids
        .keys()
        .map(|x| {
            let p = x.map(|c| (c / 2) as u64);
            p[0] + dx * (p[1] + dy * p[2])
        })
        .collect();
    occ.sort_unstable();
    occ.dedup();
    let pool = BrickPool::from_voxels(parent_grid, &occ);
    let has_albedo = child.stride > format::PAYLOAD_WORDS;
    let mut payload = Vec::new();
    for pv in super::payload::payload_order(&pool) {
        let mut present = [None; 8];
        for (j, slot) in present.iter_mut().enumerate() {
            let c = [0, 1, 2].map(|a| pv[a] * 2 + ((j >> a) & 1) as i64);
            if (0..3).all(|a| c[a] < cg.dims[a] as i64) {
                *slot = kids.get(&c).copied();
            }
        }
        let mut rho = [0.0; 3];
        let mut mask = [0u32; 3];
        let mut normal = [[0.0; 3]; 3];
        for a in 0..3 {
            let (u, v) = ((a + 1) % 3, (a + 2) % 3);
            let mut sum = 0.0;
            for q in 0..4u32 {
                let (qu, qv) = (q & 1, q >> 1);
                let j0 = ((qu as usize) << u) | ((qv as usize) << v);
                let j1 = j0 | (1 << a);
                let (r0, m0) = present[j0].map_or((0.0, 0), |c| (c.rho[a], c.mask[a]));
                let (r1, m1) = present[j1].map_or((0.0, 0), |c| (c.rho[a], c.mask[a]));
                sum += union_coverage(r0, m0, r1, m1);
                mask[a] |= mask_to_quadrant(m0 | m1, qu, qv);
            }
            rho[a] = sum / 4.0;
            let mut n = [0.0; 3];
            for c in present.iter().flatten() {
                for i in 0..3 {
                    n[i] += c.rho[a] * c.normal[a][i];
                }
            }
            if n.iter().all(|&x| x == 0.0) {
                n[a] = 1.0;
            }
            normal[a] = n;
        }
        let albedo = has_albedo.then(|| {
            let (mut c, mut wsum) = ([0.0; 3], 0.0);
            for k in present.iter().flatten() {
                let w = k.rho[0] + k.rho[1] + k.rho[2] + 1e-3;
                let alb = k.albedo.unwrap_or([0.8; 3]);
                for i in 0..3 {
                    c[i] += w * alb[i];
                }
                wsum += w;
            }
            c.map(|x| x / wsum)
        });
        payload.extend(format::encode(rho, mask, normal, albedo));
    }
    Level {
        pool,
        stride: child.stride,
        payload,
    }
}

/// Every level from level 0 (the mirror of the whole reduction).
pub fn pyramid_levels(level0: Level) -> Vec<Level> {
    let g0 = level0.grid();
    let n = crate::pyramid::level_count(g0);
    let mut levels = vec![level0];
    for k in 1..n {
        let next = reduce(levels.last().unwrap(), g0.level(k));
        levels.push(next);
    }
    levels
}
