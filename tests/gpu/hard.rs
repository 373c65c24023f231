//! DESIGN "Hard cases", end to end: each geometric hard case is built into a pyramid and rendered
//! by all three renderers from the hard views (exactly along each axis, parallel to faces, inside
//! the grid, inside a voxel, grazing), with and without shadows. Every image must be finite with
//! alpha in [0, 1]; bad input must be a clear error. (The voxelizer's own checks on these cases —
//! exact counts, GPU = mirror — live in `voxelize.rs`.)

use crate::common::{box_mesh, merge, quad, sphere};
use crate::pyramid::gpu_pyramid;
use crate::raster::raster_render;
use crate::render::{gpu_render, settings};
use glam::DVec3;
use hitex::render::camera::Camera;
use hitex::render::march_layout::Settings;
use hitex::texture::grid::{Grid, GridMesh};
use hitex::texture::mesh::Mesh;

fn finite(what: &str, img: &[[f32; 4]]) {
    for (i, p) in img.iter().enumerate() {
        assert!(p.iter().all(|c| c.is_finite()), "{what}: pixel {i} {p:?}");
        assert!(
            (-1e-6..=1.0 + 1e-6).contains(&p[3]),
            "{what}: pixel {i} alpha {}",
            p[3]
        );
    }
}

/// The hard cases, each with the grid it is built on (explicit where the case is about the grid).
fn cases() -> Vec<(&'static str, GridMesh)> {
    let unit16 = || Grid::explicit([0.0; 3], 1.0, [16; 3]).unwrap();
    let on_grid = |m: &Mesh| GridMesh::new(m, unit16()).unwrap();
    let fit = |m: &Mesh, n| GridMesh::fit(m, n).unwrap();
    // Triangles lying exactly in a voxel face plane, along a voxel edge, and through a corner.
    let faces = merge(&[
        quad(
            [2.0, 2.0, 4.0],
            [12.0, 2.0, 4.0],
            [12.0, 12.0, 4.0],
            [2.0, 12.0, 4.0],
        ),
        Mesh::from_triangles(
            "edge",
            vec![[2.0, 8.0, 8.0], [12.0, 8.0, 8.0], [7.0, 8.0, 13.0]],
            vec![[0, 1, 2]],
        ),
        Mesh::from_triangles(
            "corner",
            vec![[10.0, 10.0, 10.0], [13.0, 10.0, 11.0], [10.0, 13.0, 12.0]],
            vec![[0, 1, 2]],
        ),
    ]);
    // Zero-area and collinear triangles beside one real one.
    let degenerate = Mesh::from_triangles(
        "degenerate",
        vec![
            [1.0, 1.0, 1.0],
            [1.0, 1.0, 1.0],
            [5.0, 5.0, 5.0],
            [2.0, 2.0, 2.0],
            [3.0, 3.0, 3.0],
            [1.0, 9.0, 3.0],
            [9.0, 2.0, 3.0],
        ],
        vec![[0, 1, 2], [0, 3, 4], [0, 5, 6]],
    );
    // A sliver of aspect ratio 10⁶.
    let sliver = Mesh::from_triangles(
        "sliver",
        vec![[0.5, 0.5, 0.5], [15.5, 0.5, 15.5], [8.0, 0.5 + 1.5e-5, 8.0]],
        vec![[0, 1, 2]],
    );
    // One triangle spanning the whole grid.
    let span = Mesh::from_triangles(
        "span",
        vec![[0.0, 0.0, 0.0], [16.0, 0.0, 16.0], [0.0, 16.0, 16.0]],
        vec![[0, 1, 2]],
    );
    // 10⁴ triangles inside one voxel.
    let mut crowd = Mesh::from_triangles("crowd", Vec::new(), Vec::new());
    let mut rng = hitex::gen::rng::SplitMix64(3);
    for _ in 0..10_000 {
        let b = crowd.positions.len() as u32;
        for _ in 0..3 {
            let p = [0, 1, 2].map(|_| 7.1 + 0.8 * rng.unit());
            crowd.positions.push(p);
        }
        crowd.triangles.push([b, b + 1, b + 2]);
        crowd.face_albedo.push(hitex::texture::mesh::DEFAULT_ALBEDO);
    }
    // Far from the origin, and tiny.
    let mut offset = sphere([0.0; 3], 1.0, 24, 12);
    for p in &mut offset.positions {
        *p = p.map(|c| c + 1e6);
    }
    let mut tiny = sphere([0.0; 3], 1.0, 24, 12);
    for p in &mut tiny.positions {
        *p = p.map(|c| c * 1e-6);
    }
    let one = Mesh::from_triangles(
        "one",
        vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        vec![[0, 1, 2]],
    );
    vec![
        ("on voxel faces, edges, corners", on_grid(&faces)),
        ("grid-aligned cube", on_grid(&box_mesh([4.0; 3], [12.0; 3]))),
        ("zero-area and collinear", on_grid(&degenerate)),
        ("sliver 1e6", on_grid(&sliver)),
        ("one triangle spanning the grid", on_grid(&span)),
        ("1e4 triangles in one voxel", on_grid(&crowd)),
        ("offset by 1e6", fit(&offset, 32)),
        ("scaled by 1e-6", fit(&tiny, 32)),
        ("one triangle", fit(&one, 16)),
    ]
}

/// The hard views of a grid: along each axis exactly (odd image size, so the centre ray is exact),
/// parallel to the faces of the voxels, inside the grid, at a voxel centre, grazing.
fn views(m: &GridMesh) -> Vec<Camera> {
    let g = m.grid;
    let size = [0, 1, 2].map(|a| g.dims[a] as f64 * g.h);
    let lo = DVec3::from(g.origin);
    let c = lo + DVec3::from(size) * 0.5;
    let r = DVec3::from(size).length();
    let base = Camera {
        eye: c + DVec3::Z * 2.0 * r,
        target: c,
        up: DVec3::Y,
        fov_y: 40.0,
        width: 33,
        height: 33,
    };
    let mut v = Vec::new();
    for (a, up) in [
        (DVec3::X, DVec3::Y),
        (DVec3::Y, DVec3::Z),
        (DVec3::Z, DVec3::Y),
    ] {
        for s in [1.0, -1.0] {
            v.push(Camera {
                eye: c + a * s * 2.0 * r,
                target: c,
                up,
                ..base
            });
        }
    }
    // In the plane of a voxel face (z = origin + 4h), looking along x.
    let face = lo + DVec3::new(-r, 0.5 * size[1], 4.0 * g.h);
    v.push(Camera {
        eye: face,
        target: face + DVec3::X,
        ..base
    });
    // Inside the grid, and at a voxel centre.
    v.push(Camera {
        eye: c + DVec3::new(0.1, 0.2, 0.3) * g.h,
        target: c + DVec3::X,
        ..base
    });
    let centre = lo + DVec3::splat(4.5 * g.h);
    v.push(Camera {
        eye: centre,
        target: centre + DVec3::new(1.0, 0.5, 0.25),
        ..base
    });
    // Grazing along the bottom of the grid.
    v.push(Camera {
        eye: lo + DVec3::new(0.5 * size[0], 1e-9 * r, -r),
        target: lo + DVec3::new(0.5 * size[0], 0.0, size[2]),
        ..base
    });
    v
}

#[test]
fn every_hard_case_renders_finite_images() {
    for (name, m) in cases() {
        let p = gpu_pyramid(&m);
        let mesh = grid_space_mesh(&m);
        for (i, cam) in views(&m).into_iter().enumerate() {
            for shadows in [false, true] {
                let what = format!("{name}, view {i}, shadows {shadows}");
                let s = Settings {
                    light: hitex::render::light::Light::shadows(shadows),
                    ..settings(cam)
                };
                finite(&format!("cone: {what}"), &gpu_render(&p, &s));
                for level in (0..p.levels.len() as u32).filter(|_| !shadows) {
                    let s = Settings {
                        level: Some(level),
                        ..s
                    };
                    finite(&format!("cone level {level}: {what}"), &gpu_render(&p, &s));
                }
                finite(
                    &format!("raster: {what}"),
                    &raster_render(&mesh, &cam, shadows, 4),
                );
                let sh = hitex::render::reference::Shading {
                    light: hitex::render::light::Light::shadows(shadows),
                    samples: 2,
                };
                finite(
                    &format!("reference: {what}"),
                    &hitex::render::reference::render(&mesh, &cam, &sh),
                );
            }
        }
    }
}

/// The mesh the GPU got, back in world units (what raster and reference draw).
fn grid_space_mesh(m: &GridMesh) -> Mesh {
    let g = m.grid;
    let positions: Vec<[f64; 3]> = m
        .triangles
        .iter()
        .flat_map(|t| t.map(|v| m.vertices[v as usize]))
        .map(|v| [0, 1, 2].map(|a| g.origin[a] + (v.cell[a] as f64 + v.frac[a] as f64) * g.h))
        .collect();
    let tris = (0..m.triangles.len() as u32)
        .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
        .collect();
    Mesh::from_triangles("grid", positions, tris)
}

#[test]
fn bad_meshes_are_clear_errors() {
    let empty = Mesh::from_triangles("empty.obj", Vec::new(), Vec::new());
    let e = GridMesh::fit(&empty, 32).unwrap_err().to_string();
    assert!(e.contains("empty.obj"), "{e}");
    let nan = Mesh::from_triangles(
        "nan.obj",
        vec![[0.0, 0.0, 0.0], [f64::NAN, 0.0, 0.0], [0.0, 1.0, 0.0]],
        vec![[0, 1, 2]],
    );
    assert!(nan.validate().is_err());
    let inf = Mesh::from_triangles(
        "inf.obj",
        vec![[0.0, 0.0, 0.0], [f64::INFINITY, 0.0, 0.0], [0.0, 1.0, 0.0]],
        vec![[0, 1, 2]],
    );
    assert!(inf.validate().is_err());
    let oob = Mesh::from_triangles("oob.obj", vec![[0.0; 3]; 3], vec![[0, 1, 7]]);
    let e = oob.validate().unwrap_err().to_string();
    assert!(e.contains("oob.obj"), "{e}");
}

/// Issue "Foliage-accurate aggregates", bad input: near-degenerate triangles (area 10⁻¹² voxel²,
/// aspect 10⁶) and 10⁶ slivers (aspect 10⁶) inside partly covered cells. A plane covers the
/// left half of a row of cells; the slivers and the near-degenerate triangles lie in those same
/// cells and add almost no area. Every level must keep the plane's coverage and orientation —
/// finite, in [0, 1], the normal still the plane's — and render finite images: a NaN or an
/// overflow from a sliver's normal or area would poison the sums it joins.
#[test]
fn slivers_and_near_degenerate_triangles_keep_coverage_at_every_level() {
    use crate::pyramid::voxels;
    let mut rng = hitex::gen::rng::SplitMix64(16);
    let mut pos: Vec<[f64; 3]> = Vec::new();
    let mut tris: Vec<[u32; 3]> = Vec::new();
    let mut push = |pos: &mut Vec<[f64; 3]>, t: [[f64; 3]; 3]| {
        let b = pos.len() as u32;
        pos.extend(t);
        tris.push([b, b + 1, b + 2]);
    };
    // The plane z = 8.25 over x ∈ [4, 8.5], y ∈ [4, 12]: cells x = 8 are half covered.
    let (z, x1) = (8.25, 8.5);
    push(&mut pos, [[4.0, 4.0, z], [x1, 4.0, z], [x1, 12.0, z]]);
    push(&mut pos, [[4.0, 4.0, z], [x1, 12.0, z], [4.0, 12.0, z]]);
    // 10⁶ slivers in the half-covered cells (8, 4..12, 8): length up to 0.4, width 10⁻⁶ of it.
    let slivers = 1_000_000;
    for i in 0..slivers {
        let y0 = 4.0 + (i % 8) as f64;
        let p0 = [
            8.05 + 0.4 * rng.unit(),
            y0 + 0.05 + 0.5 * rng.unit(),
            8.05 + 0.5 * rng.unit(),
        ];
        let dir = [rng.unit() - 0.5, rng.unit() - 0.5, rng.unit() - 0.5];
        let len = 0.4 * rng.unit() / (dir.iter().map(|c| c * c).sum::<f64>().sqrt() + 1e-9);
        let p1 = [0, 1, 2].map(|a| p0[a] + dir[a] * len);
        let w = 1e-6 * len;
        let p2 = [0, 1, 2].map(|a| 0.5 * (p0[a] + p1[a]) + if a == 0 { w } else { 0.0 });
        push(&mut pos, [p0, p1, p2]);
    }
    // 10⁴ near-degenerate triangles: long side 1.4·10⁻³, height 1.4·10⁻⁹ (area 10⁻¹²).
    for i in 0..10_000 {
        let y0 = 4.0 + (i % 8) as f64;
        let p0 = [
            8.1 + 0.3 * rng.unit(),
            y0 + 0.1 + 0.8 * rng.unit(),
            8.1 + 0.8 * rng.unit(),
        ];
        let (l, h) = (1.414e-3, 1.414e-9);
        push(
            &mut pos,
            [
                p0,
                [p0[0] + l, p0[1], p0[2]],
                [p0[0] + 0.5 * l, p0[1] + h, p0[2]],
            ],
        );
    }
    let mesh = Mesh::from_triangles("slivers", pos, tris);
    let grid = Grid::explicit([0.0; 3], 1.0, [16; 3]).unwrap();
    let m = GridMesh::new(&mesh, grid).unwrap();
    let p = gpu_pyramid(&m);
    // Level 0 against its mirror (f64), which the slivers do not trouble.
    let mirror = hitex::cpu::payload::level0(&m, &p.levels[0].pool);
    let (max_d, _, _, angle, _, _) = crate::pyramid::agreement(&p.levels[0], &mirror);
    eprintln!("slivers: level 0 GPU vs mirror: max |Δρ| {max_d}/255, max normal angle {angle:.2}°");
    assert!(
        max_d <= 2 && angle <= 3.0,
        "GPU and mirror part: |Δρ| {max_d}/255, {angle:.2}°"
    );
    for (k, level) in p.levels.iter().enumerate() {
        let s = 1i64 << k;
        let vox = voxels(level);
        assert!(!vox.is_empty(), "level {k} is empty");
        for (x, v) in &vox {
            for a in 0..3 {
                assert!(
                    (0.0..=1.0).contains(&v.rho[a]) && v.normal[a].iter().all(|c| c.is_finite()),
                    "level {k} voxel {x:?}: {v:?}"
                );
            }
            assert!((0.0..=1.0).contains(&v.iso), "level {k} voxel {x:?}: {v:?}");
            // The cells the plane covers along z (all of x < 8.5 within y ∈ [4, 12)) keep its
            // coverage and its normal.
            let covers =
                (x[1] * s) >= 4 && (x[1] + 1) * s <= 12 && x[2] * s <= 8 && (x[2] + 1) * s > 8;
            if covers && (x[0] * s) >= 4 && (x[0] + 1) * s <= 9 {
                let lo = (x[0] * s) as f64;
                let truth = ((x1 - lo) / s as f64).min(1.0);
                assert!(
                    (v.rho[2] - truth).abs() <= 0.03,
                    "level {k} voxel {x:?}: coverage along z {} against {truth}",
                    v.rho[2]
                );
                let nz = v.normal[2][2].abs();
                assert!(
                    nz >= 0.99,
                    "level {k} voxel {x:?}: normal {:?}",
                    v.normal[2]
                );
            }
        }
    }
    // Every level renders finite images, head-on and at an angle.
    for view in [DVec3::Z, DVec3::new(1.0, 0.5, 1.0).normalize()] {
        let c = DVec3::new(8.0, 8.0, 8.25);
        let cam = Camera {
            eye: c + view * 30.0,
            target: c,
            up: DVec3::Y,
            fov_y: 40.0,
            width: 48,
            height: 48,
        };
        for level in 0..p.levels.len() as u32 {
            let s = Settings {
                level: Some(level),
                ..settings(cam)
            };
            finite(
                &format!("slivers, level {level}, view {view:?}"),
                &gpu_render(&p, &s),
            );
        }
    }
}
