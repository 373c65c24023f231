//! The beam-transmittance measurement (DESIGN "Measurements"): for axis-aligned beams one level-k
//! voxel wide and L voxels long, the transmittance the pyramid predicts (by the compositing mirror)
//! against the fraction of R×R rays in the beam that miss the real triangles. It isolates the
//! density and correlation model from shading.

use crate::error::Result;
use crate::gen::rng::SplitMix64;
use crate::model::composite::{BeamState, Model};
use crate::texture::grid::GridMesh;
use crate::texture::pyramid::{LevelIndex, Pyramid};
use rayon::prelude::*;

#[derive(Clone, Copy, Debug, PartialEq)]
/// An axis-aligned beam one level-k voxel wide.
pub struct Beam {
    /// The level whose voxel width the beam has.
    pub level: u32,
    /// The axis it runs along.
    pub axis: usize,
    /// +1 or −1: the direction of the march along the axis.
    pub dir: i64,
    /// First level-k voxel of the beam.
    pub start: [i64; 3],
    /// Its length in voxels of its level.
    pub length: u32,
}

impl Beam {
    fn voxel(&self, i: u32) -> [i64; 3] {
        let mut x = self.start;
        x[self.axis] += self.dir * i as i64;
        x
    }

    /// Level-0 grid box of the beam: (lo, hi).
    pub fn box0(&self) -> ([f64; 3], [f64; 3]) {
        let s = (1u64 << self.level) as f64;
        let (a, b) = (self.voxel(0), self.voxel(self.length - 1));
        let lo = [0, 1, 2].map(|i| a[i].min(b[i]) as f64 * s);
        let hi = [0, 1, 2].map(|i| (a[i].max(b[i]) + 1) as f64 * s);
        (lo, hi)
    }
}

/// Checks that `b` lies inside pyramid `p`.
pub fn check_beam(p: &Pyramid, b: &Beam) -> Result<()> {
    let Some(l) = p.levels.get(b.level as usize) else {
        crate::bail_input!(
            "beam at level {} but the pyramid has levels 0..={}",
            b.level,
            p.levels.len() - 1
        );
    };
    let d = l.grid().dims;
    if b.axis > 2 || b.dir.abs() != 1 || b.length == 0 {
        crate::bail_input!("a beam needs an axis 0..=2, a direction ±1 and a length ≥ 1");
    }
    for x in [b.voxel(0), b.voxel(b.length - 1)] {
        if (0..3).any(|a| x[a] < 0 || x[a] >= d[a] as i64) {
            crate::bail_input!("beam {b:?} leaves the level-{} grid {d:?}", b.level);
        }
    }
    Ok(())
}

/// Predicted transmittance of `b` through level `b.level` of the pyramid under `model`.
pub fn predict(idx: &LevelIndex, b: &Beam, model: Model) -> f64 {
    let mut s = BeamState::new(model);
    for i in 0..b.length {
        if let Some(v) = idx.voxel(b.voxel(i)) {
            s.add_voxel(&v, b.axis);
        }
    }
    s.transmittance()
}

/// Fraction of r×r rays (cell centres of the beam's cross-section) missing every triangle inside
/// the beam. Triangles are visited once each, testing only the rays under their 2D bounds.
pub fn truth(m: &GridMesh, tris: &[u32], b: &Beam, r: usize) -> f64 {
    let (lo, hi) = b.box0();
    let a = b.axis;
    let (iu, iv) = ((a + 1) % 3, (a + 2) % 3);
    let (su, sv) = ((hi[iu] - lo[iu]) / r as f64, (hi[iv] - lo[iv]) / r as f64);
    let mut hit = vec![false; r * r];
    for &t in tris {
        let p = m.triangle(t as usize);
        let (pu, pv) = (p.map(|x| x[iu]), p.map(|x| x[iv]));
        let range = |v: [f64; 3], lo: f64, s: f64| {
            let a = ((v[0].min(v[1]).min(v[2]) - lo) / s - 0.5).ceil().max(0.0) as usize;
            let b = ((v[0].max(v[1]).max(v[2]) - lo) / s - 0.5)
                .floor()
                .min(r as f64 - 1.0);
            (a, b)
        };
        let (j0, j1) = range(pu, lo[iu], su);
        let (i0, i1) = range(pv, lo[iv], sv);
        if j1 < 0.0 || i1 < 0.0 {
            continue;
        }
        for i in i0..=i1 as usize {
            for j in j0..=j1 as usize {
                if !hit[i * r + j] {
                    let (u, v) = (
                        lo[iu] + (j as f64 + 0.5) * su,
                        lo[iv] + (i as f64 + 0.5) * sv,
                    );
                    hit[i * r + j] =
                        crate::report::rays::ray_hits(m, t as usize, a, u, v, lo[a], hi[a]);
                }
            }
        }
    }
    hit.iter().filter(|&&h| !h).count() as f64 / (r * r) as f64
}

/// Triangles whose bounding box meets the box [lo, hi] (level-0 grid units).
pub fn triangles_in_box(m: &GridMesh, lo: [f64; 3], hi: [f64; 3]) -> Vec<u32> {
    (0..m.triangles.len() as u32)
        .filter(|&t| {
            let p = m.triangle(t as usize);
            (0..3).all(|a| {
                let (mn, mx) = (
                    p[0][a].min(p[1][a]).min(p[2][a]),
                    p[0][a].max(p[1][a]).max(p[2][a]),
                );
                mx >= lo[a] && mn <= hi[a]
            })
        })
        .collect()
}

/// One measured beam.
#[derive(Clone, Copy, Debug)]
pub struct Measured {
    /// The beam.
    pub beam: Beam,
    /// The fraction of rays that miss the triangles.
    pub truth: f64,
    /// The exponential model's prediction.
    pub exponential: f64,
    /// The correlated model's prediction.
    pub correlated: f64,
}

/// Both models' transmittance of each beam against R×R rays at the triangles.
pub fn measure(p: &Pyramid, m: &GridMesh, beams: &[Beam], r: usize) -> Result<Vec<Measured>> {
    for b in beams {
        check_beam(p, b)?;
    }
    let idx: Vec<LevelIndex> = p.levels.iter().map(LevelIndex::new).collect();
    Ok(beams
        .par_iter()
        .map(|b| {
            let (lo, hi) = b.box0();
            let tris = triangles_in_box(m, lo, hi);
            let l = &idx[b.level as usize];
            Measured {
                beam: *b,
                truth: truth(m, &tris, b, r),
                exponential: predict(l, b, Model::Exponential),
                correlated: predict(l, b, Model::Correlated),
            }
        })
        .collect())
}

/// The DESIGN default sample: per level and axis, `count` beams starting at seeded random occupied
/// voxels, marching in a random direction, for each length in `lengths` that fits in the grid.
pub fn default_sample(p: &Pyramid, count: usize, lengths: &[u32], seed: u64) -> Vec<Beam> {
    let mut rng = SplitMix64(seed);
    let mut out = Vec::new();
    for (k, l) in p.levels.iter().enumerate() {
        let occ = l.pool.voxels();
        if occ.is_empty() {
            continue;
        }
        let d = l.grid().dims.map(|x| x as u64);
        for axis in 0..3 {
            for _ in 0..count {
                let v = occ[rng.below(occ.len() as u64) as usize];
                let start = [v % d[0], (v / d[0]) % d[1], v / (d[0] * d[1])].map(|c| c as i64);
                let dir = if rng.next_u64() & 1 == 0 { 1 } else { -1 };
                for &len in lengths {
                    let room_fwd = if dir > 0 {
                        d[axis] as i64 - start[axis]
                    } else {
                        start[axis] + 1
                    };
                    let room_back = if dir > 0 {
                        start[axis] + 1
                    } else {
                        d[axis] as i64 - start[axis]
                    };
                    let dir = if room_fwd >= len as i64 {
                        dir
                    } else if room_back >= len as i64 {
                        -dir
                    } else {
                        continue;
                    };
                    out.push(Beam {
                        level: k as u32,
                        axis,
                        dir,
                        start,
                        length: len,
                    });
                }
            }
        }
    }
    out
}

/// Per (level, length): (beams, mean |err| exponential, mean |err| correlated, mean signed err
/// exponential, mean signed err correlated).
pub fn summarize(ms: &[Measured]) -> Vec<((u32, u32), [f64; 5])> {
    let mut keys: Vec<(u32, u32)> = ms.iter().map(|m| (m.beam.level, m.beam.length)).collect();
    keys.sort_unstable();
    keys.dedup();
    keys.into_iter()
        .map(|key| {
            let sel: Vec<&Measured> = ms
                .iter()
                .filter(|m| (m.beam.level, m.beam.length) == key)
                .collect();
            let n = sel.len() as f64;
            let mean = |f: &dyn Fn(&Measured) -> f64| sel.iter().map(|m| f(m)).sum::<f64>() / n;
            (
                key,
                [
                    n,
                    mean(&|m| (m.exponential - m.truth).abs()),
                    mean(&|m| (m.correlated - m.truth).abs()),
                    mean(&|m| m.exponential - m.truth),
                    mean(&|m| m.correlated - m.truth),
                ],
            )
        })
        .collect()
}
