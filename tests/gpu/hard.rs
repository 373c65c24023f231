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
