//! Prefiltering conserves coverage (issue "Foliage-accurate aggregates", DESIGN step 5): the
//! alpha a cone-march image sums to, at every forced level, against the reference ray tracer's,
//! where rays cross the voxels obliquely. Every ray that visits a voxel meets its coverage; seen
//! on a diagonal, the rays visiting one voxel cover up to √3 of its face, so a march that gives
//! each of them the voxel's full coverage over-covers by up to that factor.

use crate::common::fog;
use crate::pyramid::gpu_pyramid;
use crate::render::{gpu_render, settings};
use glam::DVec3;
use hitex::gen::rng::SplitMix64;
use hitex::render::camera::Camera;
use hitex::render::light::Light;
use hitex::render::march_layout::Settings;
use hitex::render::reference::{self, Shading};
use hitex::texture::grid::{Grid, GridMesh};
use hitex::texture::mesh::Mesh;
use std::path::Path;

fn alpha_sum(img: &[[f32; 4]]) -> f64 {
    img.iter().map(|p| p[3] as f64).sum()
}

fn percents(e: &[f64]) -> String {
    let p: Vec<String> = e.iter().map(|x| format!("{:+.1}%", 100.0 * x)).collect();
    p.join(" / ")
}

fn camera(eye: DVec3, target: DVec3, fov_y: f64, size: u32) -> Camera {
    let base = Camera::default_for([0.0; 3], [1.0; 3], false, fov_y, size, size);
    Camera {
        eye,
        target,
        ..base
    }
}

/// (cone alpha sum / reference alpha sum − 1) at each level in `levels` (None: auto).
fn excess(
    mesh: &Mesh,
    grid: &GridMesh,
    cam: Camera,
    levels: &[Option<u32>],
    samples: u32,
) -> Vec<f64> {
    let pyr = gpu_pyramid(grid);
    let sh = Shading {
        light: Light::default(),
        samples,
    };
    let truth = alpha_sum(&reference::render(mesh, &cam, &sh));
    levels
        .iter()
        .map(|&level| {
            let s = Settings {
                level,
                ..settings(cam)
            };
            alpha_sum(&gpu_render(&pyr, &s)) / truth - 1.0
        })
        .collect()
}

#[test]
fn a_fog_keeps_its_coverage_on_every_view_and_level() {
    // Specks of edge 0.15 voxel, 6 per voxel, in [0, 16)³ of a 64³ grid (levels 0–3 cover it):
    // about half transparent through the cube, where union and independence agree.
    let mut rng = SplitMix64(11);
    let mesh = fog(16.0, 16 * 16 * 16 * 6, 0.15, &mut rng);
    let grid = GridMesh::new(&mesh, Grid::explicit([0.0; 3], 1.0, [64; 3]).unwrap()).unwrap();
    let c = DVec3::splat(8.0);
    let levels = [Some(0), Some(1), Some(2), Some(3)];
    for dir in [
        DVec3::new(0.0, 0.0, 1.0),
        DVec3::new(1.0, 0.0, 1.0),
        DVec3::new(1.0, 1.0, 1.0),
        DVec3::new(0.35, 0.25, 1.0),
    ] {
        let cam = camera(c + dir.normalize() * 120.0, c, 14.0, 96);
        let e = excess(&mesh, &grid, cam, &levels, 4);
        eprintln!(
            "fog seen from {dir}: alpha sum vs reference {}",
            percents(&e)
        );
        for (k, x) in e.iter().enumerate() {
            assert!(
                x.abs() <= 0.06,
                "fog from {dir} level {k}: alpha sum {:+.1}% off the reference",
                100.0 * x
            );
        }
    }
}

/// The default scene, the default camera, `--resolution 512`, 256², forced levels 0–4 and auto.
/// The target is ±3 % at every level; these bounds hold what is reached (measured
/// +13.1 / +16.1 / +16.8 / +15.7 / +18.5 %, auto +16.1 %) so that it cannot slip back (the march
/// before path-length compositing and sheet-only slab axes: +14.9 / +22.2 / +30.1 / +37.1 /
/// +46.3 %, auto +22.2 %).
#[test]
fn the_bamboo_over_covers_no_more_than_measured() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/bamboo.obj");
    let mesh = Mesh::load_obj(&path).unwrap();
    let grid = GridMesh::fit(&mesh, 512).unwrap();
    let (lo, hi) = mesh.bbox().unwrap();
    let cam = Camera::default_for(lo, hi, false, 40.0, 256, 256);
    let levels = [Some(0), Some(1), Some(2), Some(3), Some(4), None];
    let bound = [0.145, 0.17, 0.18, 0.17, 0.20, 0.17];
    let e = excess(&mesh, &grid, cam, &levels, 8);
    eprintln!(
        "bamboo alpha sum vs reference at levels 0-4, auto: {}",
        percents(&e)
    );
    for (i, x) in e.iter().enumerate() {
        assert!(
            (-0.03..=bound[i]).contains(x),
            "bamboo {:?}: alpha sum {:+.1}% off the reference (bound {:+.1}%)",
            levels[i],
            100.0 * x,
            100.0 * bound[i]
        );
    }
}
