//! The mesh raster baseline against the reference ray tracer, and all three renderers on one
//! silhouette.

use crate::common::{box_mesh, merge, sphere};
use crate::gpu;
use crate::pyramid::gpu_pyramid;
use crate::render::{gpu_render, settings};
use glam::DVec3;
use hitex::render::camera::Camera;
use hitex::render::raster::{Raster, Shading};
use hitex::texture::grid::GridMesh;
use hitex::texture::mesh::Mesh;
use std::sync::OnceLock;

fn raster() -> &'static Raster {
    static R: OnceLock<Raster> = OnceLock::new();
    R.get_or_init(|| Raster::new(&gpu().ctx).expect("raster pipelines"))
}

pub fn raster_render(mesh: &Mesh, cam: &Camera, shadows: bool, samples: u32) -> Vec<[f32; 4]> {
    let r = raster(); // before taking the device lock: its first call takes it too
    let g = gpu();
    let gm = r.upload(&g.ctx, mesh, cam.eye).unwrap();
    let sh = Shading {
        light: hitex::render::light::Light::shadows(shadows),
        samples,
    };
    r.render(&g.ctx, &gm, cam, &sh, 1).unwrap().0
}

fn reference(mesh: &Mesh, cam: &Camera, shadows: bool, samples: u32) -> Vec<[f32; 4]> {
    let sh = hitex::render::reference::Shading {
        light: hitex::render::light::Light::shadows(shadows),
        samples,
    };
    hitex::render::reference::render(mesh, cam, &sh)
}

/// A sphere resting on a box: curved silhouette, a cast shadow, flat faces.
fn scene() -> Mesh {
    merge(&[
        sphere([0.0, 0.6, 0.0], 0.6, 48, 24),
        box_mesh([-1.0, -0.2, -1.0], [1.0, 0.0, 1.0]),
    ])
}

fn camera() -> Camera {
    Camera {
        eye: DVec3::new(1.2, 1.6, 3.2),
        target: DVec3::new(0.0, 0.3, 0.0),
        up: DVec3::Y,
        fov_y: 40.0,
        width: 128,
        height: 128,
    }
}

fn alpha_sum(img: &[[f32; 4]]) -> f64 {
    img.iter().map(|p| p[3] as f64).sum()
}

/// Measured (128², raster 16 samples vs reference 8×8): RMSE 0.0027 without shadows, 0.0047 with
/// (the shadow map's filtered edge), mean |Δalpha| 0.00046 (MSAA's sample pattern against
/// stratified samples). Thresholds: about 2× those.
#[test]
fn raster_at_16_samples_matches_the_reference() {
    let (mesh, cam) = (scene(), camera());
    for (shadows, rmse_max, alpha_max) in [(false, 0.0055, 0.001), (true, 0.0095, 0.001)] {
        let r = raster_render(&mesh, &cam, shadows, 16);
        let t = reference(&mesh, &cam, shadows, 8);
        let e = hitex::report::metrics::compare(&t, &r, cam.width, cam.height).unwrap();
        eprintln!("raster 16 vs reference 8×8, shadows {shadows}: {e:?}");
        assert!(e.rmse <= rmse_max, "shadows {shadows}: rmse {}", e.rmse);
        assert!(
            e.alpha_mae <= alpha_max,
            "shadows {shadows}: alpha {}",
            e.alpha_mae
        );
        // One sample per pixel is visibly worse: the test can tell the two apart.
        let r1 = raster_render(&mesh, &cam, shadows, 1);
        let e1 = hitex::report::metrics::compare(&t, &r1, cam.width, cam.height).unwrap();
        assert!(
            e1.alpha_mae > 2.0 * e.alpha_mae,
            "1 sample {e1:?} vs 16 {e:?}"
        );
    }
}

#[test]
fn three_renderers_agree_on_the_silhouette() {
    let (mesh, cam) = (scene(), camera());
    let t = reference(&mesh, &cam, false, 8);
    // The length of the silhouette in pixels: the partly covered pixels of the reference.
    let edge = t.iter().filter(|p| p[3] > 0.02 && p[3] < 0.98).count() as f64;
    let r = raster_render(&mesh, &cam, false, 16);
    let m = GridMesh::fit(&mesh, 128).unwrap();
    let p = gpu_pyramid(&m);
    let c = gpu_render(&p, &settings(cam));
    let st = alpha_sum(&t);
    for (name, img) in [("raster", &r), ("cone", &c)] {
        let d = alpha_sum(img) - st;
        eprintln!(
            "{name}: alpha sum {:.1} vs reference {st:.1} (Δ {d:+.1} px over an edge of {edge} px)",
            alpha_sum(img)
        );
        assert!(
            d.abs() <= edge,
            "{name}: Δ {d} px over an edge of {edge} px"
        );
    }
}
