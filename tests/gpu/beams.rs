//! Correlation: the compositing models on walls, aligned plates, fog and real meshes, against
//! rays shot at the triangles.

use crate::common::{box_mesh, fog};
use crate::pyramid::gpu_pyramid;
use crate::shared_mesh;
use hitex::gen::rng::SplitMix64;
use hitex::model::composite::Model;
use hitex::report::beams::{
    default_sample, measure, predict, summarize, triangles_in_box, truth, Beam,
};
use hitex::texture::grid::{Grid, GridMesh};
use hitex::texture::mesh::Mesh;
use hitex::texture::pyramid::LevelIndex;

fn rotate_x(m: &mut Mesh, deg: f64, c: [f64; 3]) {
    let (s, co) = deg.to_radians().sin_cos();
    for p in &mut m.positions {
        let (y, z) = (p[1] - c[1], p[2] - c[2]);
        p[1] = c[1] + co * y - s * z;
        p[2] = c[2] + s * y + co * z;
    }
}

/// Max transmittance over the z beams, at every level, whose cross-section lies inside `inside`.
fn wall_case(label: &str, mesh: &Mesh, inside: impl Fn([f64; 2], [f64; 2]) -> bool, tilted: bool) {
    let m = GridMesh::new(mesh, Grid::explicit([0.0; 3], 1.0, [128; 3]).unwrap()).unwrap();
    let p = gpu_pyramid(&m);
    for k in 0..=4u32 {
        let idx = LevelIndex::new(&p.levels[k as usize]);
        let d = p.levels[k as usize].grid().dims;
        let s = (1u64 << k) as f64;
        let (mut n, mut max_e, mut max_c, mut worst) = (0, 0f64, 0f64, None);
        for bx in 0..d[0] as i64 {
            for by in 0..d[1] as i64 {
                let lo = [bx as f64 * s, by as f64 * s];
                if !inside(lo, [lo[0] + s, lo[1] + s]) {
                    continue;
                }
                let b = Beam {
                    level: k,
                    axis: 2,
                    dir: 1,
                    start: [bx, by, 0],
                    length: d[2],
                };
                max_e = max_e.max(predict(&idx, &b, Model::Exponential));
                let c = predict(&idx, &b, Model::Correlated);
                if c > max_c {
                    max_c = c;
                    worst = Some(b);
                }
                n += 1;
            }
        }
        eprintln!(
            "{label} level {k}: {n} beams, max T exponential {max_e:.2e}, correlated {max_c:.2e}"
        );
        assert!(n > 0, "{label}: no beam inside the projection at level {k}");
        if max_c > 1e-3 {
            let b = worst.unwrap();
            for i in 0..b.length as i64 {
                if let Some(v) = idx.voxel([b.start[0], b.start[1], i]) {
                    eprintln!(
                        "  {b:?} z {i}: ρ {:.4} samples {:032b}",
                        v.rho[2], v.mask[2]
                    );
                }
            }
        }
        assert!(max_c <= 1e-3, "{label} level {k}: correlated T {max_c}");
        if !tilted {
            assert!(max_e <= 1e-3, "{label} level {k}: exponential T {max_e}");
        }
    }
}

#[test]
fn walls_one_voxel_thick_are_opaque() {
    let flat = box_mesh([4.3, 4.3, 60.25], [123.7, 123.7, 61.25]);
    wall_case(
        "axis-aligned wall",
        &flat,
        |lo, hi| lo[0] >= 4.3 && lo[1] >= 4.3 && hi[0] <= 123.7 && hi[1] <= 123.7,
        false,
    );
    let mut tilted = box_mesh([4.3, 4.3, 63.8], [123.7, 123.7, 64.8]);
    rotate_x(&mut tilted, 30.0, [64.0, 64.0, 64.3]);
    // The tilted slab's projection on z: y within ±(59.7·cos 30° − 0.5·sin 30°) of the centre.
    let half = 59.7 * 30f64.to_radians().cos() - 0.5 * 30f64.to_radians().sin();
    wall_case(
        "wall tilted 30°",
        &tilted,
        |lo, hi| lo[0] >= 4.3 && hi[0] <= 123.7 && lo[1] >= 64.0 - half && hi[1] <= 64.0 + half,
        true,
    );
}

/// Eight thin plates perpendicular to z, one per level-k voxel at (i + ½)·2^k + ¼, each covering
/// x < x_c + 10⁻³ of the level-k beam (column (1, 1) of a 3×3 cross-section).
pub fn plates(k: u32) -> GridMesh {
    let s = (1u64 << k) as f64;
    let (x0, xc, y0, y1) = (s, 1.5 * s, s, 2.0 * s);
    let mut p = Vec::new();
    let mut t = Vec::new();
    for i in 0..8 {
        let z = (i as f64 + 0.5) * s + 0.25;
        let b = p.len() as u32;
        let x1 = xc + 1e-3;
        p.extend([
            [x0 - 0.3, y0 - 0.3, z],
            [x1, y0 - 0.3, z],
            [x1, y1 + 0.3, z],
            [x0 - 0.3, y1 + 0.3, z],
        ]);
        t.extend([[b, b + 1, b + 2], [b, b + 2, b + 3]]);
    }
    let mesh = Mesh::from_triangles("plates", p, t);
    let dims = [3 * (1u32 << k), 3 * (1u32 << k), 8 * (1u32 << k)];
    GridMesh::new(&mesh, Grid::explicit([0.0; 3], 1.0, dims).unwrap()).unwrap()
}

#[test]
fn aligned_plates_transmit_half() {
    for k in 0..=4u32 {
        let s = (1u64 << k) as f64;
        let m = plates(k);
        let pyr = gpu_pyramid(&m);
        let idx = LevelIndex::new(&pyr.levels[k as usize]);
        let exact = 0.5 - 1e-3 / s;
        for len in [1u32, 4, 8] {
            let b = Beam {
                level: k,
                axis: 2,
                dir: 1,
                start: [1, 1, 0],
                length: len,
            };
            let (c, e) = (
                predict(&idx, &b, Model::Correlated),
                predict(&idx, &b, Model::Exponential),
            );
            let (lo, hi) = b.box0();
            let rays = truth(&m, &triangles_in_box(&m, lo, hi), &b, 64);
            eprintln!("plates level {k} L {len}: truth {exact:.4} (rays {rays:.4}), correlated {c:.4}, exponential {e:.4}");
            assert!(
                (c - exact).abs() <= 0.03,
                "level {k} L {len}: correlated {c}, truth {exact}"
            );
        }
    }
}

#[test]
fn fog_is_as_good_as_exponential() {
    // Equilateral specks of edge 0.1 voxel, random orientation, filling [0, 32)³.
    let mut rng = SplitMix64(7);
    let mesh = fog(32.0, 32 * 32 * 32 * 20, 0.1, &mut rng);
    // The fog fills [0, 32)³ of a 128³ grid, so that the pyramid reaches level 4.
    let m = GridMesh::new(&mesh, Grid::explicit([0.0; 3], 1.0, [128; 3]).unwrap()).unwrap();
    let pyr = gpu_pyramid(&m);
    let mut beams = Vec::new();
    for k in 0..=4u32 {
        let d = 32i64 >> k;
        let len = 16u32 >> k;
        for axis in 0..3 {
            for _ in 0..64 {
                let mut start = [0i64; 3].map(|_| (rng.next_u64() % d as u64) as i64);
                start[axis] = (rng.next_u64() % (d as u64 - len as u64 + 1)) as i64;
                beams.push(Beam {
                    level: k,
                    axis,
                    dir: 1,
                    start,
                    length: len,
                });
            }
        }
    }
    let ms = measure(&pyr, &m, &beams, 64).unwrap();
    for k in 0..=4u32 {
        let sel: Vec<_> = ms.iter().filter(|x| x.beam.level == k).collect();
        let nb = sel.len() as f64;
        let truth = sel.iter().map(|x| x.truth).sum::<f64>() / nb;
        let de = sel.iter().map(|x| x.exponential - x.truth).sum::<f64>() / nb;
        let dc = sel.iter().map(|x| x.correlated - x.truth).sum::<f64>() / nb;
        let maxe = sel
            .iter()
            .map(|x| (x.exponential - x.truth).abs())
            .fold(0.0, f64::max);
        let maxc = sel
            .iter()
            .map(|x| (x.correlated - x.truth).abs())
            .fold(0.0, f64::max);
        eprintln!("fog level {k}: {nb} beams, mean truth {truth:.3}, mean signed error exponential {de:+.4} (max |e| {maxe:.3}), correlated {dc:+.4} (max {maxc:.3})");
        assert!(
            (0.3..=0.7).contains(&truth),
            "fog density off: mean truth {truth}"
        );
        assert!(
            de.abs() <= 0.05 && dc.abs() <= 0.05,
            "fog level {k}: exponential {de}, correlated {dc}"
        );
    }
}

#[test]
fn correlated_beats_exponential_on_real_meshes() {
    for name in ["bunny_npm_lowres.obj", "utah_teapot.obj"] {
        let Some(mesh) = shared_mesh(name) else {
            return;
        };
        let m = GridMesh::fit(&mesh, 128).unwrap();
        let pyr = gpu_pyramid(&m);
        let ms = measure(&pyr, &m, &default_sample(&pyr, 1000, &[1, 4, 16], 1), 16).unwrap();
        for ((k, len), s) in summarize(&ms) {
            eprintln!(
                "{name} @ 128 level {k} L {len}: {} beams, mean |err| exponential {:.4}, correlated {:.4} (signed {:+.4}, {:+.4})",
                s[0], s[1], s[2], s[3], s[4]
            );
            if len == 1 {
                // One voxel: the exponential model is 1 − ρ (ρ from 256 samples), the union the
                // share of its 32 samples left open — no correlation to win, sampling noise to pay
                // (measured 0.016 at level 0).
                assert!(
                    s[2] <= 0.03,
                    "{name} level {k} L 1: correlated mean |err| {} (sampling noise bound 0.03)",
                    s[2]
                );
            } else {
                assert!(
                    s[2] <= s[1],
                    "{name} level {k} L {len}: correlated {} > exponential {}",
                    s[2],
                    s[1]
                );
            }
        }
    }
}

#[test]
fn beams_outside_the_pyramid_are_errors() {
    let Some(mesh) = shared_mesh("bunny_npm_lowres.obj") else {
        return;
    };
    let m = GridMesh::fit(&mesh, 32).unwrap();
    let pyr = gpu_pyramid(&m);
    let n = pyr.levels.len() as u32;
    for b in [
        Beam {
            level: n,
            axis: 0,
            dir: 1,
            start: [0; 3],
            length: 1,
        },
        Beam {
            level: 0,
            axis: 2,
            dir: 1,
            start: [0, 0, 30],
            length: 16,
        },
        Beam {
            level: 0,
            axis: 0,
            dir: -1,
            start: [2, 0, 0],
            length: 4,
        },
        Beam {
            level: 0,
            axis: 3,
            dir: 1,
            start: [0; 3],
            length: 1,
        },
    ] {
        let e = measure(&pyr, &m, &[b], 16).unwrap_err().to_string();
        assert!(e.contains("level") || e.contains("axis"), "{e}");
    }
}
