//! Mirror of `shaders/reduce.wgsl`: level k+1 from level k, 2×2×2 (see the shader for the model).

use crate::model::composite::EDGE_CLOSE;
use crate::texture::brick_pool::BrickPool;
use crate::texture::format;
use crate::texture::grid::Grid;
use crate::texture::pyramid::Level;
use std::collections::HashMap;

/// Union of two fills of one cell. Where a child is a surface edge (it has full cells), partial
/// cells are the two sides of a surface crossing between the children and add up; else the fills
/// combine independently.
pub fn cell_union(f0: f64, f1: f64, edges: bool) -> f64 {
    if edges && f0 < 1.0 && f1 < 1.0 {
        // Sides that nearly meet close the cell: the fills are per-voxel means of quantized ρ.
        if f0 + f1 >= EDGE_CLOSE {
            1.0
        } else {
            f0 + f1
        }
    } else {
        1.0 - (1.0 - f0) * (1.0 - f1)
    }
}

/// Union of two children stacked along the axis, cell by cell of their masks: (coverage of the
/// quadrant, the cells it covers fully). A full cell covers; a touched one is filled uniformly
/// by what ρ leaves after the full cells; two fills combine by `cell_union` — so identical full
/// masks (aligned plates) overlap fully and scattered specks combine independently.
pub fn union_cells(r0: f64, m0: u32, r1: f64, m1: u32) -> (f64, u32) {
    let (f0, f1) = (m0 >> 16, m1 >> 16);
    let full = f0 | f1;
    let (a, b) = ((m0 & 0xffff) & !full, (m1 & 0xffff) & !full);
    let (both, only0, only1) = (a & b, a & !b, b & !a);
    let (p0, p1) = (format::partial_fill(r0, m0), format::partial_fill(r1, m1));
    let edges = f0 != 0 || f1 != 0;
    let (ub, u0, u1) = (
        cell_union(p0, p1, edges),
        cell_union(p0, 0.0, edges),
        cell_union(0.0, p1, edges),
    );
    let n = |m: u32| m.count_ones() as f64;
    let sum = n(full) + n(only0) * u0 + n(only1) * u1 + n(both) * ub;
    let mut fullm = full;
    for (cells, u) in [(both, ub), (only0, u0), (only1, u1)] {
        if u >= 1.0 {
            fullm |= cells;
        }
    }
    let cover = if r0 <= 0.0 || m0 == 0 {
        r1
    } else if r1 <= 0.0 || m1 == 0 {
        r0
    } else {
        (sum / 16.0).clamp(r0.max(r1), (r0 + r1).min(1.0))
    };
    (cover, fullm)
}

/// Touched and full child cells downsampled into quadrant (qu, qv) of the parent's mask: a parent
/// cell is touched if any of its 2×2 child cells is, full if the union covers all four.
pub fn mask_to_quadrant(touched: u32, full: u32, qu: u32, qv: u32) -> u32 {
    let mut out = 0;
    for pv in 0..2 {
        for pu in 0..2 {
            let sub = 0x33 << (2 * pu + 8 * pv);
            let c = (2 * qu + pu) + 4 * (2 * qv + pv);
            if touched & sub != 0 {
                out |= 1 << c;
            }
            if full & sub == sub {
                out |= 1 << (16 + c);
            }
        }
    }
    out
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
        for a in 0..3 {
            let (u, v) = ((a + 1) % 3, (a + 2) % 3);
            let mut sum = 0.0;
            for q in 0..4u32 {
                let (qu, qv) = (q & 1, q >> 1);
                let j0 = ((qu as usize) << u) | ((qv as usize) << v);
                let j1 = j0 | (1 << a);
                let (r0, m0) = present[j0].map_or((0.0, 0), |c| (c.rho[a], c.mask[a]));
                let (r1, m1) = present[j1].map_or((0.0, 0), |c| (c.rho[a], c.mask[a]));
                let (cover, full) = union_cells(r0, m0, r1, m1);
                sum += cover;
                mask[a] |= mask_to_quadrant((m0 | m1) & 0xffff, full, qu, qv);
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
        let iso = present.iter().flatten().map(|c| c.iso / 8.0).sum();
        let mut w = format::encode(rho, iso, mask, normal, albedo);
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
