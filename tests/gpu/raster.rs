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

/// Shadows a user would accept in a scene much larger than the view: a thin post near the eye
/// on a ground 200 units wide. One shadow map over the whole scene has texels of 0.1 unit here
/// and loses the post's shadow; the cascades fit the near slice and keep it.
#[test]
fn cascaded_shadows_keep_a_thin_near_shadow_in_a_large_scene() {
    let mesh = merge(&[
        box_mesh([-100.0, -0.1, -100.0], [100.0, 0.0, 100.0]),
        box_mesh([-0.04, 0.0, -0.04], [0.04, 1.0, 0.04]),
    ]);
    let cam = Camera {
        eye: DVec3::new(0.0, 1.4, 2.4),
        target: DVec3::new(0.0, 0.0, -0.6),
        up: DVec3::Y,
        fov_y: 40.0,
        width: 96,
        height: 96,
    };
    let r = raster_render(&mesh, &cam, true, 16);
    let t = reference(&mesh, &cam, true, 4);
    let lum = |p: &[f32; 4]| (p[0] + p[1] + p[2]) as f64 / 3.0;
    // Shadowed pixels in the reference: the post's shadow on the ground (the post itself is lit
    // on its sunny side or ambient-dark on the far side; both count alike in both images).
    let dark_ref = t.iter().filter(|p| p[3] > 0.99 && lum(p) < 0.2).count();
    let dark_raster = r.iter().filter(|p| p[3] > 0.99 && lum(p) < 0.2).count();
    let rmse = (r
        .iter()
        .zip(&t)
        .map(|(a, b)| (0..3).map(|c| ((a[c] - b[c]) as f64).powi(2)).sum::<f64>() / 3.0)
        .sum::<f64>()
        / r.len() as f64)
        .sqrt();
    eprintln!("dark pixels: reference {dark_ref}, raster {dark_raster}; RMSE {rmse:.4}");
    assert!(
        dark_ref > 30,
        "the scene casts no visible shadow ({dark_ref})"
    );
    assert!(
        (dark_raster as f64 - dark_ref as f64).abs() <= 0.25 * dark_ref as f64,
        "raster shadow {dark_raster} pixels vs reference {dark_ref}"
    );
    assert!(rmse < 0.03, "RMSE {rmse}");
}
