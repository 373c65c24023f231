//! The pyramid: level-0 payload vs its mirror and vs ray-measured coverage, the reduction vs its
//! mirror and vs voxelizing coarser grids, the one-voxel wall, determinism.

use crate::{gpu, shared_mesh};
use hitex::cpu::payload::overlaps;
use hitex::cpu::voxelize::{compare_with_ties, voxelize as mirror_voxelize, TIE_EPS};
use hitex::texture::format::{angle_deg, decode, Voxel};
use hitex::texture::grid::{Grid, GridMesh};
use hitex::texture::mesh::Mesh;
use hitex::texture::pyramid::{Level, Pyramid};

pub fn gpu_pyramid(m: &GridMesh) -> Pyramid {
    let g = gpu();
    let p = hitex::texture::pyramid::build(&g.ctx, &g.pipes, m).expect("GPU pyramid");
    p.download(&g.ctx).expect("download")
}

pub fn voxels(l: &Level) -> Vec<([i64; 3], Voxel)> {
    let s = l.stride as usize;
    l.payload_coords()
        .into_iter()
        .enumerate()
        .map(|(i, x)| (x, decode(&l.payload[i * s..(i + 1) * s])))
        .collect()
}

/// Agreement of two levels with the same occupancy, as (max |Δρ| or |Δiso| in 1/255 steps, share of voxels
/// with any |Δρ| > 1 step, share with a mask difference, max normal angle among voxels with
/// |ρ| ≥ 0.1 on that axis, max albedo step, max normal-spread step among those).
pub fn agreement(a: &Level, b: &Level) -> (u32, f64, f64, f64, u32, u32) {
    assert_eq!(a.pool, b.pool, "occupancy differs");
    assert_eq!(a.stride, b.stride);
    let (va, vb) = (voxels(a), voxels(b));
    let (mut max_d, mut big, mut masks, mut ang, mut alb) = (0u32, 0usize, 0usize, 0f64, 0u32);
    let mut spread = 0u32;
    for ((_, x), (_, y)) in va.iter().zip(&vb) {
        let mut over = false;
        let di =
            ((x.iso * 255.0).round() as i64 - (y.iso * 255.0).round() as i64).unsigned_abs() as u32;
        max_d = max_d.max(di);
        for k in 0..3 {
            let d = ((x.rho[k] * 255.0).round() as i64 - (y.rho[k] * 255.0).round() as i64)
                .unsigned_abs() as u32;
            max_d = max_d.max(d);
            over |= d > 1;
            if x.rho[k] >= 0.1 && y.rho[k] >= 0.1 {
                ang = ang.max(angle_deg(x.normal[k], y.normal[k]));
                let ds = ((x.spread[k] - y.spread[k]).abs() * 255.0).round() as u32;
                spread = spread.max(ds);
            }
        }
        big += over as usize;
        masks += (x.mask != y.mask) as usize;
        if let (Some(p), Some(q)) = (x.albedo, y.albedo) {
            for k in 0..3 {
                alb = alb.max(((p[k] - q[k]).abs() * 255.0).round() as u32);
            }
        }
    }
    let n = va.len().max(1) as f64;
    (max_d, big as f64 / n, masks as f64 / n, ang, alb, spread)
}

fn payload_vs_mirror(label: &str, m: &GridMesh) {
    let p = gpu_pyramid(m);
    let l0 = &p.levels[0];
    let mirror = hitex::cpu::payload::level0(m, &l0.pool);
    let (max_d, big, masks, ang, alb, spr) = agreement(l0, &mirror);
    eprintln!(
        "{label}: level 0 GPU vs mirror over {} voxels: max |Δρ| {max_d}/255, >1 step {:.4}%, \
         mask differs {:.4}%, max normal angle {ang:.2}°, max albedo step {alb}, max spread step {spr}",
        l0.voxels(),
        big * 100.0,
        masks * 100.0
    );
    // Tolerance: ρ = count/256 of 16×16 samples; f32 vs f64 moves a sample only when an edge or
    // the depth bound passes within ~1e-6 voxel of it, so ρ differs by at most one 1/255 step on
    // all but a handful of voxels; masks follow the same samples. Normals: u8 octahedral steps
    // (~0.5°) plus f32 sums.
    assert!(
        big <= 1e-3,
        "{label}: {:.4}% of voxels differ by more than one ρ step",
        big * 100.0
    );
    assert!(max_d <= 8, "{label}: ρ differs by {max_d}/255");
    assert!(
        masks <= 2e-3,
        "{label}: {:.4}% of masks differ",
        masks * 100.0
    );
    assert!(ang <= 2.0, "{label}: normals differ by {ang:.2}°");
    assert!(alb <= 1, "{label}: albedo differs by {alb} steps");
    // The spread: a ratio of f32 fixed-point sums (f64 in the mirror), one u8 step.
    assert!(spr <= 1, "{label}: normal spreads differ by {spr} steps");
    for (k, l) in p.levels.iter().enumerate().skip(1) {
        let child = &p.levels[k - 1];
        let mirror = hitex::cpu::reduce::reduce(child, l.grid());
        let (max_d, big, masks, ang, alb, spr) = agreement(l, &mirror);
        eprintln!(
            "{label}: level {k} GPU vs mirror over {} voxels: max |Δρ| {max_d}/255, >1 step {:.4}%, \
             masks {:.4}%, normal {ang:.2}°, albedo {alb}, spread {spr}",
            l.voxels(),
            big * 100.0,
            masks * 100.0
        );
        // Same inputs (the GPU's level k−1), f32 vs f64 in the union and the normalization:
        // one quantization step at most; masks are integer ORs and must match.
        assert!(
            max_d <= 1 && masks == 0.0 && ang <= 2.0 && alb <= 1 && spr <= 1,
            "{label}: level {k}"
        );
    }
}

#[test]
fn payload_and_reduction_match_mirror() {
    for (name, res) in [
        ("bunny_npm_lowres.obj", 64),
        ("utah_teapot.obj", 64),
        ("bunny_npm_lowres.obj", 128),
    ] {
        let Some(mesh) = shared_mesh(name) else {
            return;
        };
        payload_vs_mirror(
            &format!("{name} @ {res}"),
            &GridMesh::fit(&mesh, res).unwrap(),
        );
    }
}

#[test]
fn albedo_channel_only_when_needed() {
    let bamboo =
        Mesh::load_obj(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/bamboo.obj"))
            .unwrap();
    let m = GridMesh::fit(&bamboo, 96).unwrap();
    payload_vs_mirror("bamboo @ 96 (two materials)", &m);
    assert!(gpu_pyramid(&m).has_albedo());
    let Some(bunny) = shared_mesh("bunny_npm_lowres.obj") else {
        return;
    };
    assert!(!gpu_pyramid(&GridMesh::fit(&bunny, 32).unwrap()).has_albedo());
}

/// Mean, p99 and max |Δρ| between the GPU's ρ and 32×32 rays per voxel face.
fn rho_error(m: &GridMesh) -> (f64, f64, f64) {
    use rayon::prelude::*;
    let p = gpu_pyramid(m);
    let l0 = &p.levels[0];
    let ov = overlaps(m);
    let [dx, dy, _] = m.grid.dims.map(|d| d as u64);
    let vox = voxels(l0);
    let mut err: Vec<f64> = vox
        .par_iter()
        .flat_map_iter(|(x, v)| {
            let key = x[0] as u64 + dx * (x[1] as u64 + dy * x[2] as u64);
            let s = ov.partition_point(|&(k, _)| k < key);
            let tris: Vec<u32> = ov[s..]
                .iter()
                .take_while(|&&(k, _)| k == key)
                .map(|&(_, t)| t)
                .collect();
            (0..3).map(move |a| {
                (v.rho[a] - hitex::report::rays::voxel_coverage(m, &tris, *x, 1.0, a, 32)).abs()
            })
        })
        .collect();
    err.sort_by(f64::total_cmp);
    let mean = err.iter().sum::<f64>() / err.len() as f64;
    (
        mean,
        err[(err.len() as f64 * 0.99) as usize],
        *err.last().unwrap(),
    )
}

#[test]
fn density_matches_ray_measured_coverage() {
    for name in ["bunny_npm_lowres.obj", "utah_teapot.obj"] {
        let Some(mesh) = shared_mesh(name) else {
            return;
        };
        for res in [64, 256] {
            let (mean, p99, max) = rho_error(&GridMesh::fit(&mesh, res).unwrap());
            eprintln!(
                "{name} @ {res}: |Δρ| vs 32×32 rays: mean {mean:.4}, p99 {p99:.4}, max {max:.4}"
            );
            assert!(mean <= 0.03, "{name} @ {res}: mean |Δρ| {mean}");
        }
    }
}

#[test]
fn reduced_occupancy_equals_coarser_voxelization() {
    for name in ["bunny_npm_lowres.obj", "utah_teapot.obj"] {
        let Some(mesh) = shared_mesh(name) else {
            return;
        };
        let m0 = GridMesh::fit(&mesh, 128).unwrap();
        let p = gpu_pyramid(&m0);
        for k in 1..=3u32 {
            let g = m0.grid.level(k);
            let mk = GridMesh::new(&mesh, Grid::explicit(g.origin, g.h, g.dims).unwrap()).unwrap();
            let reduced = &p.levels[k as usize].pool;
            let direct = mirror_voxelize(&mk);
            let ties = compare_with_ties(&mk, reduced, &direct, TIE_EPS)
                .unwrap_or_else(|e| panic!("{name} level {k}: {e}"));
            eprintln!(
                "{name} level {k}: {} voxels, OR-reduction = voxelization at 2^k·h ({} near ties)",
                reduced.voxel_count(),
                ties.len()
            );
        }
    }
}

#[test]
fn one_voxel_wall_stays_opaque_at_every_level() {
    let (m, lo, hi) = crate::common::wall_slab();
    let p = gpu_pyramid(&m);
    let l0 = &p.levels[0];
    for (k, l) in p.levels.iter().enumerate() {
        let s = (1u64 << k) as f64;
        let (mut n, mut min_rho) = (0, 1.0f64);
        for (x, v) in voxels(l) {
            let inside = (0..2).all(|a| x[a] as f64 * s >= lo[a] && (x[a] + 1) as f64 * s <= hi[a]);
            if inside {
                n += 1;
                min_rho = min_rho.min(v.rho[2]);
            }
        }
        // The isotropic, averaged density of voxel cone tracers: level-0 opacity max(ρ) averaged
        // over the 2^k cube, empty voxels counting 0.
        let side = 1i64 << k;
        let iso = {
            let opaque: std::collections::HashMap<[i64; 3], f64> = voxels(l0)
                .into_iter()
                .map(|(x, v)| (x, v.rho[0].max(v.rho[1]).max(v.rho[2])))
                .collect();
            let c = [32 / side, 32 / side, 20 / side];
            let mut sum = 0.0;
            for dz in 0..side {
                for dy in 0..side {
                    for dx in 0..side {
                        sum += opaque
                            .get(&[c[0] * side + dx, c[1] * side + dy, c[2] * side + dz])
                            .unwrap_or(&0.0);
                    }
                }
            }
            sum / (side * side * side) as f64
        };
        eprintln!("slab level {k}: {n} voxels inside the projection, min ρz {min_rho:.4}; isotropic average {iso:.4}");
        if n > 0 {
            assert!(min_rho >= 0.999, "level {k}: ρz {min_rho} < 0.999");
        }
        if k <= 3 {
            assert!(
                n > 0,
                "level {k} has no voxel wholly inside the slab's projection"
            );
        }
    }
}

#[test]
fn two_builds_give_identical_pyramids() {
    let Some(mesh) = shared_mesh("utah_teapot.obj") else {
        return;
    };
    let m = GridMesh::fit(&mesh, 96).unwrap();
    assert_eq!(gpu_pyramid(&m), gpu_pyramid(&m));
}

#[test]
fn saved_pyramid_round_trips_through_the_gpu() {
    let Some(mesh) = shared_mesh("bunny_npm_lowres.obj") else {
        return;
    };
    let p = gpu_pyramid(&GridMesh::fit(&mesh, 64).unwrap());
    let q = hitex::texture::htex::decode("b.htex", &hitex::texture::htex::encode(&p)).unwrap();
    assert_eq!(p, q);
    let g = gpu();
    assert_eq!(q.upload(&g.ctx).unwrap().download(&g.ctx).unwrap(), p);
}

/// The surface slab (payload word 5) bounds every piece of surface inside its voxel at every
/// level, along the voxel's own stored normal: the cone march skips a voxel's side density for a
/// beam that passes beside its slab, so a slab too thin would open holes. At level 0 it is also
/// tight: a few u8 steps wider than the exact extent of the clipped triangles.
#[test]
fn slab_bounds_the_surface_at_every_level() {
    for (name, res) in [("bunny_npm_lowres.obj", 64), ("utah_teapot.obj", 64)] {
        let Some(mesh) = shared_mesh(name) else {
            return;
        };
        let m = GridMesh::fit(&mesh, res).unwrap();
        let p = gpu_pyramid(&m);
        let pairs = overlaps(&m);
        let dx = m.grid.dims.map(|d| d as u64);
        let step = 2.0 / 255.0;
        for (k, level) in p.levels.iter().enumerate() {
            let map: std::collections::HashMap<[i64; 3], Voxel> =
                voxels(level).into_iter().collect();
            let scale = (1u64 << k) as f64;
            let (mut worst, mut loose, mut count) = (0f64, 0usize, 0usize);
            let mut exact: std::collections::HashMap<[i64; 3], [f64; 2]> = Default::default();
            for &(lin, t) in &pairs {
                let x0 =
                    [lin % dx[0], (lin / dx[0]) % dx[1], lin / (dx[0] * dx[1])].map(|c| c as i64);
                let xk = x0.map(|c| c >> k);
                let v = &map[&xk];
                let n = v.normal[v.slab_axis()];
                // The piece in level-0 voxel x0, measured in level-k voxel xk's frame:
                // n·(q_k − ½) = (n / 2^k)·(q_0 − ½) + n·((x0 − 2^k·xk + ½) / 2^k − ½).
                let local = m
                    .triangle(t as usize)
                    .map(|q| [0, 1, 2].map(|a| q[a] - x0[a] as f64));
                let nk = n.map(|c| c / scale);
                let off: f64 = (0..3)
                    .map(|a| n[a] * (((x0[a] - (xk[a] << k)) as f64 + 0.5) / scale - 0.5))
                    .sum();
                let Some(e) = hitex::model::slab::clipped_extent(local, nk) else {
                    continue;
                };
                let e = [e[0] + off, e[1] + off];
                worst = worst.max(v.slab[0] - e[0]).max(e[1] - v.slab[1]);
                let x = exact.entry(xk).or_insert(e);
                *x = [x[0].min(e[0]), x[1].max(e[1])];
            }
            if k == 0 {
                for (x, e) in &exact {
                    let v = &map[x];
                    count += 1;
                    loose += ((v.slab[1] - v.slab[0]) > (e[1] - e[0]) + 3.0 * step) as usize;
                }
            }
            eprintln!(
                "{name} @ {res} level {k}: slab misses a piece by at most {worst:.5} voxel; \
                 level-0 slabs more than 3 steps loose: {loose} of {count}"
            );
            // f32 clipping on the GPU against f64 here: well inside one u8 step.
            assert!(
                worst <= 1.0e-3,
                "{name} level {k}: a piece lies {worst} outside its slab"
            );
            assert!(
                loose as f64 <= 0.01 * count as f64,
                "{name}: {loose} of {count} level-0 slabs loose"
            );
        }
    }
}

/// The normals' spread (payload word 6): a sheet folded every voxel into ±45° slopes holds, in
/// each voxel, normals (∓1, 1, 0)/√2 in equal parts, whose mean along y has length cos 45°; a
/// flat sheet beside it has one normal. At every level, from the triangles (level 0) and from the
/// children's mean normals (above); the GPU's against the mirror's is checked above.
#[test]
fn normal_spread_tells_a_folded_sheet_from_a_flat_one() {
    let (mut p, mut t) = (Vec::new(), Vec::new());
    let mut strip = |a: [f64; 3], b: [f64; 3]| {
        let i = p.len() as u32;
        p.extend([a, b, [b[0], b[1], 30.0], [a[0], a[1], 30.0]]);
        t.extend([[i, i + 1, i + 2], [i, i + 2, i + 3]]);
    };
    for x in 2..30 {
        let x = x as f64;
        // Folded: up and down within one voxel layer (y in [8.25, 8.75]); flat at y = 20.5.
        strip([x, 8.25, 2.0], [x + 0.5, 8.75, 2.0]);
        strip([x + 0.5, 8.75, 2.0], [x + 1.0, 8.25, 2.0]);
        strip([x, 20.5, 2.0], [x + 1.0, 20.5, 2.0]);
    }
    let mesh = Mesh::from_triangles("folded and flat", p, t);
    let grid = GridMesh::new(&mesh, Grid::explicit([0.0; 3], 1.0, [32; 3]).unwrap()).unwrap();
    let pyr = gpu_pyramid(&grid);
    for (k, l) in pyr.levels.iter().enumerate().take(4) {
        let (mut folded, mut flat) = (Vec::new(), Vec::new());
        for (x, v) in voxels(l) {
            if v.rho[1] < 0.5 {
                continue;
            }
            let y = (x[1] as f64 + 0.5) * (1 << k) as f64;
            if y < 14.0 { &mut folded } else { &mut flat }.push(v.spread[1]);
        }
        let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len().max(1) as f64;
        let lowest = flat.iter().cloned().fold(1.0, f64::min);
        eprintln!(
            "level {k}: folded spread {:.3} over {} voxels, flat min {lowest:.3} over {}",
            mean(&folded),
            folded.len(),
            flat.len()
        );
        assert!(
            !folded.is_empty() && !flat.is_empty(),
            "level {k}: no voxels"
        );
        assert!(
            (mean(&folded) - std::f64::consts::FRAC_1_SQRT_2).abs() <= 0.02,
            "level {k}: folded sheet spread {:.3}, expected 0.707",
            mean(&folded)
        );
        assert!(lowest >= 0.99, "level {k}: flat sheet spread {lowest:.3}");
    }
}

/// The payload pass in several windows of slots (its scratch bounded by the binding size; here
/// capped so the bamboo takes at least three) gives the pyramid of one window: each window walks
/// only its own bricks' pairs.
#[test]
fn payload_windows_give_the_same_pyramid() {
    let mesh = Mesh::load_obj(std::path::Path::new("assets/bamboo.obj")).unwrap();
    let m = GridMesh::fit(&mesh, 288).unwrap();
    let one = gpu_pyramid(&m);
    let mut g = gpu();
    let single = hitex::texture::pyramid::build(&g.ctx, &g.pipes, &m).unwrap();
    assert!(
        !walked_the_pairs(&single),
        "one window must use the recorded overlaps"
    );
    let voxels = one.levels[0].voxels() as u64;
    // 2.4 MB: three windows, and more overlaps than one binding's list holds (each window walks
    // its own pairs); 4 MB: two windows, each taking its range of the regrouped list.
    for (cap, walks, windows) in [(2_400_000u64, true, 3), (4_000_000, false, 2)] {
        let per_window = cap / (hitex::texture::format::COVERAGE_WORDS * 4);
        assert!(
            voxels > (windows - 1) * per_window,
            "{voxels} voxels: fewer than {windows} windows at {cap}"
        );
        g.ctx.set_binding_cap(Some(cap)).unwrap();
        let built = hitex::texture::pyramid::build(&g.ctx, &g.pipes, &m);
        g.ctx.set_binding_cap(None).unwrap();
        let built = built.unwrap();
        assert_eq!(walked_the_pairs(&built), walks, "windows of {cap} B");
        let regrouped = built
            .gpu_ms
            .iter()
            .any(|(k, _)| k.ends_with("scatter_hits"));
        assert_eq!(regrouped, !walks, "windows of {cap} B");
        let many = built.download(&g.ctx).unwrap();
        assert!(one == many, "windows of {cap} B changed the pyramid");
    }
}

/// The buffers the build makes without wgpu's zero fill (`GpuContext::storage_written`: the
/// overlap lists, the payload's scratch, the word ranks, every level's payload) are written
/// before they are read: filled with a non-zero pattern first, the pyramid is the same, in one
/// window from the recorded list, in windows from the regrouped list and in walked windows.
#[test]
fn buffers_made_without_zeros_are_written_before_they_are_read() {
    let mesh = Mesh::load_obj(std::path::Path::new("assets/bamboo.obj")).unwrap();
    let m = GridMesh::fit(&mesh, 288).unwrap();
    let one = gpu_pyramid(&m);
    let mut g = gpu();
    for cap in [None, Some(2_400_000u64), Some(4_000_000)] {
        g.ctx.set_binding_cap(cap).unwrap();
        g.ctx.set_poison_written(true);
        let built = hitex::texture::pyramid::build(&g.ctx, &g.pipes, &m);
        g.ctx.set_poison_written(false);
        g.ctx.set_binding_cap(None).unwrap();
        let poisoned = built.unwrap().download(&g.ctx).unwrap();
        assert!(
            one == poisoned,
            "a pattern in unwritten memory changed the pyramid ({cap:?})"
        );
    }
}

/// Whether the payload stage walked the triangle×brick pairs itself (its pass list says so).
fn walked_the_pairs(p: &hitex::texture::pyramid::GpuPyramid) -> bool {
    let has = |n: &str| p.gpu_ms.iter().any(|(k, _)| k.ends_with(n));
    assert!(has("payload_raster"), "no pass times: {:?}", p.gpu_ms);
    has("payload_pairs")
}

/// Large triangles overlap more voxels per pair than the voxelization's overlap list is sized
/// for: the payload stage then walks the pairs itself, and the payload still matches the mirror.
#[test]
fn overlaps_past_the_recorded_list_are_walked_again() {
    let b = crate::common::box_mesh([0.1, 0.2, 0.3], [7.9, 6.1, 5.3]);
    let m = GridMesh::fit(&b, 64).unwrap();
    let g = gpu();
    let p = hitex::texture::pyramid::build(&g.ctx, &g.pipes, &m).unwrap();
    assert!(
        walked_the_pairs(&p),
        "12 triangles over a 64³ grid overflow 16 overlaps a pair"
    );
    drop(g);
    payload_vs_mirror("box @ 64", &m);
}
