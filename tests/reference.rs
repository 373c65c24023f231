//! The reference ray tracer on analytic cases (no device needed).

mod common;

use common::{merge, quad, sphere};
use glam::DVec3;
use hitex::render::camera::Camera;
use hitex::render::reference::{render, Shading};

fn shading(sun: DVec3, shadows: bool, samples: u32) -> Shading {
    Shading {
        light: hitex::render::light::Light {
            sun: sun.normalize(),
            ..hitex::render::light::Light::shadows(shadows)
        },
        samples,
    }
}

#[test]
fn a_quad_covering_half_or_a_quarter_of_a_pixel() {
    // One pixel spanning [−1, 1]² on the plane z = 0.
    let cam = Camera {
        eye: DVec3::new(0.0, 0.0, 1.0),
        target: DVec3::ZERO,
        up: DVec3::Y,
        fov_y: 90.0,
        width: 1,
        height: 1,
    };
    let half = quad(
        [-2.0, -2.0, 0.0],
        [0.0, -2.0, 0.0],
        [0.0, 2.0, 0.0],
        [-2.0, 2.0, 0.0],
    );
    let quarter = quad(
        [-2.0, -2.0, 0.0],
        [0.0, -2.0, 0.0],
        [0.0, 0.0, 0.0],
        [-2.0, 0.0, 0.0],
    );
    for (m, cover) in [(half, 0.5f32), (quarter, 0.25)] {
        let img = render(&m, &cam, &shading(DVec3::Z, false, 4));
        assert_eq!(img[0][3], cover);
        // Facing the sun head-on with albedo 0.8: 0.8·(1 + 0.1), times coverage (premultiplied).
        assert!(
            (img[0][0] as f64 - 0.8 * 1.1 * cover as f64).abs() < 1e-6,
            "{:?}",
            img[0]
        );
    }
}

#[test]
fn a_sphere_covers_its_silhouette() {
    let m = sphere([0.0; 3], 1.0, 256, 128);
    let cam = Camera {
        eye: DVec3::new(0.0, 0.0, 3.0),
        target: DVec3::ZERO,
        up: DVec3::Y,
        fov_y: 45.0,
        width: 256,
        height: 256,
    };
    let img = render(&m, &cam, &shading(DVec3::new(0.3, 1.0, 0.5), false, 4));
    let sum: f64 = img.iter().map(|p| p[3] as f64).sum();
    let r = 128.0 * (1.0f64 / 3.0).asin().tan() / 22.5f64.to_radians().tan();
    let expect = std::f64::consts::PI * r * r;
    eprintln!(
        "reference sphere: alpha sum {sum:.0}, silhouette {expect:.0} ({:+.3}%)",
        100.0 * (sum / expect - 1.0)
    );
    // The tessellated sphere is inscribed: its silhouette is slightly smaller (cos(π/256)² ≈ −0.015%).
    assert!((sum / expect - 1.0).abs() < 0.003, "{sum} vs {expect}");
}

#[test]
fn a_plane_lit_at_a_known_angle() {
    let plane = quad(
        [-5.0, -5.0, 0.0],
        [5.0, -5.0, 0.0],
        [5.0, 5.0, 0.0],
        [-5.0, 5.0, 0.0],
    );
    let cam = Camera {
        eye: DVec3::new(0.0, 0.0, 4.0),
        target: DVec3::ZERO,
        up: DVec3::Y,
        fov_y: 30.0,
        width: 8,
        height: 8,
    };
    for deg in [0.0f64, 30.0, 60.0, 89.0, 120.0] {
        let sun = DVec3::new(deg.to_radians().sin(), 0.0, deg.to_radians().cos());
        let img = render(&plane, &cam, &shading(sun, false, 2));
        let want = 0.8 * (deg.to_radians().cos().max(0.0) + 0.1);
        for p in &img {
            assert_eq!(p[3], 1.0);
            assert!(
                (p[0] as f64 - want).abs() < 1e-6,
                "{deg}°: {} vs {want}",
                p[0]
            );
        }
    }
}

#[test]
fn a_plane_half_in_a_wall_shadow() {
    // Plane z = 0, a wall x = 0 from z = 0 to 1; sun at 45° from +x: the shadow is x ∈ (−1, 0).
    let plane = quad(
        [-20.0, -20.0, 0.0],
        [20.0, -20.0, 0.0],
        [20.0, 20.0, 0.0],
        [-20.0, 20.0, 0.0],
    );
    let wall = quad(
        [0.0, -5.0, 0.0],
        [0.0, 5.0, 0.0],
        [0.0, 5.0, 1.0],
        [0.0, -5.0, 1.0],
    );
    let m = merge(&[plane, wall]);
    // Straight down over x ∈ [−2, 2]: 16 pixels of 0.25.
    let cam = Camera {
        eye: DVec3::new(0.0, 0.0, 20.0),
        target: DVec3::ZERO,
        up: DVec3::Y,
        fov_y: 2.0 * (2.0f64 / 20.0).atan().to_degrees(),
        width: 16,
        height: 4,
    };
    let img = render(&m, &cam, &shading(DVec3::new(1.0, 0.0, 1.0), true, 1));
    let lit = 0.8 * (std::f64::consts::FRAC_1_SQRT_2 + 0.1);
    let dark = 0.8 * 0.1;
    for (i, px) in img[16..32].iter().enumerate() {
        // World x of the pixel centre: the image spans ±2 vertically, so ±8 across 16×4.
        let x = ((i as f64 + 0.5) / 16.0 * 2.0 - 1.0) * 8.0;
        let want = if x > -1.0 && x < 0.0 { dark } else { lit };
        if (x + 1.0).abs() > 0.3 && x.abs() > 0.3 {
            assert!(
                (px[0] as f64 - want).abs() < 1e-6,
                "x {x}: {} vs {want}",
                px[0]
            );
        }
    }
}

/// The gratings' truth (`hitex gen grating`) against the ray tracer: plates of strips seen
/// along z from far (parallax under 1 % of a strip), the mean alpha over whole pixel columns
/// inside the plates' common projection equals the exact union of the strips there.
#[test]
fn gratings_cover_their_exact_union() {
    use hitex::gen::grating::Grating;
    // 256 columns over 150 units of x, 24 rows over the middle of the plates (y ∈ 64 ± 7).
    let (w, h) = (256u32, 24u32);
    let (cam, px, [x0, _]) = common::grating_camera(150.0, w, h);
    for g in [
        Grating::new(2, 0.3),
        Grating::new(16, 1.3),
        Grating {
            turn_deg: 40.0,
            ..Grating::new(8, 0.7)
        },
        Grating {
            shift: 0.05,
            ..Grating::new(16, 0.7)
        },
    ] {
        let img = render(&g.mesh(), &cam, &shading(DVec3::Y, false, 8));
        let (got, want) = common::grating_window(&g, &img, (w, px, x0), 1.0, 0..h);
        eprintln!("{g:?}: reference {got:.4}, exact {want:.4}");
        assert!(
            (got - want).abs() < 0.01,
            "{g:?}: reference {got}, exact {want}"
        );
    }
}

/// The stand's truth (`hitex gen stand`) against the ray tracer: thin vertical culms seen along
/// z from far, the mean alpha over whole pixels inside the stand's projection equals the exact
/// union of the culms' projected spans there.
#[test]
fn a_stand_covers_its_exact_union() {
    use hitex::gen::stand::Stand;
    // 256 columns over 150 units of x, 24 rows over the middle of the culms (y ∈ 64 ± 7).
    let (w, h) = (256u32, 24u32);
    let (cam, px, [x0, y0]) = common::grating_camera(150.0, w, h);
    for count in [150u32, 420] {
        let s = Stand::new(count, 1);
        let img = render(&s.mesh(), &cam, &shading(DVec3::Y, false, 8));
        let top = y0 + px * h as f64;
        let (got, want) = common::stand_window(&s, &img, (w, h, px, x0, top), 1.0);
        eprintln!("stand of {count}: reference {got:.4}, exact {want:.4}");
        assert!(
            (got - want).abs() < 0.01,
            "stand of {count}: reference {got}, exact {want}"
        );
    }
}
