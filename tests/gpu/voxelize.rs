//! GPU voxelization against its CPU mirror and against exact counts.

use crate::{gpu, shared_mesh};
use hitex::cpu::voxelize::{ambiguous_voxels, compare_with_ties, voxelize as mirror, TIE_EPS};
use hitex::texture::brick_pool::BrickPool;
use hitex::texture::grid::{Grid, GridMesh};
use hitex::texture::mesh::Mesh;

fn gpu_pool(m: &GridMesh) -> BrickPool {
    let g = gpu();
    let mut prof = hitex::gpu::context::Profiler::new(&g.ctx, 0);
    let vox =
        hitex::build::voxelize::voxelize(&g.ctx, &g.pipes, m, &mut prof).expect("GPU voxelization");
    vox.level.download(&g.ctx).expect("download").pool
}

/// GPU vs mirror with the near-tie rule; also checks the pool's own structure (only bricks with
/// surface allocated, slots in brick order). Returns the GPU pool.
fn check_against_mirror(label: &str, m: &GridMesh) -> BrickPool {
    let g = gpu_pool(m);
    let c = mirror(m);
    assert_eq!(
        g,
        BrickPool::from_voxels(m.grid, &g.voxels()),
        "{label}: GPU pool is not canonical (empty bricks or slots out of brick order)"
    );
    let ties = compare_with_ties(m, &g, &c, TIE_EPS).unwrap_or_else(|e| panic!("{label}: {e}"));
    eprintln!(
        "{label}: dims {:?}, GPU {} voxels / {} bricks, mirror {} voxels, {} near-tie voxels{}",
        m.grid.dims,
        g.voxel_count(),
        g.bricks(),
        c.voxel_count(),
        ties.len(),
        if ties.is_empty() {
            String::new()
        } else {
            format!(": {ties:?}")
        }
    );
    assert!(c.voxel_count() > 0, "{label}: nothing voxelized");
    g
}

fn shared_case(name: &str, res: u32) {
    let Some(mesh) = shared_mesh(name) else {
        return;
    };
    let m = GridMesh::fit(&mesh, res).unwrap();
    check_against_mirror(&format!("{name} @ {res}"), &m);
}

#[test]
fn bunny_lowres_64_and_128() {
    shared_case("bunny_npm_lowres.obj", 64);
    shared_case("bunny_npm_lowres.obj", 128);
}

#[test]
fn utah_teapot_128() {
    shared_case("utah_teapot.obj", 128);
}

#[test]
fn thingi_slivers_128() {
    shared_case("thingi1514499_slivers.obj", 128);
}

#[test]
fn zurich_huge_offsets_128() {
    shared_case("zurich_city_lod2.obj", 128);
}

#[test]
fn zurich_exact_count_at_1024() {
    let Some(mesh) = shared_mesh("zurich_city_lod2.obj") else {
        return;
    };
    let m = GridMesh::fit(&mesh, 1024).unwrap();
    let g = check_against_mirror("zurich @ 1024", &m);
    // f64 parsing and an f64 grid conversion give 864; f32 parsing gives 867, f32 conversion 868.
    assert_eq!(mirror(&m).voxel_count(), 864);
    assert_eq!(g.voxel_count(), 864);
}

fn tri_mesh(name: &str, p: Vec<[f64; 3]>, t: Vec<[u32; 3]>) -> Mesh {
    Mesh::from_triangles(name, p, t)
}

fn unit_grid(n: u32) -> Grid {
    Grid::explicit([0.0; 3], 1.0, [n; 3]).unwrap()
}

#[test]
fn one_triangle_spanning_the_grid() {
    // General position, and one through lattice points (exact ties everywhere, which are allowed).
    for (label, p) in [
        (
            "general",
            vec![[0.3, 0.2, 0.1], [127.7, 5.3, 64.2], [10.1, 127.9, 127.6]],
        ),
        (
            "lattice",
            vec![[0.0, 0.0, 0.0], [128.0, 0.0, 64.0], [0.0, 128.0, 128.0]],
        ),
    ] {
        let m = GridMesh::new(&tri_mesh(label, p, vec![[0, 1, 2]]), unit_grid(128)).unwrap();
        let g = check_against_mirror(&format!("spanning triangle ({label})"), &m);
        assert!(
            g.voxel_count() > 128 * 128,
            "a grid-spanning triangle fills a slab of voxels"
        );
    }
}

#[test]
fn ten_thousand_tiny_triangles_in_one_voxel() {
    let mut rng = 12345u64;
    let mut next = || {
        rng = rng
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut p = Vec::new();
    let mut t = Vec::new();
    for i in 0..10_000u32 {
        for _ in 0..3 {
            p.push([5.1 + 0.8 * next(), 6.1 + 0.8 * next(), 7.1 + 0.8 * next()]);
        }
        t.push([3 * i, 3 * i + 1, 3 * i + 2]);
    }
    let m = GridMesh::new(&tri_mesh("specks", p, t), unit_grid(16)).unwrap();
    let g = check_against_mirror("10^4 triangles in one voxel", &m);
    assert_eq!(g.voxels(), vec![5 + 16 * (6 + 16 * 7)]);
}

#[test]
fn zero_area_and_collinear_triangles_are_dropped() {
    let p = vec![
        [1.5, 1.5, 1.5],
        [1.5, 1.5, 1.5],
        [4.5, 2.5, 3.5],
        [1.0, 1.0, 1.0],
        [2.0, 2.0, 2.0],
        [3.0, 3.0, 3.0],
        // nearly collinear: not degenerate on the GPU's vertices (1e-9 would round away in the
        // f32 fraction and count as degenerate), so voxelized as a thin sliver
        [1.25, 2.25, 3.25],
        [9.25, 2.25, 3.25],
        [5.25, 2.25 + 1e-5, 3.25],
    ];
    let t = vec![[0, 1, 2], [3, 4, 5], [0, 0, 0], [6, 7, 8]];
    let m = GridMesh::new(&tri_mesh("degenerate", p, t), unit_grid(16)).unwrap();
    assert_eq!(m.degenerate, 3);
    assert_eq!(m.triangles.len(), 1);
    let g = check_against_mirror("zero-area and collinear", &m);
    assert_eq!(
        g.voxel_count(),
        9,
        "the sliver runs through voxels x = 1..=9"
    );
}

/// An axis-aligned cube s voxels wide with its corner at `lo`.
fn cube(lo: [f64; 3], s: f64) -> Mesh {
    crate::common::box_mesh(lo, lo.map(|c| c + s))
}

#[test]
fn grid_aligned_cube_exact_count() {
    for s in [1u32, 2, 3, 10] {
        let m = GridMesh::new(&cube([4.0; 3], s as f64), unit_grid(24)).unwrap();
        let g = gpu_pool(&m);
        let s = s as i64;
        let expect = ((s + 2).pow(3) - (s - 2).max(0).pow(3)) as u64;
        assert_eq!(mirror(&m).voxel_count(), expect, "mirror, cube {s}");
        assert_eq!(g.voxel_count(), expect, "GPU, cube {s}");
        assert_eq!(g, mirror(&m), "GPU pool, cube {s}");
    }
}

#[test]
fn stanford_bunny_external_counts() {
    let Some(mesh) = shared_mesh("stanford_bunny.obj") else {
        return;
    };
    let (lo, hi) = mesh.bbox().unwrap();
    let longest = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max);
    for (n, expect) in [
        (64u32, 13_977u64),
        (128, 56_077),
        (256, 224_717),
        (512, 898_102),
    ] {
        let grid = Grid::explicit(lo, longest / n as f64, [n; 3]).unwrap();
        let m = GridMesh::new(&mesh, grid).unwrap();
        let g = check_against_mirror(&format!("stanford bunny explicit {n}"), &m);
        let amb = ambiguous_voxels(&m, TIE_EPS);
        let c = mirror(&m).voxel_count();
        eprintln!(
            "bunny {n}: expected {expect}, mirror {c}, GPU {}, ambiguous {amb:?}",
            g.voxel_count()
        );
        for got in [c, g.voxel_count()] {
            assert!(
                got.abs_diff(expect) <= amb.len() as u64,
                "bunny at {n}: {got} voxels, independent voxelizer says {expect}, only {} ambiguous",
                amb.len()
            );
        }
    }
}

#[test]
fn two_builds_are_byte_identical() {
    let Some(mesh) = shared_mesh("bunny_npm_lowres.obj") else {
        return;
    };
    let m = GridMesh::fit(&mesh, 128).unwrap();
    assert_eq!(gpu_pool(&m), gpu_pool(&m));
}

#[test]
fn grid_over_device_limits_is_a_clear_error() {
    let m = GridMesh::new(
        &cube([4.0; 3], 10.0),
        Grid::explicit([0.0; 3], 1.0, [8192; 3]).unwrap(),
    )
    .unwrap();
    let g = gpu();
    let mut prof = hitex::gpu::context::Profiler::new(&g.ctx, 0);
    let err = match hitex::build::voxelize::voxelize(&g.ctx, &g.pipes, &m, &mut prof) {
        Ok(_) => panic!("an 8192³ grid must exceed lavapipe's 128 MiB binding"),
        Err(e @ hitex::error::Error::DoesNotFit { .. }) => e.to_string(),
        Err(e) => panic!("wrong error: {e}"),
    };
    assert!(
        err.contains("the brick index of a [8192, 8192, 8192] grid")
            && err.contains("4096 MiB")
            && err.contains("limit of 128 MiB"),
        "{err}"
    );
    // From a mesh and a resolution, the largest that fits is named (`tests/gpu/fit.rs`, `cli.rs`).
}

/// Offset and scale invariance (issue "Numerical stability"): Zürich as it comes (447 km from the
/// origin), moved to the origin in f64, and scaled by 10⁻⁶ give the same occupancy at 1024³ and
/// the same image (cone march, 64², camera framed on each bounding box).
#[test]
fn zurich_offset_and_scale_invariance() {
    let Some(mesh) = shared_mesh("zurich_city_lod2.obj") else {
        return;
    };
    let (lo, _) = mesh.bbox().unwrap();
    let mut moved = mesh.clone();
    for p in &mut moved.positions {
        *p = [0, 1, 2].map(|a| p[a] - lo[a]);
    }
    let mut scaled = mesh.clone();
    for p in &mut scaled.positions {
        *p = p.map(|c| c * 1e-6);
    }
    let base = GridMesh::fit(&mesh, 1024).unwrap();
    let pool = gpu_pool(&base);
    let image = |m: &Mesh, gm: &GridMesh| {
        let p = crate::pyramid::gpu_pyramid(gm);
        let (l, h) = m.bbox().unwrap();
        let cam = hitex::render::camera::Camera::default_for(l, h, false, 40.0, 64, 64);
        crate::render::gpu_render(&p, &crate::render::settings(cam))
    };
    let img = image(&mesh, &base);
    for (label, m) in [("moved to the origin", &moved), ("scaled by 1e-6", &scaled)] {
        let gm = GridMesh::fit(m, 1024).unwrap();
        let other = gpu_pool(&gm);
        assert_eq!(other.grid.dims, pool.grid.dims, "{label}");
        assert_eq!(other.voxels(), pool.voxels(), "{label}: occupancy differs");
        let oi = image(m, &gm);
        let max = img
            .iter()
            .zip(&oi)
            .flat_map(|(a, b)| (0..4).map(move |c| (a[c] - b[c]).abs()))
            .fold(0.0f32, f32::max);
        eprintln!(
            "zurich {label}: {} voxels identical, image max |Δ| {max:.2e}",
            other.voxel_count()
        );
        assert!(max <= 1e-3, "{label}: image differs by {max}");
    }
}

/// A lost device (here destroyed on purpose) turns the next GPU work into a clear error.
#[test]
fn a_lost_device_is_a_clear_error() {
    let ctx = hitex::gpu::context::GpuContext::new().unwrap();
    let pipes = hitex::build::pipelines::Pipelines::new(&ctx).unwrap();
    let m = GridMesh::new(
        &tri_mesh(
            "t",
            vec![[1.0, 1.0, 1.0], [9.0, 2.0, 3.0], [2.0, 9.0, 5.0]],
            vec![[0, 1, 2]],
        ),
        unit_grid(16),
    )
    .unwrap();
    ctx.device.destroy();
    let _ = ctx.wait();
    let e = match hitex::texture::pyramid::build(&ctx, &pipes, &m) {
        Ok(_) => panic!("built a pyramid on a destroyed device"),
        Err(e) => format!("{e:#}"),
    };
    assert!(e.contains("device lost"), "{e}");
}
