//! Mirror of `shaders/payload.wgsl`: the level-0 payload from the triangle pieces inside each
//! voxel, with the same sample points, fixed-point sums and quantization, in f64.

use crate::model::sat::TriangleAxes;
use crate::texture::brick_pool::BrickPool;
use crate::texture::format;
use crate::texture::grid::{cross, sub, GridMesh};
use crate::texture::pairs::triangle_voxel_range;
use crate::texture::pyramid::Level;
use rayon::prelude::*;

use crate::texture::format::{FIX, SAMPLES};

/// u >= α + β·v (kind 1), u <= α + β·v (kind −1), or the row condition α + β·v >= 0 (kind 0):
/// the closed half-plane A·u + B0 + Bv·v >= 0 (mirror of `Bound` in payload.wgsl).
#[derive(Clone, Copy)]
struct Bound {
    alpha: f64,
    beta: f64,
    kind: i32,
}

fn make_bound(a: f64, b0: f64, bv: f64) -> Bound {
    if a == 0.0 {
        return Bound {
            alpha: b0,
            beta: bv,
            kind: 0,
        };
    }
    Bound {
        alpha: -b0 / a,
        beta: -bv / a,
        kind: if a > 0.0 { 1 } else { -1 },
    }
}

fn apply_bound(iv: (f64, f64), b: Bound, vs: f64) -> (f64, f64) {
    let x = b.alpha + b.beta * vs;
    match b.kind {
        1 => (iv.0.max(x), iv.1),
        -1 => (iv.0, iv.1.min(x)),
        _ if x < 0.0 => (1.0, 0.0),
        _ => iv,
    }
}

fn edge_bound(p: [f64; 3], q: [f64; 3], sg: f64) -> Bound {
    let d = [q[0] - p[0], q[1] - p[1]];
    make_bound(-sg * d[1], sg * (d[1] * p[0] - d[0] * p[1]), sg * d[0])
}

/// 16×16 sample bits of the triangle's piece in the unit voxel seen along the permuted z axis
/// (vertices `q`, normal `n` already permuted so the axis is z; rows along y, two per word):
/// a sample is covered iff it lies in the projected triangle and the depth there is in [0, 1].
pub fn raster_piece(q: [[f64; 3]; 3], n: [f64; 3]) -> [u32; 8] {
    let sg = n[2].signum();
    let wu = -n[0] / n[2];
    let wv = -n[1] / n[2];
    let w0 = q[0][2] - wu * q[0][0] - wv * q[0][1];
    let bounds = [
        edge_bound(q[0], q[1], sg),
        edge_bound(q[1], q[2], sg),
        edge_bound(q[2], q[0], sg),
        make_bound(wu, w0, wv),
        make_bound(-wu, 1.0 - w0, -wv),
    ];
    let vmin = q[0][1].min(q[1][1]).min(q[2][1]);
    let vmax = q[0][1].max(q[1][1]).max(q[2][1]);
    let r0 = ((vmin * 16.0 - 0.5).clamp(-1.0, 17.0).ceil() as i32).max(0);
    let r1 = ((vmax * 16.0 - 0.5).clamp(-1.0, 17.0).floor() as i32).min(15);
    let mut words = [0u32; 8];
    for r in r0..=r1 {
        let vs = (r as f64 + 0.5) / SAMPLES as f64;
        let iv = bounds
            .iter()
            .fold((0.0, 1.0), |iv, &b| apply_bound(iv, b, vs));
        if iv.0 <= iv.1 {
            let c0 = ((iv.0 * 16.0 - 0.5).clamp(-1.0, 17.0).ceil() as i32).max(0);
            let c1 = ((iv.1 * 16.0 - 0.5).clamp(-1.0, 17.0).floor() as i32).min(15);
            if c0 <= c1 {
                let bits = ((2u32 << c1) - 1) & !((1u32 << c0) - 1);
                words[r as usize / 2] |= bits << (16 * (r & 1));
            }
        }
    }
    words
}

/// Cyclic permutation that makes axis `a` the z axis: (a+1, a+2, a).
pub fn permute(p: [f64; 3], a: usize) -> [f64; 3] {
    [p[(a + 1) % 3], p[(a + 2) % 3], p[a]]
}

/// What one voxel gathers from the pieces touching it.
#[derive(Clone, Default)]
struct Accum {
    coverage: [[u32; 8]; 3],
    /// area, albedo·area ×3, area·n·nᵀ (xx yy zz xy xz yz), area·|n| (x y z), fixed point
    sums: [i64; 13],
}

fn fix(x: f64) -> i64 {
    (x * FIX).round() as i64
}

/// Adds triangle `t`'s piece in voxel `x` (grid coords) to `acc`.
fn add_piece(m: &GridMesh, t: usize, x: [i64; 3], has_albedo: bool, acc: &mut Accum) {
    let tri = m.triangle(t);
    let local = tri.map(|p| [0, 1, 2].map(|a| p[a] - x[a] as f64));
    let n = cross(sub(tri[1], tri[0]), sub(tri[2], tri[1]));
    let an = n.map(f64::abs);
    let tiny = 1e-6 * (an[0] + an[1] + an[2]);
    let mut counts = [0u32; 3];
    for a in 0..3 {
        if an[a] > tiny {
            let w = raster_piece(local.map(|p| permute(p, a)), permute(n, a));
            for i in 0..8 {
                acc.coverage[a][i] |= w[i];
                counts[a] += w[i].count_ones();
            }
        }
    }
    let nn = format::normalize(n);
    let dom = if an[0] >= an[1] && an[0] >= an[2] {
        0
    } else if an[1] >= an[2] {
        1
    } else {
        2
    };
    let area = counts[dom] as f64 / 256.0 / nn[dom].abs();
    if area <= 0.0 {
        return;
    }
    acc.sums[0] += fix(area);
    if has_albedo {
        let alb = format::unpack_rgb8(format::pack_rgba8(m.face_albedo[t].map(f64::from)));
        for c in 0..3 {
            acc.sums[1 + c] += fix(area * alb[c]);
        }
    }
    let prods = [
        nn[0] * nn[0],
        nn[1] * nn[1],
        nn[2] * nn[2],
        nn[0] * nn[1],
        nn[0] * nn[2],
        nn[1] * nn[2],
    ];
    for (i, p) in prods.iter().enumerate() {
        acc.sums[4 + i] += fix(area * p);
    }
    for a in 0..3 {
        acc.sums[10 + a] += fix(area * nn[a].abs());
    }
}

fn finalize(acc: &Accum, has_albedo: bool) -> Vec<u32> {
    let mut rho = [0.0; 3];
    let mut mask = [0u32; 3];
    for a in 0..3 {
        let count: u32 = acc.coverage[a].iter().map(|w| w.count_ones()).sum();
        // Each mask cell keeps two of its 4×4 samples (`level0_sample`); word i of the
        // coverage holds rows 2i (low half) and 2i + 1.
        for c in 0..32 {
            let (cu, cv) = (c & 3, (c >> 2) & 3);
            let (su, sv) = format::level0_sample(cu, cv, c >> 4);
            let (row, col) = (4 * cv + sv, 4 * cu + su);
            let w = acc.coverage[a][row as usize / 2];
            mask[a] |= ((w >> (16 * (row & 1) + col)) & 1) << c;
        }
        rho[a] = count as f64 / 256.0;
    }
    let s = acc.sums.map(|v| v as f64);
    let axis_normal = |m: [f64; 3], a: usize| {
        if m.iter().any(|&c| c != 0.0) {
            m
        } else {
            let mut e = [0.0; 3];
            e[a] = 1.0;
            e
        }
    };
    let normals = [
        axis_normal([s[4], s[7], s[8]], 0),
        axis_normal([s[7], s[5], s[9]], 1),
        axis_normal([s[8], s[9], s[6]], 2),
    ];
    // The spread: |Σ area·|n_a|·n̂| / Σ area·|n_a| per axis.
    let spread = [0, 1, 2].map(|a| format::resultant(normals[a], s[10 + a]));
    let albedo = has_albedo.then(|| {
        if s[0] > 0.0 {
            [s[1] / s[0], s[2] / s[0], s[3] / s[0]]
        } else {
            [0.8; 3]
        }
    });
    format::encode(
        rho,
        rho[0].max(rho[1]).max(rho[2]),
        mask,
        normals,
        spread,
        albedo,
    )
}

/// The level-0 level the GPU must produce from `pool` (the mirror's or the GPU's occupancy).
pub fn level0(m: &GridMesh, pool: &BrickPool) -> Level {
    let has_albedo = crate::texture::pyramid::triangle_albedo(m).is_some();
    let order = crate::texture::brick_pool::payload_order(pool);
    let [dx, dy, _] = m.grid.dims.map(|d| d as u64);
    let lin = |x: [i64; 3]| x[0] as u64 + dx * (x[1] as u64 + dy * x[2] as u64);
    let overlaps = overlaps(m);
    let payload: Vec<u32> = order
        .par_iter()
        .flat_map_iter(|&x| {
            let key = lin(x);
            let start = overlaps.partition_point(|&(v, _)| v < key);
            let mut acc = Accum::default();
            let end = start + overlaps[start..].partition_point(|&(v, _)| v == key);
            for &(_, t) in &overlaps[start..end] {
                add_piece(m, t as usize, x, has_albedo, &mut acc);
            }
            let mut w = finalize(&acc, has_albedo);
            // The slab, once the normal that orients it is known (as stored).
            let n = format::decode(&w);
            let n = n.normal[n.slab_axis()];
            let slab = overlaps[start..end].iter().fold(None, |e, &(_, t)| {
                let local = m
                    .triangle(t as usize)
                    .map(|p| [0, 1, 2].map(|a| p[a] - x[a] as f64));
                crate::model::slab::union(e, crate::model::slab::clipped_extent(local, n))
            });
            format::set_slab(&mut w, slab);
            w
        })
        .collect();
    Level::new(pool.clone(), format::stride(has_albedo), payload)
}

/// Every (voxel, triangle) pair that overlaps (exact SAT in f64), sorted by linear voxel index.
pub fn overlaps(m: &GridMesh) -> Vec<(u64, u32)> {
    let [dx, dy, _] = m.grid.dims.map(|d| d as u64);
    let lin = |x: [i64; 3]| x[0] as u64 + dx * (x[1] as u64 + dy * x[2] as u64);
    let mut overlaps: Vec<(u64, u32)> = (0..m.triangles.len())
        .into_par_iter()
        .flat_map_iter(|t| {
            let mut v = Vec::new();
            if let Some((lo, hi)) =
                triangle_voxel_range(m.triangles[t].map(|i| &m.vertices[i as usize]), m.grid.dims)
            {
                let tri = TriangleAxes::new(m.triangle(t));
                for z in lo[2]..=hi[2] {
                    for y in lo[1]..=hi[1] {
                        for x in lo[0]..=hi[0] {
                            if tri.overlaps_voxel([x, y, z]) {
                                v.push((lin([x, y, z]), t as u32));
                            }
                        }
                    }
                }
            }
            v
        })
        .collect();
    overlaps.par_sort_unstable();
    overlaps
}
