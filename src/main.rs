//! The `hitex` command line (DESIGN "CLI"). Every failure is one line on stderr and exit code 2.

use anyhow::{bail, Context as _, Result};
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
        /// Mesh (OBJ); defaults to assets/bamboo.obj.
        scene: Option<PathBuf>,
        /// Voxels along the longest side of the bounding box.
        #[arg(long, default_value_t = 256)]
        resolution: u32,
        /// Print one JSON object on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Generate a procedural scene.
    Gen {
        #[command(subcommand)]
        what: GenCmd,
    },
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
            json,
        } => stats(scene, resolution, json),
        Cmd::Gen {
            what: GenCmd::Bamboo { seed, out },
        } => gen_bamboo(seed, &out),
    }
}

fn load_mesh(scene: Option<PathBuf>) -> Result<(Mesh, String)> {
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
        Some("obj") => Ok((Mesh::load_obj(&path)?, name)),
        _ => bail!("{name}: unknown scene type (expected a .obj mesh)"),
    }
}

fn stats(scene: Option<PathBuf>, resolution: u32, json: bool) -> Result<()> {
    hitex::grid::check_resolution(resolution)?;
    let t = Instant::now();
    let (mesh, name) = load_mesh(scene)?;
    let gm = GridMesh::fit(&mesh, resolution)?;
    let load_ms = t.elapsed().as_secs_f64() * 1e3;
    if gm.degenerate > 0 {
        eprintln!(
            "hitex: warning: {name}: dropped {} degenerate triangles",
            gm.degenerate
        );
    }
    if gm.triangles.is_empty() {
        eprintln!("hitex: warning: {name}: only degenerate triangles; the pool is empty");
    }
    let ctx = GpuContext::new()?;
    eprintln!("hitex: adapter {}", ctx.adapter_line());
    let pipes = hitex::voxelize::Pipelines::new(&ctx)?;
    let (_, report) = hitex::stats::build_report(&ctx, &pipes, &gm, &name, load_ms)?;
    if json {
        println!("{report}");
    } else {
        print!("{}", hitex::stats::format_text(&report));
    }
    Ok(())
}

/// Writes `bytes` to `path` via a temporary file and a rename: no half-written output.
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let tmp = dir.join(format!(
        ".{}.tmp{}",
        path.file_name().and_then(|n| n.to_str()).unwrap_or("out"),
        std::process::id()
    ));
    std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", path.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}

fn gen_bamboo(seed: u64, out: &Path) -> Result<()> {
    let mtl_path = out.with_extension("mtl");
    let mtl_name = mtl_path
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("bamboo.mtl");
    let (obj, mtl) = hitex::bamboo::generate(seed, mtl_name);
    write_atomic(&mtl_path, mtl.as_bytes())?;
    write_atomic(out, obj.as_bytes())?;
    eprintln!("hitex: wrote {} and {}", out.display(), mtl_path.display());
    Ok(())
}
