//! The cone-march renderer: shader vs CPU mirror, coverage of a sphere, the wall and the plates
//! seen head-on, culling, determinism.

use crate::common::sphere;
use crate::pyramid::gpu_pyramid;
use crate::{gpu, shared_mesh};
use glam::DVec3;
use hitex::model::composite::Model;
use hitex::render::camera::Camera;
use hitex::render::cone_march::Renderer;
use hitex::render::march_layout::Settings;
use hitex::texture::grid::GridMesh;
use hitex::texture::pyramid::Pyramid;
use std::sync::OnceLock;

fn renderer() -> &'static Renderer {
    static R: OnceLock<Renderer> = OnceLock::new();
    R.get_or_init(|| Renderer::new(&gpu().ctx).expect("cone march pipeline"))
}

pub fn settings(camera: Camera) -> Settings {
    Settings {
        camera,
        level: None,
        lod_bias: 0.0,
        model: Model::Correlated,
        isotropic: false,
        light: hitex::render::light::Light::default(),
    }
}

pub fn gpu_render(p: &Pyramid, s: &Settings) -> Vec<[f32; 4]> {
    let r = renderer(); // before taking the device lock: its first call takes it too
    let g = gpu();
    let scene = r.upload(&g.ctx, p).unwrap();
    r.render(&g.ctx, &scene, s, 1).unwrap().0
}

/// Pixels where any channel of `a` and `b` differs by more than 10⁻³ (the shader-vs-mirror
/// tolerance of the renderer issue; DDA ties may flip a voxel on a few).
pub fn pixels_differing(a: &[[f32; 4]], b: &[[f32; 4]]) -> usize {
    a.iter()
        .zip(b)
        .filter(|(a, b)| (0..4).any(|i| (a[i] - b[i]).abs() > 1e-3))
        .count()
}

fn finite(img: &[[f32; 4]]) {
    for p in img {
        assert!(p.iter().all(|c| c.is_finite()), "non-finite pixel {p:?}");
        assert!((-1e-6..=1.0 + 1e-6).contains(&p[3]), "alpha {}", p[3]);
    }
}

#[test]
fn shader_matches_mirror_on_every_pixel() {
    let Some(mesh) = shared_mesh("bunny_npm_lowres.obj") else {
        return;
    };
    let m = GridMesh::fit(&mesh, 64).unwrap();
    let p = gpu_pyramid(&m);
    let (lo, hi) = mesh.bbox().unwrap();
    let cam = Camera::default_for(lo, hi, false, 40.0, 64, 64);
    for model in [Model::Correlated, Model::Exponential] {
        for level in [Some(0), Some(1), Some(2), Some(3), None] {
            for shadows in [false, true] {
                let s = Settings {
                    level,
                    model,
                    light: hitex::render::light::Light::shadows(shadows),
                    ..settings(cam)
                };
                let g = gpu_render(&p, &s);
                let c = hitex::cpu::cone_march::render(&p, &s);
                finite(&g);
                let bad = pixels_differing(&g, &c);
                let share = bad as f64 / g.len() as f64;
                eprintln!(
                    "{model:?} level {level:?} shadows {shadows}: {bad} of {} pixels differ > 1e-3",
                    g.len()
                );
                assert!(
                    share <= 0.005,
                    "{model:?} level {level:?}: {:.2}% of pixels differ",
                    share * 100.0
                );
            }
        }
    }
}

#[test]
fn renders_are_deterministic_and_finite() {
    let Some(mesh) = shared_mesh("utah_teapot.obj") else {
        return;
    };
    let p = gpu_pyramid(&GridMesh::fit(&mesh, 64).unwrap());
    let (lo, hi) = mesh.bbox().unwrap();
    let s = Settings {
        light: hitex::render::light::Light::shadows(true),
        ..settings(Camera::default_for(lo, hi, false, 40.0, 96, 64))
    };
    let a = gpu_render(&p, &s);
    finite(&a);
    assert!(a.iter().any(|p| p[3] > 0.5), "the teapot is visible");
    assert_eq!(
        bytemuck::cast_slice::<[f32; 4], u8>(&a),
        bytemuck::cast_slice::<[f32; 4], u8>(&gpu_render(&p, &s))
    );
}

/// The renderer issue asks for the alpha sum within 1% (level 0) or 2^k % (forced level k) of
/// the silhouette. Measured (union of coverage samples): −0.14%, +0.22%, +1.12%, +2.63% (the
/// touched / full cell masks before them: +0.87%, +1.80%, +3.33%, +6.11%). The exponential
/// ablation composites ρ, the whole voxel's coverage, wherever a ray crosses a rim voxel's sheet:
/// −2.32%, −2.05%, −0.38%, +1.51%, guarded at 2.5× the issue's tolerance.
#[test]
fn sphere_coverage_within_the_issue_tolerance() {
    let mesh = sphere([0.0; 3], 1.0, 160, 80); // 25,280 triangles
    assert!(mesh.triangles.len() >= 20_000);
    let m = GridMesh::fit(&mesh, 256).unwrap();
    let p = gpu_pyramid(&m);
    let cam = Camera {
        eye: DVec3::new(0.0, 0.0, 3.0),
        target: DVec3::ZERO,
        up: DVec3::Y,
        fov_y: 45.0,
        width: 256,
        height: 256,
    };
    let r = 128.0 * (1.0f64 / 3.0).asin().tan() / 22.5f64.to_radians().tan();
    let expect = std::f64::consts::PI * r * r;
    let mut failed = Vec::new();
    for k in 0..=3u32 {
        for model in [Model::Correlated, Model::Exponential] {
            let img = gpu_render(
                &p,
                &Settings {
                    level: Some(k),
                    model,
                    ..settings(cam)
                },
            );
            finite(&img);
            let sum: f64 = img.iter().map(|p| p[3] as f64).sum();
            let issue_tol = 0.01 * (1u32 << k) as f64;
            let err = sum / expect - 1.0;
            eprintln!("sphere level {k} {model:?}: alpha sum {sum:.0}, silhouette {expect:.0} ({:+.2}%, issue asks ±{:.0}%)", 100.0 * err, 100.0 * issue_tol);
            let tol = match model {
                Model::Correlated => issue_tol,
                Model::Exponential => 2.5 * issue_tol,
            };
            if err.abs() > tol {
                failed.push(format!(
                    "level {k} {model:?}: {sum} vs {expect} ({:+.2}%)",
                    100.0 * err
                ));
            }
        }
    }
    assert!(failed.is_empty(), "{}", failed.join("; "));
}

#[test]
fn one_voxel_wall_is_opaque_head_on_at_every_level() {
    let (m, lo, hi) = crate::common::wall_slab();
    let p = gpu_pyramid(&m);
    // Looking down −z at the slab's centre from far away, 64×64 pixels over 32×32 voxels.
    let dist = 400.0;
    let half = 16.0;
    let cam = Camera {
        eye: DVec3::new(32.0, 32.0, dist),
        target: DVec3::new(32.0, 32.0, 0.0),
        up: DVec3::Y,
        fov_y: 2.0 * (half / (dist - 21.25)).atan().to_degrees(),
        width: 64,
        height: 64,
    };
    for k in 0..p.levels.len() as u32 {
        let img = gpu_render(
            &p,
            &Settings {
                level: Some(k),
                ..settings(cam)
            },
        );
        let s = (1u32 << k) as f64;
        let mut n = 0;
        for (i, px) in img.iter().enumerate() {
            // World point of the pixel centre on the slab plane.
            let (x, y) = ((i % 64) as f64 + 0.5, (i / 64) as f64 + 0.5);
            let (wx, wy) = (32.0 - half + x * 0.5, 32.0 + half - y * 0.5);
            // Footprint at least one level-k voxel inside the slab's projection.
            if wx - 0.5 >= lo[0] + s
                && wx + 0.5 <= hi[0] - s
                && wy - 0.5 >= lo[1] + s
                && wy + 0.5 <= hi[1] - s
            {
                n += 1;
                assert!(px[3] >= 0.999, "level {k} pixel {i}: alpha {}", px[3]);
            }
        }
        assert!(n > 0);
        eprintln!("wall level {k}: {n} pixels inside, all alpha ≥ 0.999");
    }
}

#[test]
fn aligned_plates_transmit_half_on_screen() {
    for k in 0..=3u32 {
        let s = (1u64 << k) as f64;
        let m = crate::beams::plates(k);
        let p = gpu_pyramid(&m);
        // Camera on the stack's axis at 400·2^k·h; the beam's cross-section spans 64 of 128 pixels.
        let dist = 400.0 * s;
        let c = [1.5 * s, 1.5 * s];
        let near = dist - 8.0 * s;
        let cam = Camera {
            eye: DVec3::new(c[0], c[1], dist),
            target: DVec3::new(c[0], c[1], 0.0),
            up: DVec3::Y,
            fov_y: 2.0 * (s / near).atan().to_degrees(),
            width: 128,
            height: 128,
        };
        for model in [Model::Correlated, Model::Exponential] {
            let img = gpu_render(
                &p,
                &Settings {
                    level: Some(k),
                    model,
                    ..settings(cam)
                },
            );
            // Pixels whose centre ray hits the beam at the front plate.
            let mut sum = 0.0;
            let mut n = 0;
            for (i, px) in img.iter().enumerate() {
                let (x, y) = ((i % 128) as f64 + 0.5, (i / 128) as f64 + 0.5);
                if (32.0..96.0).contains(&x) && (32.0..96.0).contains(&y) {
                    sum += px[3] as f64;
                    n += 1;
                }
            }
            let mean = sum / n as f64;
            let truth = 0.5 + 1e-3 / s;
            eprintln!("plates level {k} {model:?}: mean alpha {mean:.4} over {n} pixels, truth {truth:.4}");
            if model == Model::Correlated {
                assert!((mean - truth).abs() <= 0.03, "level {k}: mean alpha {mean}");
            }
        }
    }
}

#[test]
fn culling_changes_no_image_from_outside() {
    let full = gpu_pyramid(&crate::cull::boxed_sphere());
    let mut culled = full.clone();
    hitex::build::cull::cull(&mut culled).unwrap();
    let cam = Camera::default_for([4.3; 3], [59.7; 3], false, 40.0, 64, 64);
    let mut cases: Vec<Settings> = (0..=3)
        .map(|k| Settings {
            level: Some(k),
            ..settings(cam)
        })
        .collect();
    cases.extend([-1.0, 0.0, 1.0].map(|b| Settings {
        lod_bias: b,
        ..settings(cam)
    }));
    for s in cases {
        for shadows in [false, true] {
            let s = Settings {
                light: hitex::render::light::Light::shadows(shadows),
                ..s
            };
            let (a, b) = (gpu_render(&full, &s), gpu_render(&culled, &s));
            let differ: Vec<usize> = (0..a.len()).filter(|&i| a[i] != b[i]).collect();
            assert!(
                differ.is_empty(),
                "level {:?} bias {} shadows {shadows}: {} pixels differ, first {:?}: {:?} vs {:?}",
                s.level,
                s.lod_bias,
                differ.len(),
                differ.first().map(|&i| (i % 64, i / 64)),
                differ.first().map(|&i| a[i]),
                differ.first().map(|&i| b[i])
            );
        }
    }
}

#[test]
fn hard_views_give_finite_images() {
    let Some(mesh) = shared_mesh("bunny_npm_lowres.obj") else {
        return;
    };
    let m = GridMesh::fit(&mesh, 48).unwrap();
    let p = gpu_pyramid(&m);
    let (lo, hi) = mesh.bbox().unwrap();
    let c = DVec3::from(lo).lerp(DVec3::from(hi), 0.5);
    let h = m.grid.h;
    let base = Camera::default_for(lo, hi, false, 40.0, 48, 48);
    let mut cams = vec![
        // Inside the grid, and inside one voxel (at a voxel centre).
        Camera {
            eye: c,
            target: c + DVec3::X,
            ..base
        },
        Camera {
            eye: DVec3::from(m.grid.origin) + DVec3::splat(10.5 * h),
            target: c,
            ..base
        },
        // Grazing: along the bottom plane of the bbox.
        Camera {
            eye: DVec3::new(c.x, lo[1] + 1e-9, hi[2] + 10.0),
            target: DVec3::new(c.x, lo[1], c.z),
            ..base
        },
    ];
    // Exactly along each axis (rays parallel to voxel faces), from both sides.
    for (a, up) in [
        (DVec3::X, DVec3::Y),
        (DVec3::Y, DVec3::Z),
        (DVec3::Z, DVec3::Y),
    ] {
        for s in [1.0, -1.0] {
            cams.push(Camera {
                eye: c + a * s * 30.0,
                target: c,
                up,
                ..base
            });
        }
    }
    for (i, cam) in cams.into_iter().enumerate() {
        for shadows in [false, true] {
            let img = gpu_render(
                &p,
                &Settings {
                    light: hitex::render::light::Light::shadows(shadows),
                    ..settings(cam)
                },
            );
            finite(&img);
            let cpu = hitex::cpu::cone_march::render(
                &p,
                &Settings {
                    light: hitex::render::light::Light::shadows(shadows),
                    ..settings(cam)
                },
            );
            finite(&cpu);
            eprintln!(
                "hard view {i} shadows {shadows}: coverage {:.1} px",
                img.iter().map(|p| p[3]).sum::<f32>()
            );
        }
    }
}

/// The per-pixel trace (`hitex render --trace`) is the mirror's own pixel: the same RGBA, and
/// the opacities it lists, front to back with the transmittance falling, add up to the pixel's
/// alpha (up to the march's stop at T_MIN). So a trace explains the image it was taken from.
#[test]
fn a_pixel_trace_is_the_mirrors_pixel() {
    use hitex::cpu::cone_march::{render, trace_pixel, Met};
    use hitex::model::march::T_MIN;
    use hitex::render::march_layout::Instanced;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/bamboo.obj");
    let mesh = hitex::texture::mesh::Mesh::load_obj(&path).unwrap();
    let p = gpu_pyramid(&GridMesh::fit(&mesh, 64).unwrap());
    let (lo, hi) = mesh.bbox().unwrap();
    let cam = Camera::default_for(lo, hi, false, 40.0, 32, 32);
    let mut met = [0usize; 4];
    let mut traced = 0;
    for (level, shadows, model) in [
        (None, false, Model::Correlated),
        (Some(2), true, Model::Correlated),
        (None, true, Model::Exponential),
    ] {
        let s = Settings {
            level,
            model,
            light: hitex::render::light::Light::shadows(shadows),
            ..settings(cam)
        };
        let img = render(&p, &s);
        let scene = Instanced::single(&p);
        for y in 0..32u32 {
            for x in 0..32u32 {
                let t = trace_pixel(&scene, &s, x, y);
                let px = img[(y * 32 + x) as usize];
                assert_eq!(
                    t.rgba, px,
                    "pixel {x},{y}: the trace is not the mirror's pixel"
                );
                let mut last = 1.0f32;
                for c in &t.composites {
                    assert!(
                        c.transmittance <= last + 1e-6 && c.alpha >= -1e-6,
                        "pixel {x},{y}: transmittance rose: {:?}",
                        t.composites
                    );
                    last = c.transmittance;
                    met[c.met as usize] += 1;
                    assert_eq!(c.closed.is_none(), model == Model::Exponential);
                }
                let sum: f32 = t.composites.iter().map(|c| c.alpha).sum();
                assert!(
                    (sum - px[3]).abs() <= T_MIN + 1e-5,
                    "pixel {x},{y}: opacities add to {sum}, the pixel's alpha is {}",
                    px[3]
                );
                assert!((0.0..=1.0).contains(&t.visibility));
                traced += usize::from(!t.composites.is_empty());
            }
        }
    }
    eprintln!("traced {traced} covered pixels; sheet / layer / neighbour / wall: {met:?}");
    assert!(traced > 3 * 100, "only {traced} pixels composited anything");
    assert!(
        met[Met::Sheet as usize] > 0 && met[Met::Layer as usize] > 0,
        "the bamboo meets both sheets and layers: {met:?}"
    );
}
