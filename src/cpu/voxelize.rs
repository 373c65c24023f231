//! Mirror of `shaders/voxelize.wgsl`: the same definition (closed triangle ∩ closed voxel box,
//! 13-axis SAT) on the same `cell + frac` vertices, in f64 and simple loops.

use crate::model::sat::TriangleAxes;
use crate::texture::brick_pool::BrickPool;
use crate::texture::grid::GridMesh;
use crate::texture::pairs::{triangle_voxel_range, verts};
use rayon::prelude::*;

/// Occupied voxels of one triangle, as linear indices (x fastest).
pub fn triangle_voxels(m: &GridMesh, t: usize, out: &mut Vec<u64>) {
    let Some((lo, hi)) = triangle_voxel_range(verts(m, t), m.grid.dims) else {
        return;
    };
    let tri = TriangleAxes::new(m.triangle(t));
    let [dx, dy, _] = m.grid.dims.map(|d| d as u64);
    for z in lo[2]..=hi[2] {
        for y in lo[1]..=hi[1] {
            for x in lo[0]..=hi[0] {
                if tri.overlaps_voxel([x, y, z]) {
                    out.push(x as u64 + dx * (y as u64 + dy * z as u64));
                }
            }
        }
    }
}

/// All occupied voxels, sorted and deduplicated.
pub fn occupied_voxels(m: &GridMesh) -> Vec<u64> {
    let mut all: Vec<u64> = (0..m.triangles.len())
        .into_par_iter()
        .fold(Vec::new, |mut acc, t| {
            triangle_voxels(m, t, &mut acc);
            acc
        })
        .reduce(Vec::new, |mut a, mut b| {
            a.append(&mut b);
            a
        });
    all.par_sort_unstable();
    all.dedup();
    all
}

/// The brick pool the GPU must produce.
pub fn voxelize(m: &GridMesh) -> BrickPool {
    BrickPool::from_voxels(m.grid, &occupied_voxels(m))
}

/// Triangles whose f64 margin to voxel `x` lies within `eps`: the pairs allowed to decide the voxel
/// differently on the GPU. Returns (triangle, margin).
pub fn near_ties(m: &GridMesh, x: [i64; 3], eps: f64) -> Vec<(usize, f64)> {
    (0..m.triangles.len())
        .filter_map(|t| {
            let (lo, hi) = triangle_voxel_range(verts(m, t), m.grid.dims)?;
            if (0..3).any(|a| x[a] < lo[a] || x[a] > hi[a]) {
                return None;
            }
            let g = TriangleAxes::new(m.triangle(t)).voxel_margin(x);
            (g.abs() <= eps).then_some((t, g))
        })
        .collect()
}

/// Whether some triangle overlaps voxel `x` by more than `eps` (a decided "occupied").
pub fn surely_occupied(m: &GridMesh, x: [i64; 3], eps: f64) -> bool {
    (0..m.triangles.len()).any(|t| {
        triangle_voxel_range(verts(m, t), m.grid.dims)
            .is_some_and(|(lo, hi)| (0..3).all(|a| x[a] >= lo[a] && x[a] <= hi[a]))
            && TriangleAxes::new(m.triangle(t)).voxel_margin(x) < -eps
    })
}

/// Near-tie tolerance (voxels): the GPU's f32 may decide a pair differently only this close.
pub const TIE_EPS: f64 = 1e-5;

/// A voxel on which GPU and mirror disagree, with the f64 margins that excuse it.
#[derive(Clone, Debug)]
pub struct TieVoxel {
    /// The voxel.
    pub voxel: [i64; 3],
    /// Whether the GPU marked it.
    pub gpu_occupied: bool,
    /// Triangles whose f64 separating margin is within the tie tolerance, with the margin.
    pub ties: Vec<(usize, f64)>,
}

/// Compares two pools of the same mesh. Every disagreement must be a near tie: a voxel only the
/// GPU fills needs a triangle separated by at most `eps`; a voxel only the mirror fills must have
/// no triangle overlapping it by more than `eps`. Returns the excused voxels, or what is not.
pub fn compare_with_ties(
    m: &GridMesh,
    gpu: &BrickPool,
    mirror: &BrickPool,
    eps: f64,
) -> Result<Vec<TieVoxel>, String> {
    let (a, b) = (gpu.voxels(), mirror.voxels());
    let mut diff = Vec::new();
    let (mut i, mut j) = (0, 0);
    while i < a.len() || j < b.len() {
        match (a.get(i), b.get(j)) {
            (Some(x), Some(y)) if x == y => {
                i += 1;
                j += 1;
            }
            (Some(x), y) if y.is_none_or(|y| x < y) => {
                diff.push((*x, true));
                i += 1;
            }
            (_, Some(y)) => {
                diff.push((*y, false));
                j += 1;
            }
            _ => unreachable!(),
        }
    }
    if diff.len() > 10_000 {
        return Err(format!("{} voxels differ: not ties", diff.len()));
    }
    let [dx, dy, _] = m.grid.dims.map(|d| d as u64);
    let mut out = Vec::new();
    for (v, gpu_occupied) in diff {
        let x = [
            (v % dx) as i64,
            ((v / dx) % dy) as i64,
            (v / (dx * dy)) as i64,
        ];
        let ties = near_ties(m, x, eps);
        let excused = if gpu_occupied {
            ties.iter().any(|&(_, g)| g > 0.0)
        } else {
            !surely_occupied(m, x, eps)
        };
        if !excused {
            return Err(format!(
                "voxel {x:?}: GPU says {}, mirror says {}, and no pair is within {eps} voxel of a tie \
                 (pairs near it: {ties:?})",
                if gpu_occupied { "occupied" } else { "empty" },
                if gpu_occupied { "empty" } else { "occupied" },
            ));
        }
        out.push(TieVoxel {
            voxel: x,
            gpu_occupied,
            ties,
        });
    }
    Ok(out)
}

/// Voxels decided by a pair within `eps` of a tie (any triangle with |margin| ≤ eps touching them).
pub fn ambiguous_voxels(m: &GridMesh, eps: f64) -> Vec<u64> {
    let [dx, dy, _] = m.grid.dims.map(|d| d as u64);
    let mut all: Vec<u64> = (0..m.triangles.len())
        .into_par_iter()
        .fold(Vec::new, |mut acc, t| {
            let Some((lo, hi)) = triangle_voxel_range(verts(m, t), m.grid.dims) else {
                return acc;
            };
            let tri = TriangleAxes::new(m.triangle(t));
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    for x in lo[0]..=hi[0] {
                        if tri.voxel_margin([x, y, z]).abs() <= eps {
                            acc.push(x as u64 + dx * (y as u64 + dy * z as u64));
                        }
                    }
                }
            }
            acc
        })
        .reduce(Vec::new, |mut a, mut b| {
            a.append(&mut b);
            a
        });
    all.sort_unstable();
    all.dedup();
    all
}
