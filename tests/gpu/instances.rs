//! Scenes of instances (issue "Complex scenes"): a transformed instance against the plain render
//! of the transformed mesh, by all three renderers; overlapping instances in depth order; the
//! instanced shader against its mirror. (A one-instance scene file byte-identical to the plain
//! mesh is a CLI test: it goes through the scene file, the build and the records.)

use crate::common::{merge, quad, sphere};
use crate::pyramid::gpu_pyramid;
use crate::render::{pixels_differing, settings};
use crate::{gpu, shared_mesh};
use glam::{DMat3, DVec3};
use hitex::render::camera::Camera;
use hitex::render::cone_march::Renderer;
use hitex::render::march_layout::{Instanced, Settings};
use hitex::render::raster::Raster;
use hitex::render::scene::{rotation_from_degrees, Instance};
use hitex::texture::grid::GridMesh;
use hitex::texture::mesh::Mesh;
use std::sync::OnceLock;

fn renderer() -> &'static Renderer {
    static R: OnceLock<Renderer> = OnceLock::new();
    R.get_or_init(|| Renderer::new(&gpu().ctx).expect("cone march pipeline"))
}

fn raster() -> &'static Raster {
    static R: OnceLock<Raster> = OnceLock::new();
    R.get_or_init(|| Raster::new(&gpu().ctx).expect("raster pipelines"))
}

fn cone(s: &Instanced, st: &Settings) -> Vec<[f32; 4]> {
    let r = renderer();
    let g = gpu();
    let scene = r.upload_instanced(&g.ctx, s).unwrap();
    r.render(&g.ctx, &scene, st, 1).unwrap().0
}

fn light(
    shadows: bool,
    samples: u32,
) -> (
    hitex::render::raster::Shading,
    hitex::render::reference::Shading,
) {
    let light = hitex::render::light::Light::shadows(shadows);
    (
        hitex::render::raster::Shading { light, samples },
        hitex::render::reference::Shading { light, samples: 4 },
    )
}

fn raster_render(
    meshes: &[&Mesh],
    inst: &[Instance],
    cam: &Camera,
    shadows: bool,
) -> Vec<[f32; 4]> {
    let r = raster();
    let g = gpu();
    let gm = r.upload_instanced(&g.ctx, meshes, inst, cam.eye).unwrap();
    r.render(&g.ctx, &gm, cam, &light(shadows, 16).0, 1)
        .unwrap()
        .0
}

fn transformed(m: &Mesh, i: &Instance) -> Mesh {
    let mut t = m.clone();
    for p in &mut t.positions {
        *p = i.to_world(DVec3::from(*p)).into();
    }
    t
}

fn err(a: &[[f32; 4]], b: &[[f32; 4]], w: u32) -> hitex::report::metrics::ImageError {
    hitex::report::metrics::compare(a, b, w, w).unwrap()
}

/// A sphere on a slab, rotated about a tilted axis, scaled 0.6, moved: each renderer's instance
/// render against its render of the transformed mesh (rebuilt for the cone with the same world
/// voxel size; the grids are turned against each other, so the voxels differ). The cone is also
/// held to the reference: the instance must be about as accurate as the transformed mesh.
/// Thresholds: the measured values (in the comments) with room, far below what a wrong transform
/// gives (the last check).
#[test]
fn transformed_instance_matches_the_transformed_mesh() {
    let mesh = merge(&[
        sphere([0.0, 0.3, 0.0], 0.5, 48, 24),
        crate::common::box_mesh([-0.8, -0.4, -0.6], [0.8, -0.2, 0.6]),
    ]);
    let inst = Instance {
        texture: 0,
        rotation: rotation_from_degrees([20.0, 37.0, -12.0]),
        scale: 0.6,
        translation: DVec3::new(3.0, -1.0, 2.0),
        tint: [0.9, 0.7, 1.0],
    };
    let mut moved = transformed(&mesh, &inst);
    for a in &mut moved.face_albedo {
        *a = [a[0] * 0.9, a[1] * 0.7, a[2]];
    }
    let (lo, hi) = moved.bbox().unwrap();
    let w = 96;
    let cam = Camera::default_for(lo, hi, false, 40.0, w, w);
    let n = 96;
    let p = gpu_pyramid(&GridMesh::fit(&mesh, n).unwrap());
    let h = p.levels[0].grid().h * inst.scale;
    let longest = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max);
    let q = gpu_pyramid(&GridMesh::fit(&moved, (longest / h).round() as u32).unwrap());
    for shadows in [false, true] {
        let st = Settings {
            light: hitex::render::light::Light::shadows(shadows),
            ..settings(cam)
        };
        let (_, sh) = light(shadows, 4);
        let truth = hitex::render::reference::render(&moved, &cam, &sh);
        let a = cone(
            &Instanced {
                pyramids: vec![&p],
                instances: vec![inst],
            },
            &st,
        );
        let b = cone(&Instanced::single(&q), &st);
        let (e, ea, eb) = (err(&b, &a, w), err(&truth, &a, w), err(&truth, &b, w));
        eprintln!("cone, shadows {shadows}: instance vs mesh {e:?}\n  vs reference: instance {ea:?}\n  mesh {eb:?}");
        // Measured (no shadows / shadows): instance vs mesh RMSE 0.033 / 0.041, α MAE 0.0031;
        // against the reference, instance 0.042 / 0.045, mesh 0.036 / 0.037. With path-length
        // compositing (issue "Foliage-accurate aggregates") the mesh's fell to RMSE 0.031 and
        // α MAE 0.0049 (from 0.0060) while the instance's, whose grid is turned against the
        // view, moved only to 0.0415 / 0.0075 (from 0.0422 / 0.0077): hence 1.4× and 1.5× (were
        // 1.25×); a wrong transform fails far beyond (the last check).
        assert!(e.rmse < 0.055 && e.alpha_mae < 0.006, "cone {e:?}");
        assert!(
            ea.rmse < 1.4 * eb.rmse + 0.002,
            "cone: instance {ea:?}, mesh {eb:?}"
        );
        assert!(
            ea.alpha_mae < 1.5 * eb.alpha_mae + 0.001,
            "cone: instance {ea:?}, mesh {eb:?}"
        );
        let ra = raster_render(&[&mesh], &[inst], &cam, shadows);
        let rb = raster_render(&[&moved], &[Instance::identity(0)], &cam, shadows);
        let e = err(&rb, &ra, w);
        eprintln!("raster, shadows {shadows}: {e:?}");
        // Measured: 0 (the same coverage; shading differences below the f16 target's step).
        assert!(e.rmse < 0.005 && e.alpha_mae < 0.0005, "raster {e:?}");
        let fa = hitex::render::reference::render_instanced(&[&mesh], &[inst], &cam, &sh);
        let e = err(&truth, &fa, w);
        eprintln!("reference, shadows {shadows}: {e:?}");
        // Measured: 0 (f64 throughout).
        assert!(e.rmse < 1e-4 && e.alpha_mae < 1e-5, "reference {e:?}");
    }
    // What a wrong transform costs, for scale: the instance unrotated.
    let wrong = Instance {
        rotation: DMat3::IDENTITY,
        ..inst
    };
    let a = cone(
        &Instanced {
            pyramids: vec![&p],
            instances: vec![wrong],
        },
        &settings(cam),
    );
    let b = cone(&Instanced::single(&q), &settings(cam));
    let e = err(&b, &a, w);
    eprintln!("cone, unrotated: {e:?}");
    assert!(
        e.rmse > 0.08 || e.alpha_mae > 0.02,
        "the test could not tell {e:?}"
    );
}

/// A plate at z = −1 and a marker at z = 0 off to the side, so its box is a unit deep.
fn plate_in_deep_box() -> Mesh {
    merge(&[
        quad(
            [-0.5, -0.5, -1.0],
            [0.5, -0.5, -1.0],
            [0.5, 0.5, -1.0],
            [-0.5, 0.5, -1.0],
        ),
        quad(
            [0.9, 0.9, 0.0],
            [1.0, 0.9, 0.0],
            [1.0, 1.0, 0.0],
            [0.9, 1.0, 0.0],
        ),
    ])
}

/// 32², looking down −z at the plates' centres.
fn head_on() -> Camera {
    Camera {
        eye: DVec3::new(0.0, 0.0, 4.0),
        target: DVec3::new(0.0, 0.0, -1.0),
        up: DVec3::Y,
        fov_y: 10.0,
        width: 32,
        height: 32,
    }
}

/// Two plates whose boxes overlap along the view: the instance entered first (A, red) lies
/// behind the other (B, green, turned 180° so its plate is at the front of its box). Depth order
/// shows green; compositing in order of entry would show red.
#[test]
fn overlapping_instances_composite_in_depth_order() {
    let mesh = plate_in_deep_box();
    let a = Instance {
        tint: [1.0, 0.0, 0.0],
        ..Instance::identity(0)
    };
    let b = Instance {
        rotation: rotation_from_degrees([0.0, 180.0, 0.0]),
        translation: DVec3::new(0.0, 0.0, -1.5),
        tint: [0.0, 1.0, 0.0],
        ..Instance::identity(0)
    };
    let cam = head_on();
    let p = gpu_pyramid(&GridMesh::fit(&mesh, 64).unwrap());
    let centre = |img: &[[f32; 4]]| {
        let (mut r, mut g) = (0.0, 0.0);
        for y in 12..20 {
            for x in 12..20 {
                let c = img[y * 32 + x];
                r += c[0];
                g += c[1];
            }
        }
        (r, g)
    };
    for order in [[a, b], [b, a]] {
        let (_, sh) = light(false, 4);
        let imgs = [
            (
                "cone",
                cone(
                    &Instanced {
                        pyramids: vec![&p],
                        instances: order.to_vec(),
                    },
                    &settings(cam),
                ),
            ),
            ("raster", raster_render(&[&mesh], &order, &cam, false)),
            (
                "reference",
                hitex::render::reference::render_instanced(&[&mesh], &order, &cam, &sh),
            ),
        ];
        for (what, img) in imgs {
            let (r, g) = centre(&img);
            eprintln!("{what}: red {r:.3}, green {g:.3}");
            assert!(
                g > 10.0 * r.max(1e-3) && g > 5.0,
                "{what}: red {r}, green {g}"
            );
        }
    }
    // The same instance twice: the two tie at every distance, and neither may wait for the other
    // forever (a stalled march leaves the plates transparent).
    let img = cone(
        &Instanced {
            pyramids: vec![&p],
            instances: vec![b, b],
        },
        &settings(cam),
    );
    let c = img[16 * 32 + 16];
    assert!(
        c[3] > 0.99 && c[1] > 0.1,
        "twice the same instance: centre {c:?}"
    );
    // The front plate alone is what shows: without B, A's red does.
    let img = cone(
        &Instanced {
            pyramids: vec![&p],
            instances: vec![a],
        },
        &settings(cam),
    );
    let (r, g) = centre(&img);
    assert!(r > 5.0 && g < 1e-3, "red {r}, green {g}");
}

/// The instanced shader against its mirror: bamboo instances turned, scaled and overlapping, on a
/// ground plate, at forced levels and auto, with and without shadows.
#[test]
fn instanced_shader_matches_mirror() {
    let Some(bunny) = shared_mesh("bunny_npm_lowres.obj") else {
        return;
    };
    let ground = quad(
        [-0.3, -0.1, -0.3],
        [0.3, -0.1, -0.3],
        [0.3, -0.1, 0.3],
        [-0.3, -0.1, 0.3],
    );
    let pb = gpu_pyramid(&GridMesh::fit(&bunny, 48).unwrap());
    let pg = gpu_pyramid(&GridMesh::fit(&ground, 32).unwrap());
    let (lo, hi) = bunny.bbox().unwrap();
    let c = (DVec3::from(lo) + DVec3::from(hi)) * 0.5;
    let mut instances = vec![Instance::identity(1)];
    for (i, (x, z, deg, s)) in [
        (0.0, 0.0, 0.0, 1.0),
        (0.06, -0.05, 70.0, 0.8),
        (-0.08, 0.04, 200.0, 1.2),
    ]
    .into_iter()
    .enumerate()
    {
        let rot = rotation_from_degrees([0.0, deg, 0.0]);
        instances.push(Instance {
            texture: 0,
            rotation: rot,
            scale: s,
            translation: DVec3::new(x, 0.0, z) - rot * c * s + c,
            tint: [1.0, 0.6 + 0.1 * i as f32, 0.8],
        });
    }
    let scene = Instanced {
        pyramids: vec![&pb, &pg],
        instances,
    };
    let (wlo, whi) = scene.world_box();
    let cam = Camera::default_for(wlo.into(), whi.into(), false, 40.0, 64, 64);
    for level in [Some(0), Some(2), None] {
        for shadows in [false, true] {
            let s = Settings {
                level,
                light: hitex::render::light::Light::shadows(shadows),
                ..settings(cam)
            };
            let g = cone(&scene, &s);
            let m = hitex::cpu::cone_march::render_instanced(&scene, &s);
            let bad = pixels_differing(&g, &m);
            let covered = g.iter().filter(|p| p[3] > 0.01).count();
            eprintln!(
                "level {level:?} shadows {shadows}: {bad} of {} pixels differ ({covered} covered)",
                g.len()
            );
            assert!(covered > 400, "the scene is in view");
            assert!(bad as f64 / g.len() as f64 <= 0.005, "{bad} pixels differ");
        }
    }
}

/// Instances whose boxes all overlap along the view, the nearest (green) listed last. Up to the
/// number the march keeps active at once (8) the nearest plate shows; with 12, some wait for a
/// slot and the oldest are finished first — an approximation (the order among them can be
/// wrong), but shader and mirror agree, every pixel is finite and the stack is opaque.
#[test]
fn more_overlapping_instances_than_active_slots() {
    let mesh = plate_in_deep_box();
    let p = gpu_pyramid(&GridMesh::fit(&mesh, 32).unwrap());
    let cam = head_on();
    for count in [8, 12] {
        // Instance i's plate at z = −1 − 0.05 i (all boxes overlap on [−1, −0.05 (count − 1)]);
        // the nearest, i = 0, is green, the rest red.
        let instances: Vec<Instance> = (0..count)
            .map(|i| Instance {
                translation: DVec3::new(0.0, 0.0, -0.05 * i as f64),
                tint: if i == 0 {
                    [0.0, 1.0, 0.0]
                } else {
                    [1.0, 0.0, 0.0]
                },
                ..Instance::identity(0)
            })
            .rev()
            .collect();
        let scene = Instanced {
            pyramids: vec![&p],
            instances,
        };
        let s = settings(cam);
        let g = cone(&scene, &s);
        let m = hitex::cpu::cone_march::render_instanced(&scene, &s);
        let bad = pixels_differing(&g, &m);
        assert!(bad <= 5, "{count}: {bad} pixels differ");
        assert!(g.iter().flatten().all(|c| c.is_finite()));
        let c = g[16 * 32 + 16];
        eprintln!("{count} instances: centre {c:?}");
        assert!(c[3] > 0.99, "{count}: centre {c:?}");
        if count <= 8 {
            assert!(c[1] > 5.0 * c[0], "{count}: centre {c:?}");
        }
    }
}

/// Shadows in a small grove: shadow rays from the ground start inside the ground's box and often
/// inside a clump's too (two instances at distance 0). The darkening the shadows bring (image
/// without minus image with) must match the reference's — a march that stalled on that tie
/// dropped most shadows.
#[test]
fn grove_shadows_match_the_reference() {
    let (text, ground, _) = hitex::gen::grove::grove(4, 2, "g");
    let sf =
        hitex::render::scene::SceneFile::parse("g.toml", &text, std::path::Path::new(".")).unwrap();
    let (bamboo, _) = hitex::gen::bamboo::generate(2, "none.mtl");
    let meshes = [
        Mesh::parse_obj("bamboo", bamboo.as_bytes(), None).unwrap(),
        Mesh::parse_obj("ground", ground.as_bytes(), None).unwrap(),
    ];
    let pyramids: Vec<_> = [(0, 96), (1, 64)]
        .map(|(i, n)| gpu_pyramid(&GridMesh::fit(&meshes[i], n).unwrap()))
        .into_iter()
        .collect();
    let scene = Instanced {
        pyramids: pyramids.iter().collect(),
        instances: sf.instances.clone(),
    };
    let (lo, hi) = scene.world_box();
    let c = (lo + hi) * 0.5;
    let cam = Camera {
        eye: c + DVec3::new(0.3, 1.5, 0.6).normalize() * ((hi - lo).x * 1.6),
        target: c,
        up: DVec3::Y,
        fov_y: 40.0,
        width: 96,
        height: 96,
    };
    let refs: Vec<&Mesh> = meshes.iter().collect();
    let sum = |img: &[[f32; 4]]| img.iter().map(|p| (p[0] + p[1] + p[2]) as f64).sum::<f64>();
    let mut dark = Vec::new();
    for (what, on, off) in [
        (
            "cone",
            cone(
                &scene,
                &Settings {
                    light: hitex::render::light::Light::shadows(true),
                    ..settings(cam)
                },
            ),
            cone(&scene, &settings(cam)),
        ),
        (
            "reference",
            hitex::render::reference::render_instanced(
                &refs,
                &sf.instances,
                &cam,
                &light(true, 2).1,
            ),
            hitex::render::reference::render_instanced(
                &refs,
                &sf.instances,
                &cam,
                &light(false, 2).1,
            ),
        ),
    ] {
        let d = sum(&off) - sum(&on);
        eprintln!("{what}: shadows darken the image by {d:.1}");
        dark.push(d);
    }
    assert!(dark[1] > 50.0, "the scene has shadows: {}", dark[1]);
    let ratio = dark[0] / dark[1];
    assert!(
        (0.75..1.33).contains(&ratio),
        "cone / reference darkening {ratio:.3}"
    );
}
