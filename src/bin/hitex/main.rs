//! The `hitex` command line (DESIGN "CLI"): parses arguments, calls the library, prints. Every
//! failure is one line on stderr and exit code 2.

mod args;
mod errors;

use anyhow::{bail, Result};
use args::*;
use clap::Parser;
use hitex::auto::AutoOr;
use hitex::build::pipelines::Pipelines;
use hitex::gpu::context::GpuContext;
use hitex::render::camera::Camera;
use hitex::render::textures::{BuildOptions, CullPolicy, Textures};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn main() {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) if !e.use_stderr() => e.exit(), // --help, --version
        Err(e) => {
            // clap adds usage lines; the contract is one line.
            let text = e.to_string();
            let first = text.lines().next().unwrap_or("bad arguments");
            let first = first.trim_start_matches("error: ");
            eprintln!("hitex: error: {first} (see hitex --help)");
            std::process::exit(2);
        }
    };
    if let Err(e) = run(cli) {
        eprintln!("hitex: error: {}", errors::message(&e));
        std::process::exit(2);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.cmd {
        Cmd::Render(args) => render(*args),
        Cmd::Stats {
            scene,
            resolution,
            beams,
            json,
        } => stats(scene, resolution, beams, json),
        Cmd::Build {
            mesh,
            resolution,
            cull_hidden,
            out,
        } => build(&mesh, resolution, cull_hidden == OnOff::On, &out),
        #[cfg(feature = "report")]
        Cmd::Bench {
            quick,
            scenes,
            meshes,
            out,
        } => {
            let t = Instant::now();
            // The report folder, checked here so the error names the flag.
            let probe = out.join(".write-test");
            if let Err(e) = std::fs::create_dir_all(&out).and_then(|_| std::fs::write(&probe, b""))
            {
                bail!(
                    "--out {}: cannot write the report there ({e})",
                    out.display()
                );
            }
            let _ = std::fs::remove_file(&probe);
            let opts = hitex::report::bench::Options {
                quick,
                out: out.clone(),
                scenes,
                meshes,
            };
            let rows = hitex::report::bench::run(&opts)?;
            for l in hitex::report::bench::headline(&rows) {
                println!("{l}");
            }
            let (n, s) = (rows.len(), t.elapsed().as_secs_f64());
            eprintln!(
                "hitex: bench: {n} results in {s:.0} s, wrote {}",
                out.join("report.md").display()
            );
            Ok(())
        }
        #[cfg(feature = "viewer")]
        Cmd::View(args) => view(*args),
        #[cfg(feature = "report")]
        Cmd::Compare {
            reference,
            test,
            json,
        } => compare(&reference, &test, json),
        Cmd::Gen {
            what:
                GenCmd::Bamboo {
                    seed,
                    leaves_only,
                    out,
                },
        } => {
            let parts = if leaves_only {
                hitex::gen::bamboo::Parts::Leaves
            } else {
                hitex::gen::bamboo::Parts::All
            };
            let mtl = hitex::gen::bamboo::write_parts(seed, parts, &out)?;
            eprintln!("hitex: wrote {} and {}", out.display(), mtl.display());
            Ok(())
        }
        Cmd::Gen {
            what:
                GenCmd::Grating {
                    plates,
                    width,
                    turn,
                    shift,
                    out,
                },
        } => {
            let g = hitex::gen::grating::Grating {
                turn_deg: turn,
                shift,
                ..hitex::gen::grating::Grating::new(plates, width)
            };
            let cover = hitex::gen::grating::write(&g, &out)?;
            eprintln!(
                "hitex: wrote {} ({plates} plates, side {}; head-on coverage {cover:.4})",
                out.display(),
                g.side
            );
            Ok(())
        }
        Cmd::Gen {
            what: GenCmd::Leaves { count, seed, out },
        } => {
            if count == 0 || count > 1 << 20 {
                bail!("--count {count}: use 1..=1048576 leaves");
            }
            let mtl = hitex::gen::clump::write(count, seed, &out)?;
            eprintln!("hitex: wrote {} and {}", out.display(), mtl.display());
            Ok(())
        }
        Cmd::Gen {
            what: GenCmd::Arcade { out },
        } => {
            let n = hitex::gen::arcade::write(&out)?;
            let [e, t] = [
                hitex::gen::arcade::INSIDE_EYE,
                hitex::gen::arcade::INSIDE_TARGET,
            ];
            eprintln!(
                "hitex: wrote {} ({n} triangles); inside view: --eye {},{},{} --target {},{},{}",
                out.display(),
                e[0],
                e[1],
                e[2],
                t[0],
                t[1],
                t[2]
            );
            Ok(())
        }
        Cmd::Gen {
            what: GenCmd::Stand { count, seed, out },
        } => {
            let s = hitex::gen::stand::Stand::new(count, seed);
            let cover = hitex::gen::stand::write(&s, &out)?;
            eprintln!(
                "hitex: wrote {} ({count} cylinders; coverage along z {cover:.4})",
                out.display()
            );
            Ok(())
        }
        Cmd::Gen {
            what: GenCmd::Grove { count, seed, out },
        } => {
            if count == 0 || count > 1 << 20 {
                bail!("--count {count}: use 1..=1048576 instances");
            }
            hitex::gen::grove::write(count, seed, &out)?;
            eprintln!(
                "hitex: wrote {} ({count} bamboo instances) and the meshes it names beside it",
                out.display()
            );
            Ok(())
        }
    }
}

/// The scene named on the command line (or the default), loaded, with its name.
fn load(scene: Option<PathBuf>) -> Result<(Textures, String)> {
    let path = scene.unwrap_or_else(|| PathBuf::from(DEFAULT_SCENE));
    let scene = Textures::load(&path)?;
    for w in &scene.warnings {
        eprintln!("hitex: warning: {w}");
    }
    Ok((scene, path.display().to_string()))
}

/// The device and the build's pipelines. The adapter is named once the command succeeded (a
/// failing command prints one line).
fn gpu() -> Result<(GpuContext, Pipelines)> {
    let ctx = GpuContext::new()?;
    let pipes = Pipelines::new(&ctx)?;
    Ok((ctx, pipes))
}

/// The warnings and timings of a build a user should see.
fn report_builds(reports: &[hitex::render::textures::TextureReport], max: u32) {
    for r in reports {
        let why = r
            .lowered
            .as_ref()
            .map(|w| format!(": {w}"))
            .unwrap_or_default();
        if let (Some(n), Some(d)) = (r.resolution, r.auto_distance) {
            eprintln!(
                "hitex: {}: --resolution auto chose {n} (nearest point at {d:.4}, max {max}){why}",
                r.name
            );
        } else if let (Some(n), true) = (r.resolution, r.lowered.is_some()) {
            eprintln!("hitex: {}: --resolution auto chose {n}{why}", r.name);
        }
        if r.degenerate > 0 {
            eprintln!(
                "hitex: warning: {}: dropped {} degenerate triangles",
                r.name, r.degenerate
            );
        }
        if r.resolution.is_some() && r.triangles == 0 {
            eprintln!(
                "hitex: warning: {}: only degenerate triangles; the pyramid is empty",
                r.name
            );
        }
        let total: f64 = r.wall_ms.iter().map(|(_, ms)| ms).sum();
        if total > 1000.0 {
            let stages: Vec<String> = r
                .wall_ms
                .iter()
                .map(|(k, ms)| format!("{k} {ms:.0} ms"))
                .collect();
            eprintln!(
                "hitex: built {} in {total:.0} ms ({})",
                r.name,
                stages.join(", ")
            );
        }
    }
}

#[cfg(feature = "viewer")]
fn view(a: ViewArgs) -> Result<()> {
    if let Some(p) = &a.screenshot {
        hitex::render::image::kind(p)?;
    }
    if a.frames == 0 {
        bail!("--frames must be at least 1");
    }
    a.look.check()?;
    // Before any build: with no display there is nothing to show it in.
    hitex::viewer::check_display()?;
    let (textures, name) = load(a.scene.clone())?;
    if let Some(t) = textures.textures.iter().find(|t| t.culled()) {
        bail!("{name}: texture \"{}\" is culled; the viewer's camera can go anywhere, so it needs an unculled one (hitex build without --cull-hidden)", t.name);
    }
    let (lo, hi) = textures.world_box();
    let camera = Camera::default_for(lo, hi, false, 40.0, a.size.0, a.size.1);
    Ok(hitex::viewer::run(hitex::viewer::Options {
        name,
        textures,
        resolution: a.look.resolution,
        max_resolution: a.look.max_resolution,
        settings: a.look.settings(camera, std::f64::consts::PI, 0.1),
        size: a.size,
        screenshot: a.screenshot,
        frames: a.frames,
    })?)
}

#[cfg(feature = "report")]
fn compare(reference: &Path, test: &Path, json: bool) -> Result<()> {
    let load = |p: &Path| {
        if !p.exists() {
            bail!("{}: no such file", p.display());
        }
        Ok(hitex::render::image::load(p)?)
    };
    let (a, aw, ah) = load(reference)?;
    let (b, bw, bh) = load(test)?;
    if (aw, ah) != (bw, bh) {
        bail!(
            "{} is {aw}x{ah} but {} is {bw}x{bh}: images of different sizes cannot be compared",
            reference.display(),
            test.display()
        );
    }
    let e = hitex::report::metrics::compare(&a, &b, aw, ah)?;
    if json {
        println!("{}", serde_json::to_string(&e)?);
    } else {
        println!(
            "rmse {:.6}  alpha_mae {:.6}  alpha_max {:.6}  flip {:.6}",
            e.rmse, e.alpha_mae, e.alpha_max, e.flip
        );
    }
    Ok(())
}

fn stats(scene: Option<PathBuf>, resolution: u32, beams: bool, json: bool) -> Result<()> {
    hitex::texture::grid::check_resolution(resolution)?;
    let t = Instant::now();
    let (textures, name) = load(scene)?;
    let one_mesh = textures.textures.len() == 1 && textures.textures[0].mesh.is_some();
    if beams && !one_mesh {
        bail!("{name}: --beams needs the mesh (the truth is measured on one mesh's triangles)");
    }
    let load_ms = t.elapsed().as_secs_f64() * 1e3;
    let (ctx, pipes) = gpu()?;
    let file = hitex::render::scene::is_scene_file(Path::new(&name))
        || hitex::render::gltf::is_gltf(Path::new(&name));
    let report = hitex::report::stats::scene_stats(
        &ctx, &pipes, textures, &name, file, resolution, beams, load_ms,
    )?;
    eprintln!("hitex: adapter {}", ctx.adapter_line());
    if let Some(n) = report["degenerate_triangles"].as_u64().filter(|n| *n > 0) {
        eprintln!("hitex: warning: {name}: dropped {n} degenerate triangles");
    }
    if json {
        println!("{report}");
    } else {
        print!("{}", hitex::report::stats::format_scene(&report));
    }
    Ok(())
}

fn build(mesh: &Path, resolution: u32, cull: bool, out: &Path) -> Result<()> {
    hitex::texture::grid::check_resolution(resolution)?;
    let (mut textures, name) = load(Some(mesh.to_path_buf()))?;
    let to_scene = hitex::render::scene::is_scene_file(out);
    if hitex::render::gltf::is_gltf(mesh) {
        let one = textures.textures.len() == 1
            && textures.instances.len() == 1
            && textures.instances[0] == hitex::render::scene::Instance::identity(0);
        if !one && !to_scene {
            bail!(
                "{name}: {} meshes placed by {} nodes: give -o OUT.toml (one .htex per mesh \
                 beside a scene file that places them)",
                textures.textures.len(),
                textures.instances.len()
            );
        }
    } else if to_scene {
        bail!(
            "-o {}: a scene file is written for a glTF input only",
            out.display()
        );
    } else if textures.textures.len() != 1 || textures.textures[0].mesh.is_none() {
        bail!("{name}: not a mesh; build takes one mesh (.obj, .gltf, .glb)");
    }
    let (ctx, pipes) = gpu()?;
    let t = Instant::now();
    let cull = if cull {
        CullPolicy::On
    } else {
        CullPolicy::Off
    };
    let opts = BuildOptions {
        resolution: AutoOr::Value(resolution),
        cull,
        ..Default::default()
    };
    let reports = textures.build(&ctx, &pipes, &opts)?;
    report_builds(&reports, resolution);
    if let Some(c) = &reports[0].culled {
        eprintln!(
            "hitex: culled {} hidden voxels (per level: {c:?})",
            c.iter().sum::<u64>()
        );
    }
    textures.download(&ctx)?;
    if to_scene {
        // OUT.toml and OUT.<k>.htex beside it, one per mesh; the scene file names them
        // relative to itself.
        let stem = out.file_stem().and_then(|s| s.to_str()).unwrap_or("scene");
        let dir = out.parent().filter(|p| !p.as_os_str().is_empty());
        let mut names = Vec::new();
        for (k, t) in textures.textures.iter().enumerate() {
            let file = format!("{stem}.{k}.htex");
            let path = dir.map_or(PathBuf::from(&file), |d| d.join(&file));
            hitex::texture::htex::save(&path, t.pyramid.as_ref().expect("downloaded"))?;
            names.push((format!("mesh {k}"), file));
        }
        let text = hitex::render::scene::scene_file_text(&names, &textures.instances);
        hitex::output::write_atomic(out, text.as_bytes())?;
        eprintln!("hitex: adapter {}", ctx.adapter_line());
        eprintln!(
            "hitex: wrote {} ({} textures as {stem}.K.htex beside it, {} instances) in {:.0} ms",
            out.display(),
            names.len(),
            textures.instances.len(),
            t.elapsed().as_secs_f64() * 1e3
        );
        return Ok(());
    }
    let p = textures.textures[0].pyramid.as_ref().expect("downloaded");
    hitex::texture::htex::save(out, p)?;
    eprintln!("hitex: adapter {}", ctx.adapter_line());
    let voxels: usize = p.levels.iter().map(|l| l.voxels()).sum();
    let ms = t.elapsed().as_secs_f64() * 1e3;
    eprintln!(
        "hitex: wrote {} ({} levels, {voxels} voxels) in {ms:.0} ms",
        out.display(),
        p.levels.len()
    );
    Ok(())
}

fn render(a: RenderArgs) -> Result<()> {
    let t_all = Instant::now();
    if a.normals == Normals::Smooth {
        bail!("--normals smooth is not supported by the renderers here (their normals come from the faces)");
    }
    hitex::render::image::kind(&a.out)?;
    for (name, v) in [
        ("--sun-irradiance", a.sun_irradiance),
        ("--ambient", a.ambient),
    ] {
        if !v.is_finite() {
            bail!("{name} must be finite");
        }
    }
    a.look.check()?;
    if !a.trace.is_empty() && a.method != Method::Cone {
        bail!("--trace follows the cone march; it needs --method cone");
    }
    let (w, h) = a.size;
    if let Some((x, y)) = a.trace.iter().find(|(x, y)| *x >= w || *y >= h) {
        bail!("--trace {x},{y}: outside the {w}x{h} image");
    }
    let (mut textures, name) = load(a.scene.clone())?;
    if a.method == Method::Cone {
        // Said before anything is built (a glTF may hold many meshes).
        hitex::render::march_layout::check_texture_count(textures.textures.len()).map_err(|e| {
            anyhow::anyhow!("{name}: {e} (--method raster or reference draw any number)")
        })?;
    }
    let (lo, hi) = textures.world_box();
    let mut camera = Camera::default_for(lo, hi, a.up_axis == UpAxis::Z, a.fov_y, w, h);
    camera.eye = a.eye.unwrap_or(camera.eye);
    camera.target = a.target.unwrap_or(camera.target);
    camera.up = a.up.unwrap_or(camera.up);
    camera.validate()?;
    let light = a.look.light(a.sun_irradiance, a.ambient);
    let mut json = json!({ "scene": name, "instances": textures.instances.len(), "triangles": textures.triangles() });
    if a.method != Method::Cone {
        let method = if a.method == Method::Raster {
            "raster"
        } else {
            "reference"
        };
        let file = hitex::render::scene::is_scene_file(Path::new(&name))
            || hitex::render::gltf::is_gltf(Path::new(&name));
        let meshes = textures.meshes().map_err(|t| match file {
            false => anyhow::anyhow!("{name}: --method {method} draws the mesh's triangles; give it the mesh, not a .htex"),
            true => anyhow::anyhow!("{name}: texture \"{t}\" is a .htex; --method {method} needs every texture's mesh"),
        })?;
        let samples = a.samples.unwrap_or(4);
        let is = &textures.instances;
        let (img, ms, what) = if a.method == Method::Raster {
            hitex::render::raster::supersampling(samples)?;
            let ctx = GpuContext::new()?;
            let r = hitex::render::raster::Raster::new(&ctx)?;
            let gm = r.upload_instanced(&ctx, &meshes, is, camera.eye)?;
            let sh = hitex::render::raster::Shading { light, samples };
            let (img, times) = r.render(&ctx, &gm, &camera, &sh, 2)?;
            eprintln!("hitex: adapter {}", ctx.adapter_line());
            (img, times.last().copied(), "render_gpu_ms")
        } else {
            if samples == 0 || samples > 64 {
                bail!("--samples {samples}: the reference takes 1..=64 (S×S per pixel)");
            }
            let t = Instant::now();
            let sh = hitex::render::reference::Shading { light, samples };
            let img = hitex::render::reference::render_instanced(&meshes, is, &camera, &sh);
            (img, Some(t.elapsed().as_secs_f64() * 1e3), "render_cpu_ms")
        };
        hitex::render::image::save(&a.out, &img, w, h)?;
        let t = ms.map(|m| format!(" in {m:.1} ms")).unwrap_or_default();
        eprintln!(
            "hitex: {method} {w}x{h} at {samples} samples{t}, wrote {}",
            a.out.display()
        );
        json["method"] = json!(method);
        json["samples"] = json!(samples);
        json[what] = json!(ms);
    } else {
        let (ctx, pipes) = gpu()?;
        let t_build = Instant::now();
        let cull = match a.cull_hidden {
            Cull::Auto => CullPolicy::Auto,
            Cull::On => CullPolicy::On,
            Cull::Off => CullPolicy::Off,
        };
        let max_resolution = a.look.max_resolution;
        let opts = BuildOptions {
            resolution: a.look.resolution,
            max_resolution,
            camera: Some(&camera),
            cull,
        };
        let reports = textures.build(&ctx, &pipes, &opts)?;
        report_builds(&reports, max_resolution);
        if let Some(k) = a.look.level.value() {
            let top = textures.levels() as u32 - 1;
            if k > top {
                return Err(hitex::error::Error::Level { level: k, top }.into());
            }
        }
        let built: Vec<_> = reports.iter().map(|r| json!({"name": r.name, "resolution": r.resolution,
            "build_ms": r.wall_ms.iter().map(|(k, v)| (k.clone(), json!(v))).collect::<serde_json::Map<_, _>>(),
            "culled": r.culled})).collect();
        json["build_wall_ms"] = json!(t_build.elapsed().as_secs_f64() * 1e3);
        let settings = a.look.settings(camera, a.sun_irradiance, a.ambient);
        let r = hitex::render::cone_march::Renderer::new(&ctx)?;
        let gs = textures.upload(&ctx, &r)?;
        let (img, times) = r.render(&ctx, &gs, &settings, 2)?;
        hitex::render::image::save(&a.out, &img, w, h)?;
        eprintln!("hitex: adapter {}", ctx.adapter_line());
        let (k0, k1) = hitex::render::cone_march::levels_used(&gs, &settings);
        let gpu_ms = times.last().copied();
        let t = gpu_ms.map_or("n/a".to_string(), |t| format!("{t:.1}"));
        eprintln!(
            "hitex: rendered {w}x{h} with levels {k0}..={k1}, GPU {t} ms, wrote {}",
            a.out.display()
        );
        if let ([one], [built]) = (&textures.textures[..], &built[..]) {
            // One texture: its keys at the top level, as scripts read them.
            if let Some(g) = one.grid() {
                json["grid"] = json!({"origin": g.origin, "voxel_size": g.h, "dims": g.dims});
            }
            json["build_ms"] = built["build_ms"].clone();
            json["culled"] = built["culled"].clone();
            json["resolution"] = json!(one.resolution);
            json["levels"] = json!(one
                .level_sizes()
                .iter()
                .enumerate()
                .map(|(k, (v, b))| json!({"level": k, "voxels": v, "bytes": b}))
                .collect::<Vec<_>>());
        }
        json["method"] = json!("cone");
        json["textures"] = json!(built);
        json["top_grid"] = json!(gs.top.dims);
        json["levels_used"] = json!([k0, k1]);
        json["render_gpu_ms"] = json!(gpu_ms);
        json["scene_bytes"] = json!(gs.bytes);
        if !a.trace.is_empty() {
            textures.download(&ctx)?;
            let scene = textures.instanced()?;
            let mut traces = Vec::new();
            for &(x, y) in &a.trace {
                let t = hitex::cpu::cone_march::trace_pixel(&scene, &settings, x, y);
                let shader = img[(y * w + x) as usize];
                if a.json {
                    traces.push(trace_json(x, y, &t, shader));
                } else {
                    print!("{}", trace_table(x, y, &t, shader));
                }
            }
            json["traces"] = json!(traces);
        }
    }
    if a.json {
        json["total_ms"] = json!(t_all.elapsed().as_secs_f64() * 1e3);
        println!("{json}");
    }
    Ok(())
}

/// One traced pixel as a table: the pixel (mirror and shader), then a row per composited voxel.
fn trace_table(x: u32, y: u32, t: &hitex::cpu::cone_march::PixelTrace, shader: [f32; 4]) -> String {
    let f4 = |p: [f32; 4]| format!("{:.4} {:.4} {:.4} {:.4}", p[0], p[1], p[2], p[3]);
    let mut s = format!(
        "pixel {x},{y}: mirror rgba {} (shader {}), sun visibility {:.3}\n",
        f4(t.rgba),
        f4(shader),
        t.visibility
    );
    s.push_str("  inst level voxel              t          met        axis closed alpha  T      normal                   spread n·l    diffuse\n");
    for c in &t.composites {
        let closed = c.closed.map_or("-".to_string(), |n| n.to_string());
        s.push_str(&format!(
            "  {:<4} {:<5} {:<18} {:<10.4} {:<10} {:<4} {:<6} {:<6.3} {:<6.3} {:<24} {:<6.3} {:<6.3} {:.3}\n",
            c.instance,
            c.level,
            format!("{},{},{}", c.voxel[0], c.voxel[1], c.voxel[2]),
            c.t,
            c.met.name(),
            c.axis,
            closed,
            c.alpha,
            c.transmittance,
            format!("{:.3},{:.3},{:.3}", c.normal.x, c.normal.y, c.normal.z),
            c.spread,
            c.n_dot_l,
            c.diffuse
        ));
    }
    s
}

/// One traced pixel for `--json`.
fn trace_json(
    x: u32,
    y: u32,
    t: &hitex::cpu::cone_march::PixelTrace,
    shader: [f32; 4],
) -> serde_json::Value {
    json!({
        "pixel": [x, y],
        "mirror_rgba": t.rgba,
        "shader_rgba": shader,
        "sun_visibility": t.visibility,
        "composites": t.composites.iter().map(|c| json!({
            "instance": c.instance, "level": c.level, "voxel": c.voxel, "t": c.t,
            "met": c.met.name(), "axis": c.axis, "closed": c.closed,
            "alpha": c.alpha, "transmittance": c.transmittance,
            "normal": [c.normal.x, c.normal.y, c.normal.z], "spread": c.spread,
            "n_dot_l": c.n_dot_l, "diffuse": c.diffuse,
        })).collect::<Vec<_>>(),
    })
}
