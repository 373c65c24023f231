//! The speed–error report (`hitex bench`, DESIGN "Measurements"): per scene and camera, the cone
//! march at several LOD biases and forced levels, the mesh raster at 1/4/16/64 samples and the
//! cone's ablations, each timed on the GPU (timestamp queries, warm, median of 5) and compared
//! with the reference ray tracer at 16×16 samples (cached on disk). Writes `report.md`,
//! `results.csv`, `speed_error.png` and the images.

use crate::error::Result;
use crate::gpu::context::GpuContext;
use crate::model::composite::Model;
use crate::render::camera::Camera;
use crate::render::cone_march::Renderer;
use crate::render::march_layout::Settings;
use crate::report::row::Row;
use crate::texture::grid::GridMesh;
use crate::texture::mesh::Mesh;
use anyhow::Context as _;
use glam::DVec3;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Reference cache files: magic, this version, then the key, size and linear RGBA f32.
const REF_MAGIC: &[u8; 8] = b"HTXREF\0\0";
const REF_VERSION: u32 = 1;
const RUNS: u32 = 6;

/// What `hitex bench` runs.
pub struct Options {
    /// The smoke-test subset.
    pub quick: bool,
    /// The report's folder.
    pub out: PathBuf,
    /// Scene names to run (all when None).
    pub scenes: Option<Vec<String>>,
    /// Where the shared meshes are.
    pub meshes: PathBuf,
}

struct SceneDef {
    name: &'static str,
    /// Relative to the shared mesh folder, or to the working directory when `local`.
    file: &'static str,
    local: bool,
    /// A generated grove of this many bamboo instances (`file` unused).
    grove: Option<u32>,
}

const SCENES: &[SceneDef] = &[
    SceneDef {
        name: "bunny",
        file: "stanford_bunny.obj",
        local: false,
        grove: None,
    },
    SceneDef {
        name: "dragon",
        file: "stanford_dragon_100k.obj",
        local: false,
        grove: None,
    },
    SceneDef {
        name: "armadillo",
        file: "stanford_armadillo_86k.obj",
        local: false,
        grove: None,
    },
    SceneDef {
        name: "bamboo",
        file: "assets/bamboo.obj",
        local: true,
        grove: None,
    },
    SceneDef {
        name: "grove16",
        file: "",
        local: true,
        grove: Some(16),
    },
    SceneDef {
        name: "grove256",
        file: "",
        local: true,
        grove: Some(256),
    },
    SceneDef {
        name: "grove1024",
        file: "",
        local: true,
        grove: Some(1024),
    },
];

/// The full run's scenes (grove16 is the quick run's small stand-in for the groves).
const FULL_SCENES: &[&str] = &[
    "bunny",
    "dragon",
    "armadillo",
    "bamboo",
    "grove256",
    "grove1024",
];

/// Scenes the quick run takes.
const QUICK_SCENES: &[&str] = &["bunny", "bamboo", "grove16"];

#[derive(Clone, Copy)]
enum Method {
    Cone {
        bias: f64,
        level: Option<u32>,
        isotropic: bool,
        exponential: bool,
        shadows: bool,
    },
    Raster(u32),
}

impl Method {
    fn cone(bias: f64) -> Self {
        Method::Cone {
            bias,
            level: None,
            isotropic: false,
            exponential: false,
            shadows: true,
        }
    }

    fn names(&self) -> (String, String) {
        match *self {
            Method::Raster(s) => ("raster".into(), format!("{s} spp")),
            Method::Cone {
                bias,
                level,
                isotropic,
                exponential,
                shadows,
            } => {
                let mut ablations = Vec::new();
                if isotropic {
                    ablations.push("isotropic");
                }
                if exponential {
                    ablations.push("exponential");
                }
                if !shadows {
                    ablations.push("no shadows");
                }
                if !ablations.is_empty() {
                    ("cone ablation".into(), ablations.join(" + "))
                } else if let Some(k) = level {
                    ("cone forced".into(), format!("level {k}"))
                } else {
                    ("cone".into(), format!("bias {bias:+}"))
                }
            }
        }
    }
}

fn methods(quick: bool) -> Vec<Method> {
    let mut m = Vec::new();
    let biases: &[f64] = if quick {
        &[0.0, 1.0]
    } else {
        &[-1.0, 0.0, 1.0, 2.0]
    };
    m.extend(biases.iter().map(|&b| Method::cone(b)));
    if !quick {
        m.extend((0..=4).map(|k| Method::Cone {
            bias: 0.0,
            level: Some(k),
            isotropic: false,
            exponential: false,
            shadows: true,
        }));
    }
    let samples: &[u32] = if quick { &[1, 16] } else { &[1, 4, 16, 64] };
    m.extend(samples.iter().map(|&s| Method::Raster(s)));
    let ab = |isotropic, exponential, shadows| Method::Cone {
        bias: 0.0,
        level: None,
        isotropic,
        exponential,
        shadows,
    };
    if !quick {
        m.push(ab(true, false, true));
        m.push(ab(false, true, true));
        m.push(ab(false, false, false));
    }
    m.push(ab(true, true, true));
    m
}

/// Cameras on the default view's line, at distances where the centre of the scene sees a cone
/// of about 2^k level-0 voxels (of size `h`): k = 0 (close), 2 (middle), 4 (far); `quick`: the
/// middle one only. Public so tests can hold the bench's views to their targets.
pub fn cameras(mesh: &Mesh, h: f64, size: u32, quick: bool) -> Vec<(&'static str, Camera)> {
    let (lo, hi) = mesh.bbox().unwrap();
    let base = Camera::default_for(lo, hi, false, 40.0, size, size);
    let c = (DVec3::from(lo) + DVec3::from(hi)) * 0.5;
    let dir = (base.eye - c).normalize();
    let at = |k: f64| {
        let d = 2f64.powf(k + 0.5) * h / base.pixel_angle();
        Camera {
            eye: c + dir * d,
            target: c,
            ..base
        }
    };
    let all = [("close", 0.0), ("middle", 2.0), ("far", 4.0)];
    all.iter()
        .filter(|(n, _)| !quick || *n == "middle")
        .map(|&(n, k)| (n, at(k)))
        .collect()
}

/// The light every method of the bench renders with (DESIGN defaults, shadows on).
const SUN: [f64; 3] = [0.3, 1.0, 0.5];
const IRRADIANCE: f64 = std::f64::consts::PI;
const AMBIENT: f64 = 0.1;

fn sun() -> DVec3 {
    DVec3::from(SUN).normalize()
}

fn light(shadows: bool) -> crate::render::light::Light {
    crate::render::light::Light {
        sun: sun(),
        irradiance: IRRADIANCE,
        ambient: AMBIENT,
        shadows,
    }
}

/// The cache key of a reference image: the scene, the camera, the samples and the light (a key
/// without shadows differs; one with shadows is the key of earlier reports).
fn reference_key(mesh_hash: u64, cam: &Camera, samples: u32, shadows: bool) -> u64 {
    use crate::texture::htex::fnv1a_extend as fnv;
    let mut h = crate::texture::htex::fnv1a(&mesh_hash.to_le_bytes());
    for v in [cam.eye, cam.target, cam.up] {
        for c in v.to_array() {
            h = fnv(h, &c.to_le_bytes());
        }
    }
    let light = [SUN[0], SUN[1], SUN[2], IRRADIANCE, AMBIENT];
    for v in [
        cam.fov_y,
        cam.width as f64,
        cam.height as f64,
        samples as f64,
    ]
    .into_iter()
    .chain(light)
    {
        h = fnv(h, &v.to_le_bytes());
    }
    if !shadows {
        h = fnv(h, b"no shadows");
    }
    h
}

fn load_reference(path: &Path, key: u64, w: u32, h: u32) -> Option<Vec<[f32; 4]>> {
    let b = std::fs::read(path).ok()?;
    let n = w as usize * h as usize;
    let head = 8 + 4 + 8 + 8;
    if b.len() != head + n * 16 + 8 || &b[..8] != REF_MAGIC {
        return None;
    }
    let u32_at = |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().unwrap());
    let u64_at = |i: usize| u64::from_le_bytes(b[i..i + 8].try_into().unwrap());
    if u32_at(8) != REF_VERSION || u64_at(12) != key || u32_at(20) != w || u32_at(24) != h {
        return None;
    }
    let body = &b[..head + n * 16];
    if u64_at(head + n * 16) != crate::texture::htex::fnv1a(body) {
        return None;
    }
    let f: Vec<f32> = bytemuck::pod_collect_to_vec(&b[head..head + n * 16]);
    Some(
        f.chunks_exact(4)
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect(),
    )
}

fn save_reference(path: &Path, key: u64, w: u32, h: u32, img: &[[f32; 4]]) -> Result<()> {
    let mut b = Vec::with_capacity(36 + img.len() * 16);
    b.extend_from_slice(REF_MAGIC);
    b.extend_from_slice(&REF_VERSION.to_le_bytes());
    b.extend_from_slice(&key.to_le_bytes());
    b.extend_from_slice(&w.to_le_bytes());
    b.extend_from_slice(&h.to_le_bytes());
    b.extend_from_slice(bytemuck::cast_slice(img));
    let sum = crate::texture::htex::fnv1a(&b);
    b.extend_from_slice(&sum.to_le_bytes());
    crate::output::write_atomic(path, &b)
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Runs the report; returns its rows.
pub fn run(opts: &Options) -> Result<Vec<Row>> {
    let names: Vec<&str> = match &opts.scenes {
        Some(s) => {
            for n in s {
                let file = crate::render::scene::is_scene_file(Path::new(n))
                    || crate::render::gltf::is_gltf(Path::new(n));
                if file && !Path::new(n).exists() {
                    crate::bail_input!("{n}: no such scene file");
                }
                if !file && !SCENES.iter().any(|d| d.name == n) {
                    crate::bail_input!(
                        "unknown scene '{n}' (the bench has {}, or give a .toml scene file or a .gltf / .glb)",
                        SCENES.iter().map(|d| d.name).collect::<Vec<_>>().join(", ")
                    );
                }
            }
            s.iter().map(String::as_str).collect()
        }
        None if opts.quick => QUICK_SCENES.to_vec(),
        None => FULL_SCENES.to_vec(),
    };
    let out = &opts.out;
    for d in [out.clone(), out.join("images"), out.join("cache")] {
        std::fs::create_dir_all(&d).with_context(|| {
            format!(
                "report folder {}: cannot create {}",
                out.display(),
                d.display()
            )
        })?;
    }
    let probe = out.join(".write-test");
    std::fs::write(&probe, b"")
        .with_context(|| format!("report folder {}: not writable", out.display()))?;
    let _ = std::fs::remove_file(&probe);
    let (resolution, size, ref_samples) = if opts.quick {
        (256, 256, 8)
    } else {
        (512, 512, 16)
    };
    let ctx = GpuContext::new()?;
    eprintln!("hitex: bench on {}", ctx.adapter_line());
    let pipes = crate::build::pipelines::Pipelines::new(&ctx)?;
    let cone = Renderer::new(&ctx)?;
    let raster = crate::render::raster::Raster::new(&ctx)?;
    let mut rows = Vec::new();
    let mut notes = Vec::new();
    let bench = Bench {
        ctx: &ctx,
        cone: &cone,
        raster: &raster,
        out,
        size,
        quick: opts.quick,
    };
    for name in names {
        if crate::render::scene::is_scene_file(Path::new(name))
            || crate::render::gltf::is_gltf(Path::new(name))
        {
            // A user's scene file (or glTF scene): the DESIGN default camera on its world box.
            let path = PathBuf::from(name);
            let label = path
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("scene")
                .to_string();
            let default = |lo: DVec3, hi: DVec3, size: u32, _quick: bool| {
                vec![(
                    "default".to_string(),
                    Camera::default_for(lo.into(), hi.into(), false, 40.0, size, size),
                )]
            };
            scene_file(
                &bench, &pipes, &label, &path, &default, false, &mut rows, &mut notes,
            )?;
            continue;
        }
        let def = SCENES.iter().find(|d| d.name == name).unwrap();
        if let Some(count) = def.grove {
            grove(&bench, &pipes, name, count, &mut rows, &mut notes)?;
            continue;
        }
        let path = if def.local {
            PathBuf::from(def.file)
        } else {
            opts.meshes.join(def.file)
        };
        if !path.exists() {
            eprintln!(
                "hitex: bench: skipping {name}: {} not found",
                path.display()
            );
            notes.push(format!("{name}: skipped, {} not found", path.display()));
            continue;
        }
        let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
        let mesh_hash = crate::texture::htex::fnv1a(&bytes);
        let mesh = Mesh::load_obj(&path)?;
        let gm = GridMesh::fit(&mesh, resolution)?;
        // The pyramid, built once and cached as .htex (rebuilt when unreadable or stale).
        let htex = out
            .join("cache")
            .join(format!("{name}-{resolution}-{mesh_hash:016x}.htex"));
        // Its build time per stage sits beside it, so a cached run still reports it.
        let times = htex.with_extension("build.json");
        let t = Instant::now();
        let cached = crate::texture::htex::load(&htex).ok().zip(
            std::fs::read(&times)
                .ok()
                .and_then(|b| serde_json::from_slice::<Vec<(String, f64)>>(&b).ok()),
        );
        let (p, wall_ms) = match cached {
            Some(c) => c,
            None => {
                let gp = crate::texture::pyramid::build(&ctx, &pipes, &gm).map_err(|e| {
                    crate::texture::fit::with_largest(&ctx, &pipes, &mesh, resolution, e)
                })?;
                let p = gp.download(&ctx)?;
                crate::texture::htex::save(&htex, &p)?;
                crate::output::write_atomic(
                    &times,
                    &serde_json::to_vec(&gp.wall_ms).map_err(anyhow::Error::from)?,
                )?;
                (p, gp.wall_ms.clone())
            }
        };
        let total: f64 = wall_ms.iter().map(|(_, m)| m).sum();
        let stages: Vec<String> = wall_ms.iter().map(|(k, m)| format!("{k} {m:.0}")).collect();
        notes.push(format!(
            "{name}: {} triangles, built at {resolution} in {total:.0} ms ({} ms; {} levels, {} voxels at level 0)",
            mesh.triangles.len(),
            stages.join(", "),
            p.levels.len(),
            p.levels[0].voxels()
        ));
        eprintln!(
            "hitex: bench: {name} ({} triangles), pyramid ready in {:.1} s",
            mesh.triangles.len(),
            t.elapsed().as_secs_f64()
        );
        let scene = cone.upload(&ctx, &p)?;
        for (cam_name, cam) in cameras(&mesh, gm.grid.h, size, opts.quick) {
            let render = |sh: &crate::render::reference::Shading| {
                crate::render::reference::render(&mesh, &cam, sh)
            };
            let label = format!("{name}/{cam_name}");
            let key = |s| reference_key(mesh_hash, &cam, s, true);
            let reference = bench.reference(key(ref_samples), &label, ref_samples, true, render)?;
            notes.push(bench.noise(
                &reference,
                key(2 * ref_samples),
                &label,
                ref_samples,
                true,
                render,
            )?);
            crate::render::image::save(
                &out.join("images")
                    .join(format!("{name}_{cam_name}_reference.png")),
                &reference,
                size,
                size,
            )?;
            bench.measure(
                &scene,
                &[&mesh],
                &[crate::render::scene::Instance::identity(0)],
                name,
                cam_name,
                &cam,
                &reference,
                &methods(opts.quick),
                true,
                RUNS,
                &mut rows,
            )?;
        }
    }
    notes.extend(growth(&rows, "grove256", "grove1024"));
    if rows.is_empty() {
        crate::bail_input!("no scene could be run ({})", notes.join("; "));
    }
    write_csv(&out.join("results.csv"), &rows)?;
    crate::output::write_atomic(
        &out.join("report.md"),
        report(
            &rows,
            &notes,
            &ctx.adapter_line(),
            opts.quick,
            size,
            ref_samples,
        )
        .as_bytes(),
    )?;
    crate::report::plot::speed_error(&out.join("speed_error.png"), &rows)?;
    Ok(rows)
}

/// What every measurement shares: the device, the renderers, where images go.
struct Bench<'a> {
    ctx: &'a GpuContext,
    cone: &'a Renderer,
    raster: &'a crate::render::raster::Raster,
    out: &'a Path,
    size: u32,
    quick: bool,
}

impl Bench<'_> {
    /// Renders every method from one camera, times each (median of the warm runs) and compares
    /// it with the reference.
    #[allow(clippy::too_many_arguments)]
    fn measure(
        &self,
        scene: &crate::render::cone_march::GpuScene,
        meshes: &[&Mesh],
        instances: &[crate::render::scene::Instance],
        name: &str,
        cam_name: &str,
        cam: &Camera,
        reference: &[[f32; 4]],
        methods: &[Method],
        shadows: bool,
        runs: u32,
        rows: &mut Vec<Row>,
    ) -> Result<()> {
        let (ctx, size) = (self.ctx, self.size);
        let gmesh = self
            .raster
            .upload_instanced(ctx, meshes, instances, cam.eye)?;
        for m in methods {
            let (method, variant) = m.names();
            let (img, times, levels) = match *m {
                Method::Raster(s) => {
                    let sh = crate::render::raster::Shading {
                        light: light(shadows),
                        samples: s,
                    };
                    let (img, t) = self.raster.render(ctx, &gmesh, cam, &sh, runs)?;
                    (img, t, String::new())
                }
                // Without shadows everywhere, the cone's no-shadow ablation is its plain row.
                Method::Cone { shadows: false, .. } if !shadows => continue,
                Method::Cone {
                    bias,
                    level,
                    isotropic,
                    exponential,
                    shadows: cone_shadows,
                } => {
                    let s = Settings {
                        camera: *cam,
                        level,
                        lod_bias: bias,
                        model: if exponential {
                            Model::Exponential
                        } else {
                            Model::Correlated
                        },
                        isotropic,
                        light: light(shadows && cone_shadows),
                    };
                    let (img, t) = self.cone.render(ctx, scene, &s, runs)?;
                    let (k0, k1) = crate::render::cone_march::levels_used(scene, &s);
                    (img, t, format!("{k0}-{k1}"))
                }
            };
            // Warm: the first run is left out.
            let ms = median(times.into_iter().skip(1).collect());
            let err = crate::report::metrics::compare(reference, &img, size, size)?;
            let file = format!("{name}_{cam_name}_{method}_{variant}.png")
                .replace([' ', '+'], "_")
                .replace("__", "_");
            crate::render::image::save(&self.out.join("images").join(file), &img, size, size)?;
            eprintln!(
                "hitex: bench: {name}/{cam_name} {method} {variant}: {ms:.1} ms, FLIP {:.4}",
                err.flip
            );
            rows.push(Row {
                scene: name.into(),
                camera: cam_name.into(),
                method,
                variant,
                gpu_ms: ms,
                levels,
                err,
            });
        }
        Ok(())
    }

    /// The reference from the cache, or rendered and cached.
    fn reference(
        &self,
        key: u64,
        label: &str,
        samples: u32,
        shadows: bool,
        render: impl FnOnce(&crate::render::reference::Shading) -> Vec<[f32; 4]>,
    ) -> Result<Vec<[f32; 4]>> {
        let size = self.size;
        let rpath = self.out.join("cache").join(format!("ref-{key:016x}.bin"));
        if let Some(r) = load_reference(&rpath, key, size, size) {
            return Ok(r);
        }
        if rpath.exists() {
            eprintln!(
                "hitex: bench: {} is stale or damaged; recomputing",
                rpath.display()
            );
        }
        let t = Instant::now();
        let sh = crate::render::reference::Shading {
            light: light(shadows),
            samples,
        };
        let r = render(&sh);
        eprintln!(
            "hitex: bench: reference {label} at {samples}×{samples} in {:.1} s",
            t.elapsed().as_secs_f64()
        );
        save_reference(&rpath, key, size, size, &r)?;
        Ok(r)
    }
}

impl Bench<'_> {
    /// The reference's own noise, as a line of the report: its error against itself at twice
    /// the samples per axis (`key2`, cached like it).
    fn noise(
        &self,
        reference: &[[f32; 4]],
        key2: u64,
        label: &str,
        samples: u32,
        shadows: bool,
        render: impl FnOnce(&crate::render::reference::Shading) -> Vec<[f32; 4]>,
    ) -> Result<String> {
        let finer = self.reference(key2, label, 2 * samples, shadows, render)?;
        let e = crate::report::metrics::compare(&finer, reference, self.size, self.size)?;
        let s2 = 2 * samples;
        Ok(format!(
            "{label}: reference at {samples}×{samples} samples; its own noise (against {s2}×{s2}): FLIP {:.4}, RMSE {:.4}",
            e.flip, e.rmse
        ))
    }
}

/// The grove of `count` bamboo instances (`hitex gen grove`, seed 1), written into the cache
/// folder and rendered by every method from inside the grove and from far above.
fn grove(
    b: &Bench,
    pipes: &crate::build::pipelines::Pipelines,
    name: &str,
    count: u32,
    rows: &mut Vec<Row>,
    notes: &mut Vec<String>,
) -> Result<()> {
    let dir = b.out.join("cache");
    let stem = format!("grove{count}");
    let (text, ground, ground_mtl) = crate::gen::grove::grove(count, 1, &stem);
    let (bamboo, bamboo_mtl) = crate::gen::bamboo::generate(1, &format!("{stem}.bamboo.mtl"));
    for (file, body) in [
        (format!("{stem}.bamboo.mtl"), &bamboo_mtl),
        (format!("{stem}.bamboo.obj"), &bamboo),
        (format!("{stem}.ground.mtl"), &ground_mtl),
        (format!("{stem}.ground.obj"), &ground),
        (format!("{stem}.toml"), &text),
    ] {
        crate::output::write_atomic(&dir.join(file), body.as_bytes())?;
    }
    let cameras = move |lo: DVec3, hi: DVec3, size: u32, quick: bool| {
        let c = (lo + hi) * 0.5;
        let width = hi.x - lo.x;
        // Inside: eye height 1.7 above the ground near the middle, looking uphill, a little up.
        let (ex, ez) = (0.37, 0.5 + width * 0.12);
        let ey = crate::gen::grove::grove_height(ex, ez, (count as f64).sqrt().ceil() * 2.0) + 1.7;
        let eye = DVec3::new(ex, ey, ez);
        let inside = Camera {
            eye,
            target: eye + DVec3::new(0.15, 0.3, -1.0),
            up: DVec3::Y,
            fov_y: 60.0,
            width: size,
            height: size,
        };
        let above = Camera {
            eye: c + DVec3::new(0.3, 1.5, 0.6).normalize() * (width * 1.4),
            target: c,
            up: DVec3::Y,
            fov_y: 40.0,
            width: size,
            height: size,
        };
        if quick {
            vec![("above".to_string(), above)]
        } else {
            vec![("inside".to_string(), inside), ("above".to_string(), above)]
        }
    };
    scene_file(
        b,
        pipes,
        name,
        &dir.join(format!("{stem}.toml")),
        &cameras,
        true,
        rows,
        notes,
    )
}

type Cameras<'a> = &'a dyn Fn(DVec3, DVec3, u32, bool) -> Vec<(String, Camera)>;

/// A scene file of instances or a glTF (every texture a mesh), each camera's pyramids built at
/// what `--resolution auto` picks for it, every method measured.
#[allow(clippy::too_many_arguments)]
fn scene_file(
    b: &Bench,
    pipes: &crate::build::pipelines::Pipelines,
    name: &str,
    path: &Path,
    cameras: Cameras,
    both: bool,
    rows: &mut Vec<Row>,
    notes: &mut Vec<String>,
) -> Result<()> {
    // Loaded as every command loads a scene (a scene file, or a glTF's meshes and placements).
    // The reference cache's key hashes what was loaded, every mesh and placement, so a changed
    // mesh or buffer file beside the scene invalidates it.
    let scene = crate::render::textures::Textures::load(path)?;
    for w in &scene.warnings {
        eprintln!("hitex: warning: {w}");
    }
    use crate::texture::htex::fnv1a_extend as fnv;
    let mut hash = crate::texture::htex::fnv1a(b"scene");
    let (mut meshes, mut specs) = (Vec::new(), Vec::new());
    for t in scene.textures {
        let Some(mesh) = t.mesh else {
            crate::bail_input!(
                "{name}: texture \"{}\" is a .htex; the bench needs every texture's mesh",
                t.name
            );
        };
        hash = fnv(hash, bytemuck::cast_slice(&mesh.positions));
        hash = fnv(hash, bytemuck::cast_slice(&mesh.triangles));
        hash = fnv(hash, bytemuck::cast_slice(&mesh.face_albedo));
        hash = fnv(hash, &t.resolution.unwrap_or(0).to_le_bytes());
        specs.push((t.name, t.resolution));
        meshes.push(mesh);
    }
    let instances = scene.instances;
    for i in &instances {
        hash = fnv(hash, &i.texture.to_le_bytes());
        hash = fnv(hash, bytemuck::cast_slice(&i.rotation.to_cols_array()));
        hash = fnv(hash, bytemuck::cast_slice(&[i.scale]));
        hash = fnv(hash, bytemuck::cast_slice(&i.translation.to_array()));
        hash = fnv(hash, bytemuck::cast_slice(&i.tint));
    }
    let triangles: u64 = instances
        .iter()
        .map(|i| meshes[i.texture as usize].triangles.len() as u64)
        .sum();
    let (lo, hi) = crate::render::scene::world_box(&instances, |t| {
        let (a, c) = meshes[t as usize].bbox().unwrap();
        (a.into(), c.into())
    });
    let size = b.size;
    let mesh_refs: Vec<&Mesh> = meshes.iter().collect();
    let samples = if b.quick { 4 } else { 8 };
    let mut methods: Vec<Method> = [-1.0, 0.0, 1.0].map(Method::cone).to_vec();
    if b.quick {
        methods = vec![Method::cone(0.0), Method::Raster(1), Method::Raster(16)];
    } else {
        methods.extend([1, 4, 16, 64].map(Method::Raster));
    }
    let cams = cameras(lo, hi, size, b.quick);
    // Pyramids by (texture, resolution): each camera gets what `--resolution auto` picks for it.
    // Built on the GPU and kept there: the scene arrays are assembled from them on the GPU.
    let mut built: Vec<((usize, u32), crate::texture::pyramid::GpuPyramid, f64)> = Vec::new();
    for (cam_name, cam) in cams {
        let cam_name = cam_name.as_str();
        let max = if b.quick { 256 } else { 1024 };
        let mut chosen = Vec::new();
        for (ti, mesh) in meshes.iter().enumerate() {
            let placed: Vec<&crate::render::scene::Instance> = instances
                .iter()
                .filter(|i| i.texture as usize == ti)
                .collect();
            let n = specs[ti].1.unwrap_or_else(|| {
                crate::render::scene::auto_resolution(mesh, &placed, &cam, max).0
            });
            if !built.iter().any(|(k, _, _)| *k == (ti, n)) {
                let t = Instant::now();
                let gm = GridMesh::fit(mesh, n)?;
                let p = crate::texture::pyramid::build(b.ctx, pipes, &gm)
                    .map_err(|e| crate::texture::fit::with_largest(b.ctx, pipes, mesh, n, e))?;
                built.push(((ti, n), p, t.elapsed().as_secs_f64() * 1e3));
            }
            chosen.push(n);
        }
        let pyramids: Vec<&crate::texture::pyramid::GpuPyramid> = chosen
            .iter()
            .enumerate()
            .map(|(ti, n)| &built.iter().find(|(k, _, _)| *k == (ti, *n)).unwrap().1)
            .collect();
        let scene = b.cone.upload_built(b.ctx, &pyramids, instances.clone())?;
        let build_ms: Vec<String> = chosen
            .iter()
            .enumerate()
            .map(|(ti, n)| {
                let ms = built.iter().find(|(k, _, _)| *k == (ti, *n)).unwrap().2;
                format!("{} at {n} ({ms:.0} ms)", specs[ti].0)
            })
            .collect();
        notes.push(format!(
            "{name}/{cam_name}: {} instances = {triangles} triangles; textures (auto resolution for this camera) {}; one pyramid per texture, {} MiB on the GPU; top grid {:?}",
            instances.len(),
            build_ms.join(", "),
            scene.bytes >> 20,
            scene.top.dims
        ));
        // Every grove view with and without shadows: shadow maps and shadow cones are measured
        // apart from the level of detail.
        for shadows in [true, false].into_iter().take(if both { 2 } else { 1 }) {
            let cam_label = if shadows {
                cam_name.to_string()
            } else {
                format!("{cam_name} no shadows")
            };
            let cam_name = cam_label.as_str();
            let render = |sh: &crate::render::reference::Shading| {
                crate::render::reference::render_instanced(&mesh_refs, &instances, &cam, sh)
            };
            let label = format!("{name}/{cam_name}");
            let key = |s| reference_key(hash, &cam, s, shadows);
            let reference = b.reference(key(samples), &label, samples, shadows, render)?;
            notes.push(b.noise(
                &reference,
                key(2 * samples),
                &label,
                samples,
                shadows,
                render,
            )?);
            crate::render::image::save(
                &b.out
                    .join("images")
                    .join(format!("{name}_{cam_name}_reference.png")),
                &reference,
                size,
                size,
            )?;
            // Fewer runs: a raster of 10⁷ triangles takes seconds here.
            b.measure(
                &scene, &mesh_refs, &instances, name, cam_name, &cam, &reference, &methods,
                shadows, 3, rows,
            )?;
        }
    }
    Ok(())
}

/// How each method's time grows from the smaller grove to the larger, per camera.
pub fn growth(rows: &[Row], small: &str, large: &str) -> Vec<String> {
    let mut out = Vec::new();
    for cam in ["inside", "above"] {
        let at = |scene: &str, method: &str, variant: &str| {
            rows.iter()
                .find(|r| {
                    r.scene == scene
                        && r.camera == cam
                        && r.method == method
                        && r.variant == variant
                })
                .map(|r| r.gpu_ms)
        };
        let mut parts = Vec::new();
        for (method, variant) in [
            ("cone", "bias +0"),
            ("raster", "1 spp"),
            ("raster", "16 spp"),
        ] {
            if let (Some(a), Some(b)) = (at(small, method, variant), at(large, method, variant)) {
                parts.push(format!(
                    "{method} {variant} {a:.0} → {b:.0} ms (×{:.2})",
                    b / a
                ));
            }
        }
        if !parts.is_empty() {
            out.push(format!("{small} → {large}, {cam}: {}", parts.join("; ")));
        }
    }
    out
}

fn write_csv(path: &Path, rows: &[Row]) -> Result<()> {
    let mut s = String::from("scene,camera,method,variant,gpu_ms,levels,flip,rmse,alpha_mae\n");
    for r in rows {
        writeln!(
            s,
            "{},{},{},{},{:.3},{},{:.5},{:.5},{:.6}",
            r.scene,
            r.camera,
            r.method,
            r.variant,
            r.gpu_ms,
            r.levels,
            r.err.flip,
            r.err.rmse,
            r.err.alpha_mae
        )
        .unwrap();
    }
    crate::output::write_atomic(path, s.as_bytes())
}

/// Per scene and camera: the cone at bias 0 (voxel ≈ pixel), the cheapest raster at equal or
/// better FLIP, and the time ratio.
pub fn headline(rows: &[Row]) -> Vec<String> {
    let mut out = Vec::new();
    let mut keys: Vec<(String, String)> = Vec::new();
    for r in rows {
        let k = (r.scene.clone(), r.camera.clone());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    for (scene, camera) in keys {
        let of = |r: &&Row| r.scene == scene && r.camera == camera;
        let Some(c) = rows
            .iter()
            .filter(of)
            .find(|r| r.method == "cone" && r.variant == "bias +0")
        else {
            continue;
        };
        let raster: Vec<&Row> = rows
            .iter()
            .filter(of)
            .filter(|r| r.method == "raster")
            .collect();
        let r16 = raster.iter().find(|r| r.variant == "16 spp");
        let matching = raster
            .iter()
            .filter(|r| r.err.flip <= c.err.flip)
            .min_by(|a, b| a.gpu_ms.total_cmp(&b.gpu_ms));
        let mut line = format!(
            "{scene}/{camera}: cone (bias 0, levels {}) FLIP {:.4}, RMSE {:.4}, {:.1} ms",
            c.levels, c.err.flip, c.err.rmse, c.gpu_ms
        );
        if let Some(r) = r16 {
            write!(
                line,
                "; raster 16 spp FLIP {:.4}, {:.1} ms ({:.2}× the cone's time)",
                r.err.flip,
                r.gpu_ms,
                r.gpu_ms / c.gpu_ms
            )
            .unwrap();
        }
        match matching {
            Some(m) => write!(
                line,
                "; cheapest raster at equal or better FLIP: {} ({:.1} ms, {:.2}×)",
                m.variant,
                m.gpu_ms,
                m.gpu_ms / c.gpu_ms
            )
            .unwrap(),
            None => write!(line, "; no raster setting is as accurate").unwrap(),
        }
        out.push(line);
    }
    out
}

fn report(
    rows: &[Row],
    notes: &[String],
    adapter: &str,
    quick: bool,
    size: u32,
    ref_samples: u32,
) -> String {
    let mut s = String::new();
    writeln!(s, "# hitex speed against error\n").unwrap();
    writeln!(
        s,
        "{} run on {adapter}; {size}×{size} images; error against the reference ray tracer at \
         {ref_samples}×{ref_samples} samples per pixel (shadows on); GPU time from timestamp \
         queries, median of {} warm runs. Regenerate: `hitex bench{} --out DIR`.\n",
        if quick { "Quick" } else { "Full" },
        RUNS - 1,
        if quick { " --quick" } else { "" }
    )
    .unwrap();
    for n in notes {
        writeln!(s, "- {n}").unwrap();
    }
    writeln!(s, "\n## Headline\n").unwrap();
    for l in headline(rows) {
        writeln!(s, "- {l}").unwrap();
    }
    writeln!(s, "\n## All results\n").unwrap();
    writeln!(
        s,
        "| scene | camera | method | variant | GPU ms | levels | FLIP | RMSE | mean |Δα| |\n|---|---|---|---|---:|---|---:|---:|---:|"
    )
    .unwrap();
    for r in rows {
        writeln!(
            s,
            "| {} | {} | {} | {} | {:.1} | {} | {:.4} | {:.4} | {:.5} |",
            r.scene,
            r.camera,
            r.method,
            r.variant,
            r.gpu_ms,
            r.levels,
            r.err.flip,
            r.err.rmse,
            r.err.alpha_mae
        )
        .unwrap();
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::metrics::ImageError;

    #[test]
    fn reference_cache_round_trips_and_refuses_damage() {
        let d = std::env::temp_dir().join(format!("hitex-refcache-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("r.bin");
        let img = vec![[0.25f32, 0.5, 0.75, 1.0]; 6];
        save_reference(&p, 42, 3, 2, &img).unwrap();
        assert_eq!(load_reference(&p, 42, 3, 2).unwrap(), img);
        assert!(load_reference(&p, 43, 3, 2).is_none(), "other key");
        assert!(load_reference(&p, 42, 2, 3).is_none(), "other size");
        let mut b = std::fs::read(&p).unwrap();
        b[40] ^= 1;
        std::fs::write(&p, &b).unwrap();
        assert!(load_reference(&p, 42, 3, 2).is_none(), "bit flip");
        std::fs::write(&p, &b[..b.len() - 3]).unwrap();
        assert!(load_reference(&p, 42, 3, 2).is_none(), "truncated");
        let mut b = std::fs::read(&p).unwrap();
        b.truncate(0);
        std::fs::write(&p, &b).unwrap();
        assert!(load_reference(&p, 42, 3, 2).is_none(), "empty");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn headline_finds_the_cheapest_raster_at_equal_error() {
        let e = |flip| ImageError {
            rmse: flip,
            alpha_mae: 0.0,
            alpha_max: 0.0,
            flip,
        };
        let row = |method: &str, variant: &str, ms, flip| Row {
            scene: "s".into(),
            camera: "c".into(),
            method: method.into(),
            variant: variant.into(),
            gpu_ms: ms,
            levels: "0-1".into(),
            err: e(flip),
        };
        let rows = vec![
            row("cone", "bias +0", 10.0, 0.03),
            row("raster", "1 spp", 5.0, 0.05),
            row("raster", "4 spp", 20.0, 0.02),
            row("raster", "16 spp", 40.0, 0.01),
        ];
        let h = headline(&rows);
        assert_eq!(h.len(), 1);
        assert!(
            h[0].contains("cheapest raster at equal or better FLIP: 4 spp (20.0 ms, 2.00×)"),
            "{}",
            h[0]
        );
        assert!(h[0].contains("4.00× the cone's time"), "{}", h[0]);
    }
}
