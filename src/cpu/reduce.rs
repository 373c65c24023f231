//! Mirror of `shaders/reduce.wgsl`: level k+1 from level k, 2×2×2 (see the shader for the model).

use crate::texture::brick_pool::BrickPool;
use crate::texture::format;
use crate::texture::grid::Grid;
use crate::texture::pyramid::Level;
use std::collections::HashMap;

/// The mixing hash of the sample picks (the shader's `hash_u32`).
pub fn hash_u32(x: u32) -> u32 {
    let mut x = x;
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

/// A parent's key for picking child samples along axis `a`: its lateral coordinates (u, v)
/// only, so identical geometry at any depth keeps the same samples.
pub fn lateral_key(u: u32, v: u32, a: u32) -> u32 {
    hash_u32(u.wrapping_mul(0x9e37_79b1) ^ hash_u32(v.wrapping_mul(0x85eb_ca77).wrapping_add(a)))
}

/// The pick of parent cell `c` under `key` (see `format::parent_pick`).
pub fn pick_hash(key: u32, c: u32) -> u32 {
    hash_u32(key.wrapping_add(c.wrapping_mul(0x27d4_eb2f))) >> 7
}

/// The union of two children stacked along the axis (masks `m0`, `m1`, densities `r0`, `r1`),
/// into quadrant (qu, qv) of the parent's mask: each parent cell keeps two samples of its 2×2
/// child cells, picked by `key`. Returns the quadrant's coverage (`union_cover`) and its mask
/// bits.
pub fn quadrant(r0: f64, m0: u32, r1: f64, m1: u32, qu: u32, qv: u32, key: u32) -> (f64, u32) {
    let u = m0 | m1;
    let mut out = 0;
    for c4 in 0..4 {
        let (pu, pv) = (c4 & 1, c4 >> 1);
        let c = (2 * qu + pu) + 4 * (2 * qv + pv);
        let h = pick_hash(key, c);
        for j in 0..2 {
            let (i, jj, which) = format::parent_pick(h, j);
            let bit = (2 * pu + i) + 4 * (2 * pv + jj) + 16 * which;
            out |= ((u >> bit) & 1) << (c + 16 * j);
        }
    }
    (union_cover(r0, m0, r1, m1), out)
}

/// The coverage of two stacked children's union (see the shader's `union_cover`, which says
/// why): r0 + r1 less the overlap the samples tell, below 1 unless every sample is covered.
pub fn union_cover(r0: f64, m0: u32, r1: f64, m1: u32) -> f64 {
    let (n0, n1) = (m0.count_ones(), m1.count_ones());
    let overlap = if n0 > 0 && n1 > 0 {
        let share = (m0 & m1).count_ones() as f32 / n0.min(n1) as f32;
        (if n0 <= n1 { r0 } else { r1 }) * share as f64
    } else {
        r0 * r1
    };
    let cover = (r0 + r1 - overlap).clamp(r0.max(r1), (r0 + r1).min(1.0));
    if m0 | m1 != u32::MAX {
        cover.min(254.0 / 255.0)
    } else {
        cover
    }
}

/// Decoded voxels of a level by grid coordinates.
pub fn voxel_map(level: &Level) -> HashMap<[i64; 3], format::Voxel> {
    let order = level.payload_coords();
    let s = level.stride as usize;
    order
        .into_iter()
        .enumerate()
        .map(|(i, x)| (x, format::decode(&level.payload[i * s..(i + 1) * s])))
        .collect()
}

/// Mirror of `shaders/reduce.wgsl`: level k+1 from level k (occupancy OR, union densities, merged masks and shading).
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
    for pv in crate::texture::brick_pool::payload_order(&pool) {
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
        let mut spread = [1.0; 3];
        for a in 0..3 {
            let (u, v) = ((a + 1) % 3, (a + 2) % 3);
            let mut sum = 0.0;
            for q in 0..4u32 {
                let (qu, qv) = (q & 1, q >> 1);
                let j0 = ((qu as usize) << u) | ((qv as usize) << v);
                let j1 = j0 | (1 << a);
                let (r0, m0) = present[j0].map_or((0.0, 0), |c| (c.rho[a], c.mask[a]));
                let (r1, m1) = present[j1].map_or((0.0, 0), |c| (c.rho[a], c.mask[a]));
                let key = lateral_key(pv[u] as u32, pv[v] as u32, a as u32);
                let (cover, bits) = quadrant(r0, m0, r1, m1, qu, qv, key);
                sum += cover;
                mask[a] |= bits;
            }
            rho[a] = sum / 4.0;
            // The children's mean normals (unit normal × spread) weighted by coverage; where
            // those cancel, their unit normals.
            let (mut n, mut unit, mut wsum) = ([0.0; 3], [0.0; 3], 0.0);
            for c in present.iter().flatten() {
                for i in 0..3 {
                    n[i] += c.rho[a] * c.spread[a] * c.normal[a][i];
                    unit[i] += c.rho[a] * c.normal[a][i];
                }
                wsum += c.rho[a];
            }
            spread[a] = format::resultant(n, wsum);
            if n.iter().map(|x| x * x).sum::<f64>() <= 1e-12 {
                n = unit;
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
        let iso = present.iter().flatten().map(|c| c.iso / 8.0).sum();
        let mut w = format::encode(rho, iso, mask, normal, spread, albedo);
        // The slab: each child's box ∩ slab, bounded along the parent's own (stored) normal.
        let np = format::decode(&w);
        let np = np.normal[np.slab_axis()];
        let slab = present.iter().enumerate().fold(None, |e, (j, c)| {
            let Some(c) = c else { return e };
            let off = [0, 1, 2].map(|a| ((j >> a) & 1) as u32);
            let nc = c.normal[c.slab_axis()];
            crate::model::slab::union(e, crate::model::slab::child_extent(nc, c.slab, off, np))
        });
        format::set_slab(&mut w, slab);
        payload.extend(w);
    }
    Level::new(pool, child.stride, payload)
}

/// Every level from level 0 (the mirror of the whole reduction).
pub fn pyramid_levels(level0: Level) -> Vec<Level> {
    let g0 = level0.grid();
    let n = crate::texture::pyramid::level_count(g0);
    let mut levels = vec![level0];
    for k in 1..n {
        let next = reduce(levels.last().unwrap(), g0.level(k));
        levels.push(next);
    }
    levels
}
