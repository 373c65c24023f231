//! The command line's arguments (DESIGN "CLI"): every flag with its help line.

use anyhow::{bail, Result};
use clap::{Parser, Subcommand};
use glam::DVec3;
use hitex::auto::AutoOr;
use hitex::render::camera::{parse_pixel, parse_size, parse_vec3, Camera};
use std::path::PathBuf;

pub const DEFAULT_SCENE: &str = "assets/bamboo.obj";
pub const SCENE_HELP: &str = "The scene: a .obj mesh, a .gltf or .glb scene, a .htex pyramid or a .toml scene file of instances [default: assets/bamboo.obj]";

#[derive(Parser)]
#[command(
    name = "hitex",
    version,
    about = "Hierarchical 3D texture builder and renderer"
)]
pub struct Cli {
    #[command(subcommand)]
    pub cmd: Cmd,
}

#[derive(Subcommand)]
pub enum Cmd {
    /// Build the pyramid and print, per level, dims, voxels, bricks, bytes and GPU ms.
    Stats {
        #[arg(help = SCENE_HELP)]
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
    /// Render an image of a mesh, a saved pyramid or a scene file of instances.
    Render(Box<RenderArgs>),
    /// Build the pyramid of a mesh once and save it (.htex) for stats, render, view and bench;
    /// a glTF of several meshes or placements: one .htex per mesh and a scene file (-o OUT.toml).
    Build {
        /// The mesh (.obj, or .gltf / .glb).
        mesh: PathBuf,
        /// Voxels along the longest side of the bounding box.
        #[arg(long, default_value_t = 256)]
        resolution: u32,
        /// Drop the payload of voxels no ray from outside the grid can reach.
        #[arg(long, value_enum, default_value_t = OnOff::Off)]
        cull_hidden: OnOff,
        /// The pyramid file to write (.htex), or for a glTF the scene file (.toml).
        #[arg(short = 'o', long)]
        out: PathBuf,
    },
    /// Image error of TEST against REF: RMSE (linear premultiplied RGB), mean and max |Δalpha|,
    /// mean FLIP. Reads PNG and EXR.
    #[cfg(feature = "report")]
    Compare {
        /// The reference image.
        reference: PathBuf,
        /// The image to score.
        test: PathBuf,
        /// Print one JSON object on stdout.
        #[arg(long)]
        json: bool,
    },
    /// The speed–error report: cone, raster and ablations against the reference, per scene and
    /// camera (report.md, results.csv, speed_error.png, images).
    #[cfg(feature = "report")]
    Bench {
        /// Two scenes, one camera, fewer methods, 256² (a smoke test).
        #[arg(long)]
        quick: bool,
        /// Only these scenes (comma-separated: bunny, dragon, armadillo, bamboo, grove256, …, or .toml files).
        #[arg(long, value_delimiter = ',')]
        scenes: Option<Vec<String>>,
        /// Folder of the shared test meshes.
        #[arg(long, default_value = "../shared/meshes")]
        meshes: PathBuf,
        /// The report's folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// The cone-march renderer in a window: LOD slider, orbit camera, live stats.
    #[cfg(feature = "viewer")]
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
pub struct Look {
    /// Voxels along the longest bbox side, or auto (one voxel ≈ the pixel footprint at the
    /// nearest point of the mesh).
    #[arg(long, default_value = "auto")]
    pub resolution: AutoOr<u32>,
    /// The largest resolution auto picks.
    #[arg(long, default_value_t = 1024)]
    pub max_resolution: u32,
    /// auto (by the cone width) or a level index.
    #[arg(long, default_value = "auto")]
    pub level: AutoOr<u32>,
    /// Added to the level the cone width picks (negative: sharper, positive: blurrier).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub lod_bias: f64,
    /// Directional densities (ours) or their average (the voxel-cone-tracing ablation).
    #[arg(long, value_enum, default_value_t = Density::Directional)]
    pub density: Density,
    /// Correlated beam compositing (ours) or exponential (the ablation).
    #[arg(long, value_enum, default_value_t = Transmittance::Correlated)]
    pub transmittance: Transmittance,
    /// Direction toward the sun, X,Y,Z (normalized).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true, default_value = "0.3,1,0.5")]
    pub sun: DVec3,
    /// Shadow cones (cone), shadow map (raster) or shadow rays (reference) toward the sun.
    #[arg(long)]
    pub shadows: bool,
}

impl Look {
    pub fn settings(
        &self,
        camera: Camera,
        e: f64,
        a: f64,
    ) -> hitex::render::march_layout::Settings {
        use hitex::model::composite::Model;
        hitex::render::march_layout::Settings {
            camera,
            level: self.level.value(),
            lod_bias: self.lod_bias,
            model: match self.transmittance {
                Transmittance::Exponential => Model::Exponential,
                Transmittance::Correlated => Model::Correlated,
            },
            isotropic: self.density == Density::Isotropic,
            light: self.light(e, a),
        }
    }

    pub fn light(&self, irradiance: f64, ambient: f64) -> hitex::render::light::Light {
        let sun = self.sun.normalize();
        hitex::render::light::Light {
            sun,
            irradiance,
            ambient,
            shadows: self.shadows,
        }
    }

    pub fn check(&self) -> Result<()> {
        if !self.lod_bias.is_finite() {
            bail!("--lod-bias must be finite");
        }
        if self.sun.length() == 0.0 || !self.sun.is_finite() {
            bail!("--sun must be a finite, non-zero vector");
        }
        hitex::texture::grid::check_resolution(self.max_resolution).map_err(|_| {
            anyhow::anyhow!(
                "--max-resolution {} is out of range: use 1..={}",
                self.max_resolution,
                hitex::texture::grid::MAX_RESOLUTION
            )
        })
    }
}

#[derive(clap::Args)]
pub struct RenderArgs {
    #[command(flatten)]
    pub look: Look,
    #[arg(help = SCENE_HELP)]
    pub scene: Option<PathBuf>,
    /// cone: the hitex renderer; raster: the mesh by wgpu; reference: the CPU ray tracer.
    #[arg(long, value_enum, default_value_t = Method::Cone)]
    pub method: Method,
    /// Drop hidden voxels before rendering (auto: when the camera is outside the grid).
    #[arg(long, value_enum, default_value_t = Cull::Auto)]
    pub cull_hidden: Cull,
    /// Camera position X,Y,Z [default: framing the scene's bounding sphere].
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub eye: Option<DVec3>,
    /// The point the camera looks at, X,Y,Z [default: the bounding box centre].
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub target: Option<DVec3>,
    /// The camera's up vector, X,Y,Z [default: by --up-axis].
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub up: Option<DVec3>,
    /// Which axis points up in the default camera.
    #[arg(long, value_enum, default_value_t = UpAxis::Y)]
    pub up_axis: UpAxis,
    /// Vertical field of view in degrees.
    #[arg(long, default_value_t = 40.0, allow_hyphen_values = true)]
    pub fov_y: f64,
    /// Image size, WxH.
    #[arg(long, value_parser = parse_size, default_value = "512x512")]
    pub size: (u32, u32),
    /// Sun irradiance E (π: a surface facing the sun with albedo 1 renders 1 with no ambient).
    #[arg(long, default_value_t = std::f64::consts::PI)]
    pub sun_irradiance: f64,
    /// Constant ambient light A, not occluded.
    #[arg(long, default_value_t = 0.1)]
    pub ambient: f64,
    /// Face normals; smooth (the OBJ's vertex normals) is refused: every renderer here shades
    /// with face normals.
    #[arg(long, value_enum, default_value_t = Normals::Face)]
    pub normals: Normals,
    /// Samples per pixel (raster, reference); the cone march takes one cone per pixel.
    #[arg(long)]
    pub samples: Option<u32>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Trace pixel X,Y (column, row from the top; repeatable): every voxel the CPU mirror's
    /// cone composited there, how it was met and shaded (cone only).
    #[arg(long, value_parser = parse_pixel)]
    pub trace: Vec<(u32, u32)>,
    /// The image to write (.png: sRGB, straight alpha; .exr: linear, premultiplied).
    #[arg(short = 'o', long)]
    pub out: PathBuf,
}

#[cfg(feature = "viewer")]
#[derive(clap::Args)]
pub struct ViewArgs {
    #[command(flatten)]
    pub look: Look,
    #[arg(help = SCENE_HELP)]
    pub scene: Option<PathBuf>,
    /// Window size.
    #[arg(long, value_parser = parse_size, default_value = "1024x720")]
    pub size: (u32, u32),
    /// Render --frames frames into the window, save the last here (PNG) and exit.
    #[arg(long)]
    pub screenshot: Option<PathBuf>,
    /// Frames to render before the screenshot.
    #[arg(long, default_value_t = 3)]
    pub frames: u32,
}

macro_rules! value_enums {
    ($($name:ident { $($v:ident),* })*) => {$(
        #[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
        pub enum $name { $($v),* }
    )*};
}
value_enums! {
    Method { Cone, Raster, Reference }
    Density { Directional, Isotropic }
    Transmittance { Correlated, Exponential }
    Cull { Auto, On, Off }
    UpAxis { Y, Z }
    Normals { Face, Smooth }
    OnOff { On, Off }
}

#[derive(Subcommand)]
pub enum GenCmd {
    /// A building interior: two storeys of arches around a court, thin walls, a roof (metres); prints the inside view's --eye and --target.
    Arcade {
        /// The mesh to write (.obj).
        #[arg(short = 'o', long)]
        out: PathBuf,
    },
    /// A bamboo clump (≥ 40K triangles), with its .mtl beside it.
    Bamboo {
        /// Random seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Only its leaves (the same leaves; no culms or branches).
        #[arg(long)]
        leaves_only: bool,
        /// The mesh to write (.obj).
        #[arg(short = 'o', long)]
        out: PathBuf,
    },
    /// Plates of strips one unit apart (build at --resolution SIDE: a unit is a voxel); prints the exact head-on coverage.
    Grating {
        /// Number of plates.
        #[arg(long, default_value_t = 8)]
        plates: u32,
        /// Strip width in units (the period is twice that).
        #[arg(long, default_value_t = 0.7)]
        width: f64,
        /// Each plate turned in place about its strip axis, degrees (the strips stay over each other).
        #[arg(long, default_value_t = 0.0)]
        turn: f64,
        /// Plate i's strips moved by i·SHIFT strip widths.
        #[arg(long, default_value_t = 0.0)]
        shift: f64,
        /// The mesh to write (.obj).
        #[arg(short = 'o', long)]
        out: PathBuf,
    },
    /// A clump of randomly turned leaves (foliage without culms), with its .mtl beside it.
    Leaves {
        /// Number of leaves.
        #[arg(long, default_value_t = 2000)]
        count: u32,
        /// Random seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The mesh to write (.obj).
        #[arg(short = 'o', long)]
        out: PathBuf,
    },
    /// Thin vertical cylinders (diameters 0.1–0.5 units) at random places in [8, 120]² (build at --resolution 128: a unit is a voxel); prints the exact coverage seen along z.
    Stand {
        /// Number of cylinders.
        #[arg(long, default_value_t = 300)]
        count: u32,
        /// Random seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The mesh to write (.obj).
        #[arg(short = 'o', long)]
        out: PathBuf,
    },
    /// A scene file of N bamboo instances on a hillside, with the meshes it names beside it.
    Grove {
        /// Number of bamboo instances.
        #[arg(long)]
        count: u32,
        /// Random seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The scene file to write (.toml).
        #[arg(short = 'o', long)]
        out: PathBuf,
    },
}
