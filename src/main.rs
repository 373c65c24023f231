//! The `hitex` command line (DESIGN "CLI"). Every failure is one line on stderr and exit code 2.

use anyhow::{bail, Result};
use clap::{Parser, Subcommand};
use hitex::gpu::GpuContext;
use hitex::grid::GridMesh;
use hitex::mesh::Mesh;
use std::path::{Path, PathBuf};
use std::time::Instant;

const DEFAULT_SCENE: &str = "assets/bamboo.obj";

#[derive(Parser)]
#[command(
    name = "hitex",
    version,
    about = "Hierarchical 3D texture builder and renderer"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Build the pyramid and print, per level, dims, voxels, bricks, bytes and GPU ms.
    Stats {
        /// Mesh (OBJ) or saved pyramid (.htex); defaults to assets/bamboo.obj.
        scene: Option<PathBuf>,
        /// Voxels along the longest side of the bounding box.
        #[arg(long, default_value_t = 256)]
        resolution: u32,
        /// Also measure beam transmittance (both compositing models vs rays at the triangles).
        #[arg(long)]
        beams: bool,
        /// Print one JSON object on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Build the pyramid of a mesh once and save it (.htex) for stats, render, view and bench.
    Build {
        mesh: PathBuf,
        #[arg(long, default_value_t = 256)]
        resolution: u32,
        /// Drop the payload of voxels no ray from outside the grid can reach.
        #[arg(long, value_enum, default_value_t = OnOff::Off)]
        cull_hidden: OnOff,
        #[arg(short = 'o', long)]
        out: PathBuf,
    },
    /// Generate a procedural scene.
    Gen {
        #[command(subcommand)]
        what: GenCmd,
    },
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum OnOff {
    On,
    Off,
}

#[derive(Subcommand)]
enum GenCmd {
    /// A bamboo clump (≥ 40K triangles), with its .mtl beside it.
    Bamboo {
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(short = 'o', long)]
        out: PathBuf,
    },
}

fn main() {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) if !e.use_stderr() => e.exit(), // --help, --version
        Err(e) => {
            // clap adds usage lines; the contract is one line.
            let text = e.to_string();
            let first = text
                .lines()
                .next()
                .unwrap_or("bad arguments")
                .trim_start_matches("error: ");
            eprintln!("hitex: error: {first} (see hitex --help)");
            std::process::exit(2);
        }
    };
    if let Err(e) = run(cli) {
        let msg = format!("{e:#}");
        eprintln!(
            "hitex: error: {}",
            msg.split_whitespace().collect::<Vec<_>>().join(" ")
        );
        std::process::exit(2);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.cmd {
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
        Cmd::Gen {
            what: GenCmd::Bamboo { seed, out },
        } => gen_bamboo(seed, &out),
    }
}

enum Scene {
    Mesh(Mesh),
    Pyramid(hitex::pyramid::Pyramid),
}

fn load_scene(scene: Option<PathBuf>) -> Result<(Scene, String)> {
    let path = scene.unwrap_or_else(|| PathBuf::from(DEFAULT_SCENE));
    let name = path.display().to_string();
    if !path.exists() {
        bail!("{name}: no such file");
    }
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("obj") => Ok((Scene::Mesh(Mesh::load_obj(&path)?), name)),
        Some("htex") => Ok((Scene::Pyramid(hitex::htex::load(&path)?), name)),
        _ => bail!("{name}: unknown scene type (expected a .obj mesh or a .htex pyramid)"),
    }
}

/// Grid-space mesh with the warnings a user should see.
fn grid_mesh(mesh: &Mesh, name: &str, resolution: u32) -> Result<GridMesh> {
    let gm = GridMesh::fit(mesh, resolution)?;
    if gm.degenerate > 0 {
        eprintln!(
            "hitex: warning: {name}: dropped {} degenerate triangles",
            gm.degenerate
        );
    }
    if gm.triangles.is_empty() {
        eprintln!("hitex: warning: {name}: only degenerate triangles; the pyramid is empty");
    }
    Ok(gm)
}

fn gpu() -> Result<(GpuContext, hitex::voxelize::Pipelines)> {
    let ctx = GpuContext::new()?;
    eprintln!("hitex: adapter {}", ctx.adapter_line());
    let pipes = hitex::voxelize::Pipelines::new(&ctx)?;
    Ok((ctx, pipes))
}

fn stats(scene: Option<PathBuf>, resolution: u32, beams: bool, json: bool) -> Result<()> {
    hitex::grid::check_resolution(resolution)?;
    let t = Instant::now();
    let (scene, name) = load_scene(scene)?;
    let report = match scene {
        Scene::Mesh(mesh) => {
            let gm = grid_mesh(&mesh, &name, resolution)?;
            let load_ms = t.elapsed().as_secs_f64() * 1e3;
            let (ctx, pipes) = gpu()?;
            let (gp, mut report) = hitex::stats::build_report(&ctx, &pipes, &gm, &name, load_ms)?;
            if beams {
                let p = gp.download(&ctx)?;
                report["beams"] = hitex::stats::beam_report(&p, &gm)?;
            }
            report
        }
        Scene::Pyramid(p) => {
            if beams {
                bail!("{name}: --beams needs the mesh (the truth is measured on its triangles)");
            }
            let load_ms = t.elapsed().as_secs_f64() * 1e3;
            let (ctx, _) = gpu()?;
            let gp = p.upload(&ctx)?;
            let mut report = hitex::stats::report(&ctx, &gp, None, &name, load_ms, None);
            report["culled"] = serde_json::json!(p.culled);
            for (l, c) in report["levels"]
                .as_array_mut()
                .unwrap()
                .iter_mut()
                .zip(hitex::cull::culled_per_level(&p))
            {
                l["culled"] = serde_json::json!(c);
            }
            report
        }
    };
    if json {
        println!("{report}");
    } else {
        print!("{}", hitex::stats::format_text(&report));
    }
    Ok(())
}

fn build(mesh: &Path, resolution: u32, cull: bool, out: &Path) -> Result<()> {
    hitex::grid::check_resolution(resolution)?;
    let (scene, name) = load_scene(Some(mesh.to_path_buf()))?;
    let Scene::Mesh(mesh) = scene else {
        bail!("{name}: already a pyramid; build takes a mesh")
    };
    let gm = grid_mesh(&mesh, &name, resolution)?;
    let (ctx, pipes) = gpu()?;
    let t = Instant::now();
    let mut p = hitex::pyramid::build(&ctx, &pipes, &gm)?.download(&ctx)?;
    if cull {
        let culled = hitex::cull::cull(&mut p)?;
        let total: u64 = culled.iter().sum();
        eprintln!("hitex: culled {total} hidden voxels (per level: {culled:?})");
    }
    hitex::htex::save(out, &p)?;
    let voxels: usize = p.levels.iter().map(|l| l.voxels()).sum();
    eprintln!(
        "hitex: wrote {} ({} levels, {voxels} voxels) in {:.0} ms",
        out.display(),
        p.levels.len(),
        t.elapsed().as_secs_f64() * 1e3
    );
    Ok(())
}

fn gen_bamboo(seed: u64, out: &Path) -> Result<()> {
    let mtl_path = out.with_extension("mtl");
    let mtl_name = mtl_path
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("bamboo.mtl");
    let (obj, mtl) = hitex::bamboo::generate(seed, mtl_name);
    hitex::output::write_atomic(&mtl_path, mtl.as_bytes())?;
    hitex::output::write_atomic(out, obj.as_bytes())?;
    eprintln!("hitex: wrote {} and {}", out.display(), mtl_path.display());
    Ok(())
}
