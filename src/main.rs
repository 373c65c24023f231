//! The `hitex` command line (DESIGN "CLI"). Every failure is one line on stderr and exit code 2.

use anyhow::{bail, Result};
use clap::{Parser, Subcommand};
use hitex::gpu::context::GpuContext;
use hitex::texture::grid::GridMesh;
use hitex::texture::mesh::Mesh;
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
    /// Render an image of a mesh or saved pyramid.
    Render(Box<RenderArgs>),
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
    /// Image error of TEST against REF: RMSE (linear premultiplied RGB), mean and max |Δalpha|,
    /// mean FLIP. Reads PNG and EXR.
    Compare {
        reference: PathBuf,
        test: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// The speed–error report: cone, raster and ablations against the reference, per scene and
    /// camera (report.md, results.csv, speed_error.png, images).
    Bench {
        /// Two scenes, one camera, fewer methods, 256² (a smoke test).
        #[arg(long)]
        quick: bool,
        /// Only these scenes (comma-separated: bunny, dragon, armadillo, bamboo).
        #[arg(long, value_delimiter = ',')]
        scenes: Option<Vec<String>>,
        /// Folder of the shared test meshes.
        #[arg(long, default_value = "../shared/meshes")]
        meshes: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// The cone-march renderer in a window: LOD slider, orbit camera, live stats.
    View(Box<ViewArgs>),
    /// Generate a procedural scene.
    Gen {
        #[command(subcommand)]
        what: GenCmd,
    },
}

/// What `render` and `view` share: the pyramid's resolution, the level selection, the models
/// and the light.
#[derive(clap::Args)]
struct Look {
    /// Voxels along the longest bbox side, or auto (one voxel ≈ the pixel footprint at the
    /// nearest point of the mesh).
    #[arg(long, default_value = "auto")]
    resolution: String,
    #[arg(long, default_value_t = 1024)]
    max_resolution: u32,
    /// auto (by the cone width) or a level index.
    #[arg(long, default_value = "auto")]
    level: String,
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    lod_bias: f64,
    #[arg(long, value_enum, default_value_t = Density::Directional)]
    density: Density,
    #[arg(long, value_enum, default_value_t = Transmittance::Correlated)]
    transmittance: Transmittance,
    #[arg(long, value_parser = hitex::render::camera::parse_vec3, allow_hyphen_values = true, default_value = "0.3,1,0.5")]
    sun: glam::DVec3,
    #[arg(long)]
    shadows: bool,
}

impl Look {
    /// The cone march's settings for `camera` (the level parsed and checked by the caller).
    fn settings(
        &self,
        camera: hitex::render::camera::Camera,
        level: Option<u32>,
        irradiance: f64,
        ambient: f64,
    ) -> hitex::render::march_layout::Settings {
        hitex::render::march_layout::Settings {
            camera,
            level,
            lod_bias: self.lod_bias,
            model: if self.transmittance == Transmittance::Exponential {
                hitex::model::composite::Model::Exponential
            } else {
                hitex::model::composite::Model::Correlated
            },
            isotropic: self.density == Density::Isotropic,
            light: self.light(irradiance, ambient),
        }
    }

    /// The light of every method: `--sun`, `--shadows` and the given E and A.
    fn light(&self, irradiance: f64, ambient: f64) -> hitex::render::light::Light {
        hitex::render::light::Light {
            sun: self.sun.normalize(),
            irradiance,
            ambient,
            shadows: self.shadows,
        }
    }
}

#[derive(clap::Args)]
struct RenderArgs {
    #[command(flatten)]
    look: Look,
    /// Mesh (OBJ) or saved pyramid (.htex); defaults to assets/bamboo.obj.
    scene: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = Method::Cone)]
    method: Method,
    #[arg(long, value_enum, default_value_t = Cull::Auto)]
    cull_hidden: Cull,
    #[arg(long, value_parser = hitex::render::camera::parse_vec3, allow_hyphen_values = true)]
    eye: Option<glam::DVec3>,
    #[arg(long, value_parser = hitex::render::camera::parse_vec3, allow_hyphen_values = true)]
    target: Option<glam::DVec3>,
    #[arg(long, value_parser = hitex::render::camera::parse_vec3, allow_hyphen_values = true)]
    up: Option<glam::DVec3>,
    #[arg(long, value_enum, default_value_t = UpAxis::Y)]
    up_axis: UpAxis,
    #[arg(long, default_value_t = 40.0, allow_hyphen_values = true)]
    fov_y: f64,
    #[arg(long, value_parser = hitex::render::camera::parse_size, default_value = "512x512")]
    size: (u32, u32),
    #[arg(long, default_value_t = std::f64::consts::PI)]
    sun_irradiance: f64,
    #[arg(long, default_value_t = 0.1)]
    ambient: f64,
    #[arg(long, value_enum, default_value_t = Normals::Face)]
    normals: Normals,
    /// Samples per pixel (raster, reference); the cone march takes one cone per pixel.
    #[arg(long)]
    samples: Option<u32>,
    #[arg(long)]
    json: bool,
    #[arg(short = 'o', long)]
    out: PathBuf,
}

#[derive(clap::Args)]
struct ViewArgs {
    #[command(flatten)]
    look: Look,
    /// Mesh (OBJ) or saved pyramid (.htex); defaults to assets/bamboo.obj.
    scene: Option<PathBuf>,
    /// Window size.
    #[arg(long, value_parser = hitex::render::camera::parse_size, default_value = "1024x720")]
    size: (u32, u32),
    /// Render --frames frames into the window, save the last here (PNG) and exit.
    #[arg(long)]
    screenshot: Option<PathBuf>,
    #[arg(long, default_value_t = 3)]
    frames: u32,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Method {
    Cone,
    Raster,
    Reference,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Density {
    Directional,
    Isotropic,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Transmittance {
    Correlated,
    Exponential,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Cull {
    Auto,
    On,
    Off,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum UpAxis {
    Y,
    Z,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Normals {
    Face,
    Smooth,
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
    /// A scene file of N bamboo instances on a hillside, with the meshes it names beside it.
    Grove {
        #[arg(long)]
        count: u32,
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
        eprintln!("hitex: error: {}", message(&e));
        std::process::exit(2);
    }
}

/// The error line: the library's typed errors that a flag controls say which flag.
fn message(e: &anyhow::Error) -> String {
    use hitex::error::Error as E;
    let flagged = e.chain().find_map(|c| c.downcast_ref::<E>()).and_then(|t| {
        Some(match t {
            E::NoAdapter => hitex::gpu::context::NO_ADAPTER.to_string(),
            E::Resolution { n, max } => {
                format!("--resolution {n} is out of range: use 1..={max}")
            }
            E::ImageSize { width, height, max } => {
                format!("--size {width}x{height}: width and height must be 1..={max} on this device")
            }
            E::FieldOfView(f) => format!(
                "--fov-y {f}: the vertical field of view must lie strictly between 0 and 180 degrees"
            ),
            E::EyeAtTarget => "--eye and --target coincide".to_string(),
            E::UpParallel => "--up is parallel to the view direction".to_string(),
            E::Samples(n) => format!("--samples {n} for raster: use 1, or 4·n² up to 256 (4, 16, 64, …): 4× MSAA on an n×n supersampled image"),
            E::Level { level, top } => format!("--level {level}: the pyramid has levels 0..={top}"),
            E::GridTooLarge(m) => format!("{m}; lower --resolution"),
            _ => return None,
        })
    });
    // Context the CLI added (file names) stays in front of the flagged message.
    let text = match flagged {
        Some(m) => {
            let outer: Vec<String> = e
                .chain()
                .take_while(|c| c.downcast_ref::<E>().is_none())
                .map(|c| c.to_string())
                .collect();
            outer.into_iter().chain([m]).collect::<Vec<_>>().join(": ")
        }
        None => format!("{e:#}"),
    };
    hitex::gpu::context::one_line(&text)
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
        Cmd::Bench {
            quick,
            scenes,
            meshes,
            out,
        } => {
            let t = Instant::now();
            let rows = hitex::report::bench::run(&hitex::report::bench::Options {
                quick,
                out: out.clone(),
                scenes,
                meshes,
            })?;
            for l in hitex::report::bench::headline(&rows) {
                println!("{l}");
            }
            eprintln!(
                "hitex: bench: {} results in {:.0} s, wrote {}",
                rows.len(),
                t.elapsed().as_secs_f64(),
                out.join("report.md").display()
            );
            Ok(())
        }
        Cmd::View(args) => view(*args),
        Cmd::Compare {
            reference,
            test,
            json,
        } => compare(&reference, &test, json),
        Cmd::Gen {
            what: GenCmd::Bamboo { seed, out },
        } => gen_bamboo(seed, &out),
        Cmd::Gen {
            what: GenCmd::Grove { count, seed, out },
        } => gen_grove(count, seed, &out),
    }
}

fn view(a: ViewArgs) -> Result<()> {
    if let Some(p) = &a.screenshot {
        hitex::render::image::kind(p)?;
    }
    if a.frames == 0 {
        bail!("--frames must be at least 1");
    }
    if !a.look.lod_bias.is_finite() {
        bail!("--lod-bias must be finite");
    }
    if a.look.sun.length() == 0.0 || !a.look.sun.is_finite() {
        bail!("--sun must be a finite, non-zero vector");
    }
    let level = match a.look.level.as_str() {
        "auto" => None,
        k => Some(
            k.parse::<u32>()
                .map_err(|_| anyhow::anyhow!("--level {k}: expected auto or a level number"))?,
        ),
    };
    // Before any build: with no display there is nothing to show it in.
    hitex::viewer::check_display()?;
    let (scene, name) = load_scene(a.scene.clone())?;
    let (mesh, pyramids, instances, resolution) = match scene {
        Scene::Mesh(mesh) => {
            let (lo, hi) = mesh
                .bbox()
                .ok_or_else(|| anyhow::anyhow!("{name}: the mesh has no triangles"))?;
            let cam =
                hitex::render::camera::Camera::default_for(lo, hi, false, 40.0, a.size.0, a.size.1);
            let res = match a.look.resolution.as_str() {
                "auto" => auto_resolution(&mesh, &cam, a.look.max_resolution).0,
                r => r
                    .parse::<u32>()
                    .map_err(|_| anyhow::anyhow!("--resolution {r}: expected auto or a number"))?,
            };
            hitex::texture::grid::check_resolution(res)?;
            let gm = grid_mesh(&mesh, &name, res)?;
            let (ctx, pipes) = gpu()?;
            let gp = hitex::texture::pyramid::build(&ctx, &pipes, &gm)?;
            report_build(&gp);
            let p = gp.download(&ctx)?;
            eprintln!("hitex: built {name} at {res} ({} levels)", p.levels.len());
            (
                Some(mesh),
                vec![p],
                vec![hitex::render::scene::Instance::identity(0)],
                Some(res),
            )
        }
        Scene::Pyramid(p) => {
            if p.culled {
                bail!("{name}: the pyramid is culled; the viewer's camera can go anywhere, so it needs an unculled one (hitex build without --cull-hidden)");
            }
            (
                None,
                vec![p],
                vec![hitex::render::scene::Instance::identity(0)],
                None,
            )
        }
        Scene::File(mut t) => {
            let resolution =
                match a.look.resolution.as_str() {
                    "auto" => None,
                    r => Some(r.parse::<u32>().map_err(|_| {
                        anyhow::anyhow!("--resolution {r}: expected auto or a number")
                    })?),
                };
            if let Some(n) = resolution {
                hitex::texture::grid::check_resolution(n)?;
            }
            let (ctx, pipes) = gpu()?;
            // Resolution auto: from the view the window opens with. The viewer never culls: its
            // camera can go anywhere.
            let (lo, hi) = t.world_box();
            let cam =
                hitex::render::camera::Camera::default_for(lo, hi, false, 40.0, a.size.0, a.size.1);
            t.build(
                &ctx,
                &pipes,
                resolution,
                Some((&cam, a.look.max_resolution)),
                None,
            )?;
            let instances = t.instances.clone();
            let pyramids = t.items.into_iter().map(|x| x.pyramid.unwrap()).collect();
            (None, pyramids, instances, None)
        }
    };
    let levels = pyramids.iter().map(|p| p.levels.len()).max().unwrap_or(1);
    check_level(level, levels)?;
    let (lo, hi) = hitex::render::march_layout::Instanced {
        pyramids: pyramids.iter().collect(),
        instances: instances.clone(),
    }
    .world_box();
    let (lo, hi) = (lo.into(), hi.into());
    let camera =
        hitex::render::camera::Camera::default_for(lo, hi, false, 40.0, a.size.0, a.size.1);
    let settings = a.look.settings(camera, level, std::f64::consts::PI, 0.1);
    hitex::viewer::run(hitex::viewer::Options {
        name,
        mesh,
        pyramids,
        instances,
        resolution,
        settings,
        size: a.size,
        screenshot: a.screenshot,
        frames: a.frames,
    })
}

fn compare(reference: &Path, test: &Path, json: bool) -> Result<()> {
    let load = |p: &Path| {
        if !p.exists() {
            bail!("{}: no such file", p.display());
        }
        hitex::render::image::load(p)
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

enum Scene {
    Mesh(Mesh),
    Pyramid(hitex::texture::pyramid::Pyramid),
    File(Textures),
}

/// A scene file's textures, loaded, and its instances.
struct Textures {
    items: Vec<Texture>,
    instances: Vec<hitex::render::scene::Instance>,
}

struct Texture {
    name: String,
    mesh: Option<Mesh>,
    /// A `.htex` as saved, or a mesh's pyramid once built.
    pyramid: Option<hitex::texture::pyramid::Pyramid>,
    /// The file's (None: auto), then what the build used.
    resolution: Option<u32>,
}

impl Textures {
    fn load(path: &Path) -> Result<Self> {
        let sf = hitex::render::scene::SceneFile::load(path)?;
        let mut items = Vec::new();
        for t in &sf.textures {
            let (hitex::render::scene::Source::Mesh(file)
            | hitex::render::scene::Source::Htex(file)) = &t.source;
            if !file.exists() {
                bail!(
                    "{}: texture \"{}\": {}: no such file",
                    path.display(),
                    t.name,
                    file.display()
                );
            }
            let (mesh, pyramid) = match &t.source {
                hitex::render::scene::Source::Mesh(p) => {
                    let m = Mesh::load_obj(p)?;
                    m.validate()?;
                    if m.bbox().is_none() {
                        bail!(
                            "{}: texture \"{}\": the mesh has no triangles",
                            path.display(),
                            t.name
                        );
                    }
                    (Some(m), None)
                }
                hitex::render::scene::Source::Htex(p) => {
                    (None, Some(hitex::texture::htex::load(p)?))
                }
            };
            items.push(Texture {
                name: t.name.clone(),
                mesh,
                pyramid,
                resolution: t.resolution,
            });
        }
        Ok(Self {
            items,
            instances: sf.instances,
        })
    }

    /// The texture's own box: the mesh's bbox, or the saved pyramid's grid.
    fn local_box(&self, t: u32) -> (glam::DVec3, glam::DVec3) {
        let it = &self.items[t as usize];
        let (lo, hi) = match (&it.mesh, &it.pyramid) {
            (Some(m), _) => m.bbox().unwrap_or(([0.0; 3], [0.0; 3])),
            (None, Some(p)) => pyramid_bbox(p),
            (None, None) => ([0.0; 3], [0.0; 3]),
        };
        (lo.into(), hi.into())
    }

    fn world_box(&self) -> ([f64; 3], [f64; 3]) {
        let (lo, hi) = hitex::render::scene::world_box(&self.instances, |t| self.local_box(t));
        (lo.into(), hi.into())
    }

    fn triangles(&self) -> u64 {
        self.instances
            .iter()
            .map(|i| {
                self.items[i.texture as usize]
                    .mesh
                    .as_ref()
                    .map_or(0, |m| m.triangles.len() as u64)
            })
            .sum()
    }

    /// Builds every mesh texture at its resolution (or `resolution` for all) and culls the ones
    /// the eye sees only from outside (`cull`: None = never); returns the build times per texture.
    fn build(
        &mut self,
        ctx: &GpuContext,
        pipes: &hitex::build::pipelines::Pipelines,
        resolution: Option<u32>,
        auto: Option<(&hitex::render::camera::Camera, u32)>,
        cull_from: Option<glam::DVec3>,
    ) -> Result<serde_json::Value> {
        let mut report = serde_json::Map::new();
        for (ti, t) in self.items.iter_mut().enumerate() {
            if let Some(mesh) = &t.mesh {
                // --resolution N, else the file's, else from the camera (else 256).
                let placed: Vec<&hitex::render::scene::Instance> = self
                    .instances
                    .iter()
                    .filter(|i| i.texture as usize == ti)
                    .collect();
                let res = resolution.or(t.resolution).unwrap_or_else(|| match auto {
                    Some((cam, max)) => {
                        let (n, d) = hitex::render::scene::auto_resolution(mesh, &placed, cam, max);
                        eprintln!(
                            "hitex: texture \"{}\": --resolution auto chose {n} (nearest point at {d:.4}, max {max})",
                            t.name
                        );
                        n
                    }
                    None => 256,
                });
                let gm = grid_mesh(mesh, &t.name, res)?;
                let gp = hitex::texture::pyramid::build(ctx, pipes, &gm)?;
                report_build(&gp);
                let wall: serde_json::Map<String, serde_json::Value> = gp
                    .wall_ms
                    .iter()
                    .map(|(k, v)| (k.clone(), serde_json::json!(v)))
                    .collect();
                report.insert(
                    t.name.clone(),
                    serde_json::json!({"resolution": res, "build_ms": wall}),
                );
                t.pyramid = Some(gp.download(ctx)?);
                t.resolution = Some(res);
            }
            let p = t.pyramid.as_mut().unwrap();
            let g = p.levels[0].grid();
            // Outside every instance's grid box: the hidden voxels are never seen.
            let outside = cull_from.is_some_and(|eye| {
                self.instances
                    .iter()
                    .filter(|i| i.texture as usize == ti)
                    .all(|i| {
                        let l = i.to_local(eye);
                        (0..3).any(|a| {
                            l[a] < g.origin[a] || l[a] > g.origin[a] + g.dims[a] as f64 * g.h
                        })
                    })
            });
            if outside && !p.culled && g.voxel_count() <= hitex::build::cull::MAX_CULL_VOXELS {
                hitex::build::cull::cull(p)?;
            } else if p.culled && !outside {
                bail!("texture \"{}\": the pyramid is culled, so the camera must stay outside its instances (it is inside one)", t.name);
            }
        }
        Ok(serde_json::Value::Object(report))
    }

    fn instanced(&self) -> hitex::render::march_layout::Instanced<'_> {
        hitex::render::march_layout::Instanced {
            pyramids: self
                .items
                .iter()
                .map(|t| t.pyramid.as_ref().unwrap())
                .collect(),
            instances: self.instances.clone(),
        }
    }

    /// The meshes, for raster and reference (which draw triangles).
    fn meshes(&self, name: &str, method: &str) -> Result<Vec<&Mesh>> {
        self.items
            .iter()
            .map(|t| {
                t.mesh.as_ref().ok_or_else(|| {
                    anyhow::anyhow!("{name}: texture \"{}\" is a .htex; --method {method} needs every texture's mesh", t.name)
                })
            })
            .collect()
    }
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
        Some("htex") => Ok((Scene::Pyramid(hitex::texture::htex::load(&path)?), name)),
        Some("toml") => Ok((Scene::File(Textures::load(&path)?), name)),
        _ => bail!("{name}: unknown scene type (expected a .obj mesh, a .htex pyramid or a .toml scene file)"),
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

fn gpu() -> Result<(GpuContext, hitex::build::pipelines::Pipelines)> {
    let ctx = GpuContext::new()?;
    eprintln!("hitex: adapter {}", ctx.adapter_line());
    let pipes = hitex::build::pipelines::Pipelines::new(&ctx)?;
    Ok((ctx, pipes))
}

fn stats(scene: Option<PathBuf>, resolution: u32, beams: bool, json: bool) -> Result<()> {
    hitex::texture::grid::check_resolution(resolution)?;
    let t = Instant::now();
    let t_load = t;
    let (scene, name) = load_scene(scene)?;
    let report = match scene {
        Scene::File(t) => {
            if beams {
                bail!("{name}: --beams measures one mesh; give it the mesh");
            }
            stats_file(t, &name, t_load.elapsed().as_secs_f64() * 1e3)?
        }
        Scene::Mesh(mesh) => {
            let gm = grid_mesh(&mesh, &name, resolution)?;
            let load_ms = t.elapsed().as_secs_f64() * 1e3;
            let (ctx, pipes) = gpu()?;
            let (gp, mut report) =
                hitex::report::stats::build_report(&ctx, &pipes, &gm, &name, load_ms)?;
            if beams {
                let p = gp.download(&ctx)?;
                report["beams"] = hitex::report::stats::beam_report(&p, &gm)?;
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
            let mut report = hitex::report::stats::report(&ctx, &gp, None, &name, load_ms, None);
            report["culled"] = serde_json::json!(p.culled);
            for (l, c) in report["levels"]
                .as_array_mut()
                .unwrap()
                .iter_mut()
                .zip(hitex::build::cull::culled_per_level(&p))
            {
                l["culled"] = serde_json::json!(c);
            }
            report
        }
    };
    if json {
        println!("{report}");
    } else if let Some(textures) = report["textures"].as_array() {
        for t in textures {
            print!("{}", hitex::report::stats::format_text(t));
            println!("instances  {} of this texture\n", t["instances"]);
        }
        println!(
            "scene      {}: {} instances standing for {} triangles; top grid {} ({} bytes); pyramids {} bytes, on the GPU {} bytes",
            report["scene"].as_str().unwrap_or(""),
            report["instances"],
            report["triangles"],
            report["top_grid"]["dims"],
            report["top_grid"]["bytes"],
            report["pyramid_bytes"],
            report["render_bytes"]
        );
    } else {
        print!("{}", hitex::report::stats::format_text(&report));
    }
    Ok(())
}

/// `stats` of a scene file: each texture's report (built at its own resolution), the instances,
/// the triangles they stand for, and the bytes of everything the renderer keeps.
fn stats_file(mut t: Textures, name: &str, load_ms: f64) -> Result<serde_json::Value> {
    let (ctx, pipes) = gpu()?;
    t.build(&ctx, &pipes, None, None, None)?;
    let mut textures = Vec::new();
    let mut bytes = 0u64;
    for x in &t.items {
        let p = x.pyramid.as_ref().unwrap();
        let gp = p.upload(&ctx)?;
        let mut r = hitex::report::stats::report(&ctx, &gp, None, &x.name, 0.0, None);
        let count = t
            .instances
            .iter()
            .filter(|i| t.items[i.texture as usize].name == x.name)
            .count();
        r["instances"] = serde_json::json!(count);
        r["resolution"] = serde_json::json!(x.resolution);
        bytes += r["bytes"].as_u64().unwrap_or(0);
        textures.push(r);
    }
    let r = hitex::render::cone_march::Renderer::new(&ctx)?;
    let gs = r.upload_instanced(&ctx, &t.instanced())?;
    Ok(serde_json::json!({
        "scene": name, "load_ms": load_ms, "textures": textures,
        "instances": t.instances.len(), "triangles": t.triangles(),
        "top_grid": {"dims": gs.top.dims, "bytes": gs.top.cells.len() * 4},
        "pyramid_bytes": bytes, "render_bytes": gs.bytes,
    }))
}

fn build(mesh: &Path, resolution: u32, cull: bool, out: &Path) -> Result<()> {
    hitex::texture::grid::check_resolution(resolution)?;
    let (scene, name) = load_scene(Some(mesh.to_path_buf()))?;
    let Scene::Mesh(mesh) = scene else {
        bail!("{name}: already a pyramid; build takes a mesh")
    };
    let gm = grid_mesh(&mesh, &name, resolution)?;
    let (ctx, pipes) = gpu()?;
    let t = Instant::now();
    let gp = hitex::texture::pyramid::build(&ctx, &pipes, &gm)?;
    report_build(&gp);
    let mut p = gp.download(&ctx)?;
    if cull {
        let culled = hitex::build::cull::cull(&mut p)?;
        let total: u64 = culled.iter().sum();
        eprintln!("hitex: culled {total} hidden voxels (per level: {culled:?})");
    }
    hitex::texture::htex::save(out, &p)?;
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
    let (obj, mtl) = hitex::gen::bamboo::generate(seed, mtl_name);
    hitex::output::write_atomic(&mtl_path, mtl.as_bytes())?;
    hitex::output::write_atomic(out, obj.as_bytes())?;
    eprintln!("hitex: wrote {} and {}", out.display(), mtl_path.display());
    Ok(())
}

fn gen_grove(count: u32, seed: u64, out: &Path) -> Result<()> {
    if count == 0 || count > 1 << 20 {
        bail!("--count {count}: use 1..=1048576 instances");
    }
    if !hitex::render::scene::is_scene_file(out) {
        bail!("{}: a scene file ends in .toml", out.display());
    }
    let stem = out
        .file_stem()
        .and_then(|n| n.to_str())
        .filter(|n| !n.is_empty())
        .ok_or_else(|| anyhow::anyhow!("{}: not a usable file name", out.display()))?;
    let dir = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let (scene, ground, ground_mtl) = hitex::render::scene::grove(count, seed, stem);
    let bamboo_mtl = format!("{stem}.bamboo.mtl");
    let (bamboo, bmtl) = hitex::gen::bamboo::generate(seed, &bamboo_mtl);
    // The meshes first: the scene file appears last, whole, when everything it names exists.
    hitex::output::write_atomic(&dir.join(&bamboo_mtl), bmtl.as_bytes())?;
    hitex::output::write_atomic(&dir.join(format!("{stem}.bamboo.obj")), bamboo.as_bytes())?;
    hitex::output::write_atomic(
        &dir.join(format!("{stem}.ground.mtl")),
        ground_mtl.as_bytes(),
    )?;
    hitex::output::write_atomic(&dir.join(format!("{stem}.ground.obj")), ground.as_bytes())?;
    hitex::output::write_atomic(out, scene.as_bytes())?;
    eprintln!(
        "hitex: wrote {} ({count} bamboo instances) and {stem}.bamboo.obj, {stem}.ground.obj beside it",
        out.display()
    );
    Ok(())
}

/// Grid bbox of a pyramid (world units), for the default camera of a `.htex`.
fn pyramid_bbox(p: &hitex::texture::pyramid::Pyramid) -> ([f64; 3], [f64; 3]) {
    let g = p.levels[0].grid();
    let lo = g.origin;
    let hi = [0, 1, 2].map(|a| g.origin[a] + g.dims[a] as f64 * g.h);
    (lo, hi)
}

fn render(a: RenderArgs) -> Result<()> {
    use hitex::render::camera::Camera;
    let t_all = Instant::now();
    let (w, h) = a.size;
    if a.normals == Normals::Smooth {
        bail!("--normals smooth is not supported by the cone renderer (its normals come from the faces)");
    }
    hitex::render::image::kind(&a.out)?;
    let forced_level = match a.look.level.as_str() {
        "auto" => None,
        k => Some(
            k.parse::<u32>()
                .map_err(|_| anyhow::anyhow!("--level {k}: expected auto or a level number"))?,
        ),
    };
    for (name, v) in [
        ("--lod-bias", a.look.lod_bias),
        ("--sun-irradiance", a.sun_irradiance),
        ("--ambient", a.ambient),
    ] {
        if !v.is_finite() {
            bail!("{name} must be finite");
        }
    }
    if a.look.sun.length() == 0.0 {
        bail!("--sun must not be the zero vector");
    }
    hitex::texture::grid::check_resolution(a.look.max_resolution).map_err(|e| {
        anyhow::anyhow!(
            "{}",
            e.to_string().replace("--resolution", "--max-resolution")
        )
    })?;
    let (scene, name) = load_scene(a.scene.clone())?;
    let (lo, hi) = match &scene {
        Scene::Mesh(m) => m
            .bbox()
            .ok_or_else(|| anyhow::anyhow!("{name}: the mesh has no triangles"))?,
        Scene::Pyramid(p) => pyramid_bbox(p),
        Scene::File(t) => t.world_box(),
    };
    let mut camera = Camera::default_for(lo, hi, a.up_axis == UpAxis::Z, a.fov_y, w, h);
    if let Some(e) = a.eye {
        camera.eye = e;
    }
    if let Some(t) = a.target {
        camera.target = t;
    }
    if let Some(u) = a.up {
        camera.up = u;
    }
    camera.validate()?;
    if a.method == Method::Reference {
        return render_reference(&a, scene, &name, camera, t_all);
    }
    if a.method == Method::Raster {
        return render_raster(&a, scene, &name, camera, t_all);
    }
    if let Scene::Pyramid(p) = &scene {
        check_level(forced_level, p.levels.len())?;
    }
    if let Scene::File(t) = scene {
        return render_file(&a, t, &name, camera, forced_level, t_all);
    }
    let mut json = serde_json::Map::new();
    let t_build = Instant::now();
    let mut gpu_ctx = None;
    let mut p = match scene {
        Scene::Mesh(mesh) => {
            let res = match a.look.resolution.as_str() {
                "auto" => {
                    let (n, d) = auto_resolution(&mesh, &camera, a.look.max_resolution);
                    eprintln!(
                        "hitex: --resolution auto chose {n} (nearest point at {d:.4}, max {})",
                        a.look.max_resolution
                    );
                    n
                }
                r => r
                    .parse::<u32>()
                    .map_err(|_| anyhow::anyhow!("--resolution {r}: expected auto or a number"))?,
            };
            hitex::texture::grid::check_resolution(res)?;
            json.insert("resolution".into(), serde_json::json!(res));
            let gm = grid_mesh(&mesh, &name, res)?;
            check_level(
                forced_level,
                hitex::texture::pyramid::level_count(gm.grid) as usize,
            )?;
            let (ctx, pipes) = gpu()?;
            let gp = hitex::texture::pyramid::build(&ctx, &pipes, &gm)?;
            report_build(&gp);
            let wall: serde_json::Map<String, serde_json::Value> = gp
                .wall_ms
                .iter()
                .map(|(k, v)| (k.clone(), serde_json::json!(v)))
                .collect();
            json.insert("build_ms".into(), serde_json::Value::Object(wall));
            let p = gp.download(&ctx)?;
            gpu_ctx = Some(ctx);
            p
        }
        Scene::Pyramid(p) => p,
        Scene::File(_) => unreachable!("scene files are rendered by render_file"),
    };
    let g = p.levels[0].grid();
    let inside = (0..3).all(|i| {
        camera.eye[i] >= g.origin[i] && camera.eye[i] <= g.origin[i] + g.dims[i] as f64 * g.h
    });
    let cull = match a.cull_hidden {
        Cull::On => true,
        Cull::Off => false,
        Cull::Auto => !inside,
    };
    if p.culled && inside {
        bail!("{name}: the pyramid is culled, so the camera must stay outside its grid (it is inside)");
    }
    if cull && !p.culled {
        if inside {
            bail!("--cull-hidden on: the camera is inside the grid, where culled voxels could be seen");
        }
        if g.voxel_count() <= hitex::build::cull::MAX_CULL_VOXELS {
            let c = hitex::build::cull::cull(&mut p)?;
            json.insert("culled".into(), serde_json::json!(c));
        } else if a.cull_hidden == Cull::On {
            hitex::build::cull::cull(&mut p)?;
        }
    }
    json.insert(
        "build_wall_ms".into(),
        serde_json::json!(t_build.elapsed().as_secs_f64() * 1e3),
    );
    let settings = a
        .look
        .settings(camera, forced_level, a.sun_irradiance, a.ambient);
    let ctx = match gpu_ctx {
        Some(c) => c,
        None => gpu()?.0,
    };
    let r = hitex::render::cone_march::Renderer::new(&ctx)?;
    let gs = r.upload(&ctx, &p)?;
    let (img, times) = r.render(&ctx, &gs, &settings, 2)?;
    hitex::render::image::save(&a.out, &img, w, h)?;
    let (k0, k1) = hitex::render::cone_march::levels_used(&gs, &settings);
    let gpu_ms = times.last().copied();
    eprintln!(
        "hitex: rendered {}x{} with levels {k0}..={k1}, GPU {} ms, wrote {}",
        w,
        h,
        gpu_ms.map_or("n/a".to_string(), |t| format!("{t:.1}")),
        a.out.display()
    );
    if a.json {
        json.insert("scene".into(), serde_json::json!(name));
        json.insert(
            "grid".into(),
            serde_json::json!({"origin": g.origin, "voxel_size": g.h, "dims": g.dims}),
        );
        json.insert("levels".into(), serde_json::json!(p.levels.iter().enumerate().map(|(k, l)| serde_json::json!({
            "level": k, "voxels": l.voxels(), "bytes": (l.pool.index.len() + l.pool.masks.len() + l.payload.len()) * 4,
        })).collect::<Vec<_>>()));
        json.insert("levels_used".into(), serde_json::json!([k0, k1]));
        json.insert("render_gpu_ms".into(), serde_json::json!(gpu_ms));
        json.insert("scene_bytes".into(), serde_json::json!(gs.bytes));
        json.insert(
            "total_ms".into(),
            serde_json::json!(t_all.elapsed().as_secs_f64() * 1e3),
        );
        println!("{}", serde_json::Value::Object(json));
    }
    Ok(())
}

/// `render` of a scene file with the cone march: every texture built (or loaded), one pyramid
/// per texture for all its instances.
fn render_file(
    a: &RenderArgs,
    mut t: Textures,
    name: &str,
    camera: hitex::render::camera::Camera,
    forced_level: Option<u32>,
    t_all: Instant,
) -> Result<()> {
    let resolution = match a.look.resolution.as_str() {
        "auto" => None,
        r => {
            let n = r
                .parse::<u32>()
                .map_err(|_| anyhow::anyhow!("--resolution {r}: expected auto or a number"))?;
            hitex::texture::grid::check_resolution(n)?;
            Some(n)
        }
    };
    let (ctx, pipes) = gpu()?;
    let t_build = Instant::now();
    let cull_from = match a.cull_hidden {
        Cull::Off => None,
        _ => Some(camera.eye),
    };
    let build = t.build(
        &ctx,
        &pipes,
        resolution,
        Some((&camera, a.look.max_resolution)),
        cull_from,
    )?;
    let levels = t
        .items
        .iter()
        .map(|x| x.pyramid.as_ref().unwrap().levels.len())
        .max()
        .unwrap_or(1);
    check_level(forced_level, levels)?;
    let build_ms = t_build.elapsed().as_secs_f64() * 1e3;
    eprintln!(
        "hitex: {name}: {} textures ({}), {} instances, {} triangles instanced",
        t.items.len(),
        t.items
            .iter()
            .map(|x| match x.resolution {
                Some(r) => format!("{} at {r}", x.name),
                None => format!("{} (saved)", x.name),
            })
            .collect::<Vec<_>>()
            .join(", "),
        t.instances.len(),
        t.triangles()
    );
    let settings = a
        .look
        .settings(camera, forced_level, a.sun_irradiance, a.ambient);
    let r = hitex::render::cone_march::Renderer::new(&ctx)?;
    let inst = t.instanced();
    let gs = r.upload_instanced(&ctx, &inst)?;
    let (img, times) = r.render(&ctx, &gs, &settings, 2)?;
    hitex::render::image::save(&a.out, &img, camera.width, camera.height)?;
    let (k0, k1) = hitex::render::cone_march::levels_used(&gs, &settings);
    let gpu_ms = times.last().copied();
    eprintln!(
        "hitex: rendered {}x{} with levels {k0}..={k1}, GPU {} ms, wrote {}",
        camera.width,
        camera.height,
        gpu_ms.map_or("n/a".to_string(), |t| format!("{t:.1}")),
        a.out.display()
    );
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "scene": name, "method": "cone", "textures": build,
                "instances": t.instances.len(), "triangles": t.triangles(),
                "top_grid": gs.top.dims, "build_wall_ms": build_ms,
                "levels_used": [k0, k1], "render_gpu_ms": gpu_ms, "scene_bytes": gs.bytes,
                "total_ms": t_all.elapsed().as_secs_f64() * 1e3,
            })
        );
    }
    Ok(())
}

/// `--resolution auto` for one mesh as it is (`hitex::render::scene::auto_resolution` with the identity).
fn auto_resolution(mesh: &Mesh, cam: &hitex::render::camera::Camera, max: u32) -> (u32, f64) {
    let one = hitex::render::scene::Instance::identity(0);
    hitex::render::scene::auto_resolution(mesh, &[&one], cam, max)
}

fn check_level(level: Option<u32>, levels: usize) -> Result<()> {
    match level {
        Some(k) if k as usize >= levels => {
            bail!("--level {k}: the pyramid has levels 0..={}", levels - 1)
        }
        _ => Ok(()),
    }
}

/// Per-stage build times on stderr when the build took long enough for a user to wonder.
fn report_build(gp: &hitex::texture::pyramid::GpuPyramid) {
    let total: f64 = gp.wall_ms.iter().map(|(_, ms)| ms).sum();
    if total > 1000.0 {
        let stages: Vec<String> = gp
            .wall_ms
            .iter()
            .map(|(k, ms)| format!("{k} {ms:.0} ms"))
            .collect();
        eprintln!(
            "hitex: built the pyramid in {total:.0} ms ({})",
            stages.join(", ")
        );
    }
}

/// `render --method raster`: the mesh drawn by wgpu, the baseline a user would otherwise pick.
fn render_raster(
    a: &RenderArgs,
    scene: Scene,
    name: &str,
    camera: hitex::render::camera::Camera,
    t_all: Instant,
) -> Result<()> {
    let (meshes, instances, triangles): (Vec<&Mesh>, Vec<hitex::render::scene::Instance>, u64) =
        match &scene {
            Scene::Mesh(m) => (
                vec![m],
                vec![hitex::render::scene::Instance::identity(0)],
                m.triangles.len() as u64,
            ),
            Scene::File(t) => (
                t.meshes(name, "raster")?,
                t.instances.clone(),
                t.triangles(),
            ),
            Scene::Pyramid(_) => bail!(
                "{name}: --method raster draws the mesh's triangles; give it the mesh, not a .htex"
            ),
        };
    let samples = a.samples.unwrap_or(4);
    hitex::render::raster::supersampling(samples)?;
    let sh = hitex::render::raster::Shading {
        light: a.look.light(a.sun_irradiance, a.ambient),
        samples,
    };
    let ctx = GpuContext::new()?;
    eprintln!("hitex: adapter {}", ctx.adapter_line());
    let r = hitex::render::raster::Raster::new(&ctx)?;
    let gm = r.upload_instanced(&ctx, &meshes, &instances, camera.eye)?;
    let (img, times) = r.render(&ctx, &gm, &camera, &sh, 2)?;
    hitex::render::image::save(&a.out, &img, camera.width, camera.height)?;
    let ms = times.last().copied();
    eprintln!(
        "hitex: raster {}x{} at {samples} samples{}, wrote {}",
        camera.width,
        camera.height,
        ms.map(|m| format!(" in {m:.1} GPU ms")).unwrap_or_default(),
        a.out.display()
    );
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "scene": name, "method": "raster", "samples": samples,
                "triangles": triangles, "instances": instances.len(), "render_gpu_ms": ms,
                "total_ms": t_all.elapsed().as_secs_f64() * 1e3,
            })
        );
    }
    Ok(())
}

/// `render --method reference`: the CPU ray tracer on the mesh's triangles.
fn render_reference(
    a: &RenderArgs,
    scene: Scene,
    name: &str,
    camera: hitex::render::camera::Camera,
    t_all: Instant,
) -> Result<()> {
    let (meshes, instances): (Vec<&Mesh>, Vec<hitex::render::scene::Instance>) = match &scene {
        Scene::Mesh(m) => (vec![m], vec![hitex::render::scene::Instance::identity(0)]),
        Scene::File(t) => (t.meshes(name, "reference")?, t.instances.clone()),
        Scene::Pyramid(_) => bail!(
            "{name}: --method reference traces the mesh's triangles; give it the mesh, not a .htex"
        ),
    };
    let samples = a.samples.unwrap_or(4);
    if samples == 0 || samples > 64 {
        bail!("--samples {samples}: the reference takes 1..=64 (S×S per pixel)");
    }
    let sh = hitex::render::reference::Shading {
        light: a.look.light(a.sun_irradiance, a.ambient),
        samples,
    };
    let t = Instant::now();
    let img = hitex::render::reference::render_instanced(&meshes, &instances, &camera, &sh);
    let ms = t.elapsed().as_secs_f64() * 1e3;
    hitex::render::image::save(&a.out, &img, camera.width, camera.height)?;
    eprintln!(
        "hitex: reference {}x{} at {samples}×{samples} samples in {ms:.0} ms, wrote {}",
        camera.width,
        camera.height,
        a.out.display()
    );
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "scene": name, "method": "reference", "samples": samples,
                "render_cpu_ms": ms, "total_ms": t_all.elapsed().as_secs_f64() * 1e3,
            })
        );
    }
    Ok(())
}
