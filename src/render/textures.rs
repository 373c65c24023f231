//! What a renderer is given: a scene's 3D textures (each from a mesh, built on the GPU, or a
//! saved pyramid) and the instances that place them. Loading any scene kind, building every
//! texture at its resolution (given, from the scene file, or chosen from the camera), the culling
//! policy and the upload into one GPU scene live here, so the binary, the viewer, the bench and
//! a caller's engine share one path. A plain mesh or `.htex` is one texture with one identity
//! instance.

use crate::auto::AutoOr;
use crate::build::pipelines::Pipelines;
use crate::error::{Error, Result};
use crate::gpu::context::GpuContext;
use crate::render::camera::Camera;
use crate::render::cone_march::{GpuScene, Renderer};
use crate::render::march_layout::{grid_box, Instanced};
use crate::render::scene::{auto_resolution, Instance, SceneFile, Source};
use crate::texture::grid::check_resolution;
use crate::texture::mesh::Mesh;
use crate::texture::pyramid::{GpuPyramid, Pyramid};
use glam::DVec3;
use std::path::Path;

/// Resolution where neither the caller, the scene file nor a camera says.
pub const DEFAULT_RESOLUTION: u32 = 256;

/// One 3D texture of a scene.
pub struct Texture {
    /// Its name (the scene file's, or the mesh file's).
    pub name: String,
    /// The triangles, when it comes from a mesh (raster and reference need them).
    pub mesh: Option<Mesh>,
    /// The pyramid on the CPU: a loaded `.htex`, or a built one after culling or download.
    pub pyramid: Option<Pyramid>,
    /// The pyramid as built on the GPU, kept there for rendering.
    pub gpu: Option<GpuPyramid>,
    /// The scene file's resolution (None: chosen), then the one the build used.
    pub resolution: Option<u32>,
}

impl Texture {
    /// A texture to build from `mesh`.
    pub fn from_mesh(name: &str, mesh: Mesh) -> Self {
        Self {
            name: name.to_string(),
            mesh: Some(mesh),
            pyramid: None,
            gpu: None,
            resolution: None,
        }
    }

    /// A texture that is a saved (or otherwise built) pyramid.
    pub fn from_pyramid(name: &str, pyramid: Pyramid) -> Self {
        Self {
            name: name.to_string(),
            mesh: None,
            pyramid: Some(pyramid),
            gpu: None,
            resolution: None,
        }
    }

    /// The texture's own box: the mesh's bbox, or the pyramid's grid.
    pub fn local_box(&self) -> (DVec3, DVec3) {
        if let Some((lo, hi)) = self.mesh.as_ref().and_then(|m| m.bbox()) {
            return (lo.into(), hi.into());
        }
        self.grid()
            .map_or((DVec3::ZERO, DVec3::ZERO), |g| grid_box(&g))
    }

    /// The level-0 grid of the built pyramid.
    pub fn grid(&self) -> Option<crate::texture::grid::Grid> {
        match (&self.pyramid, &self.gpu) {
            (Some(p), _) => Some(p.levels[0].grid()),
            (None, Some(g)) => Some(g.levels[0].grid),
            _ => None,
        }
    }

    /// Levels of the built pyramid (0 before the build).
    pub fn levels(&self) -> usize {
        match (&self.pyramid, &self.gpu) {
            (Some(p), _) => p.levels.len(),
            (None, Some(g)) => g.levels.len(),
            _ => 0,
        }
    }

    /// Per level: stored voxels and bytes (index, masks and payload).
    pub fn level_sizes(&self) -> Vec<(usize, usize)> {
        match (&self.pyramid, &self.gpu) {
            (Some(p), _) => p
                .levels
                .iter()
                .map(|l| {
                    let words = l.pool.index.len() + l.pool.masks.len() + l.payload.len();
                    (l.voxels(), words * 4)
                })
                .collect(),
            (None, Some(g)) => g
                .levels
                .iter()
                .map(|l| {
                    let b = l.index_bytes() + l.mask_bytes() + l.payload_bytes();
                    (l.voxels as usize, b as usize)
                })
                .collect(),
            _ => Vec::new(),
        }
    }

    /// Whether the pyramid had its hidden voxels culled.
    pub fn culled(&self) -> bool {
        self.pyramid.as_ref().is_some_and(|p| p.culled)
    }
}

/// When to cull hidden voxels (DESIGN step 7): culling never changes an image taken from outside
/// a texture's grid, and it makes the pyramid a CPU one (culling runs on the CPU).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum CullPolicy {
    /// Never (what a camera that can go anywhere needs).
    #[default]
    Off,
    /// Every texture whose instances the camera is outside of, where the grid is small enough.
    Auto,
    /// Every texture; an error where the camera is inside one of its instances.
    On,
}

/// How `Textures::build` builds.
#[derive(Clone, Copy, Debug)]
pub struct BuildOptions<'a> {
    /// A resolution for every mesh texture, or `Auto`: the scene file's, else from `camera`.
    pub resolution: AutoOr<u32>,
    /// The cap of a resolution chosen from the camera.
    pub max_resolution: u32,
    /// The camera the scene will be seen from (auto resolution and culling need it).
    pub camera: Option<&'a Camera>,
    /// The culling policy.
    pub cull: CullPolicy,
}

impl Default for BuildOptions<'_> {
    fn default() -> Self {
        Self {
            resolution: AutoOr::Auto,
            max_resolution: 1024,
            camera: None,
            cull: CullPolicy::Off,
        }
    }
}

/// What building one texture did.
#[derive(Clone, Debug, Default)]
pub struct TextureReport {
    /// The texture.
    pub name: String,
    /// The resolution built at (None: a saved pyramid, not built).
    pub resolution: Option<u32>,
    /// When the resolution was chosen from the camera: the world distance of the nearest point.
    pub auto_distance: Option<f64>,
    /// When `auto`'s resolution did not fit the device and a lower one was built: why.
    pub lowered: Option<String>,
    /// Degenerate triangles dropped.
    pub degenerate: usize,
    /// Triangles left after dropping them.
    pub triangles: usize,
    /// Wall ms per build stage (voxelize, payload, reduce).
    pub wall_ms: Vec<(String, f64)>,
    /// GPU ms per pass, when the device has timestamps.
    pub gpu_ms: Vec<(String, f64)>,
    /// Voxels culled per level, when culled.
    pub culled: Option<Vec<u64>>,
}

/// A scene's textures and instances.
pub struct Textures {
    /// The textures, in the order instances name them.
    pub textures: Vec<Texture>,
    /// The placements.
    pub instances: Vec<Instance>,
    /// What the loader ignored of the file, one line each, for the caller to show (a glTF
    /// file's textures, alpha modes, extensions, …).
    pub warnings: Vec<String>,
}

impl Textures {
    /// A scene of `textures` placed by `instances` (each instance names its texture by index).
    pub fn new(textures: Vec<Texture>, instances: Vec<Instance>) -> Result<Self> {
        if instances.is_empty() {
            return Err(Error::Input("the scene has no instances".into()));
        }
        if let Some(i) = instances
            .iter()
            .position(|i| i.texture as usize >= textures.len())
        {
            return Err(Error::Input(format!(
                "instance {i} names texture {}, but the scene has {}",
                instances[i].texture,
                textures.len()
            )));
        }
        Ok(Self {
            textures,
            instances,
            warnings: Vec::new(),
        })
    }

    /// One texture seen as it is (one identity instance).
    pub fn single(texture: Texture) -> Self {
        Self {
            textures: vec![texture],
            instances: vec![Instance::identity(0)],
            warnings: Vec::new(),
        }
    }

    /// Loads a scene of any kind the library reads: an OBJ mesh, a glTF scene (`render::gltf`;
    /// what it ignores lands in `warnings`), a `.htex` pyramid or a TOML scene file of instances.
    pub fn load(path: &Path) -> Result<Self> {
        let name = path.display().to_string();
        if !path.exists() {
            return Err(Error::Input(format!("{name}: no such file")));
        }
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("obj") => {
                let m = load_mesh(path, &name)?;
                let warnings = m.warnings.clone();
                let mut scene = Self::single(Texture::from_mesh(&name, m));
                scene.warnings = warnings;
                Ok(scene)
            }
            Some("htex") => Ok(Self::single(Texture::from_pyramid(
                &name,
                crate::texture::htex::load(path)?,
            ))),
            Some("toml") => Self::load_scene_file(path),
            Some("gltf" | "glb") => {
                let g = crate::render::gltf::load(path)?;
                let textures = g
                    .meshes
                    .into_iter()
                    .map(|m| Texture::from_mesh(&m.name.clone(), m))
                    .collect();
                let mut scene = Self::new(textures, g.instances)?;
                scene.warnings = g.warnings;
                Ok(scene)
            }
            _ => Err(Error::Input(format!(
                "{name}: unknown scene type (expected {})",
                SCENE_KINDS
            ))),
        }
    }

    fn load_scene_file(path: &Path) -> Result<Self> {
        let sf = SceneFile::load(path)?;
        let mut textures = Vec::new();
        let mut warnings = Vec::new();
        for t in &sf.textures {
            let (Source::Mesh(file) | Source::Htex(file)) = &t.source;
            if !file.exists() {
                return Err(Error::Input(format!(
                    "{}: texture \"{}\": {}: no such file",
                    path.display(),
                    t.name,
                    file.display()
                )));
            }
            let mut tex = match &t.source {
                Source::Mesh(p) if crate::render::gltf::is_gltf(p) => {
                    let g = crate::render::gltf::load(p)?;
                    warnings.extend(g.warnings.iter().cloned());
                    Texture::from_mesh(&t.name, g.merged(&p.display().to_string()))
                }
                Source::Mesh(p) => {
                    let m = load_mesh(p, &format!("{}: texture \"{}\"", path.display(), t.name))?;
                    warnings.extend(m.warnings.iter().cloned());
                    Texture::from_mesh(&t.name, m)
                }
                Source::Htex(p) => Texture::from_pyramid(&t.name, crate::texture::htex::load(p)?),
            };
            tex.resolution = t.resolution;
            textures.push(tex);
        }
        let mut scene = Self::new(textures, sf.instances)?;
        scene.warnings = warnings;
        Ok(scene)
    }

    /// The world box around every instance.
    pub fn world_box(&self) -> ([f64; 3], [f64; 3]) {
        // Each texture's box once: a mesh's box walks all its vertices, and a grove has
        // thousands of instances of a few textures.
        let boxes: Vec<(DVec3, DVec3)> = self.textures.iter().map(Texture::local_box).collect();
        let (lo, hi) = crate::render::scene::world_box(&self.instances, |t| boxes[t as usize]);
        (lo.into(), hi.into())
    }

    /// Triangles drawn over all instances (what the raster pays for).
    pub fn triangles(&self) -> u64 {
        self.instances
            .iter()
            .map(|i| {
                self.textures[i.texture as usize]
                    .mesh
                    .as_ref()
                    .map_or(0, |m| m.triangles.len() as u64)
            })
            .sum()
    }

    /// The most levels of any texture (after the build).
    pub fn levels(&self) -> usize {
        self.textures.iter().map(Texture::levels).max().unwrap_or(0)
    }

    /// Every texture's mesh, for the renderers that draw triangles; the first texture that has
    /// none (a `.htex`) is the error.
    pub fn meshes(&self) -> std::result::Result<Vec<&Mesh>, &str> {
        self.textures
            .iter()
            .map(|t| t.mesh.as_ref().ok_or(t.name.as_str()))
            .collect()
    }

    /// Builds every mesh texture not yet built and applies the culling policy.
    pub fn build(
        &mut self,
        ctx: &GpuContext,
        pipes: &Pipelines,
        opts: &BuildOptions,
    ) -> Result<Vec<TextureReport>> {
        check_resolution(opts.max_resolution)?;
        if let AutoOr::Value(n) = opts.resolution {
            check_resolution(n)?;
        }
        let mut reports = Vec::new();
        for ti in 0..self.textures.len() {
            let placed: Vec<&Instance> = self
                .instances
                .iter()
                .filter(|i| i.texture as usize == ti)
                .collect();
            let t = &self.textures[ti];
            let mut report = TextureReport {
                name: t.name.clone(),
                ..Default::default()
            };
            if let (Some(mesh), None, None) = (&t.mesh, &t.pyramid, &t.gpu) {
                let res = match (opts.resolution, t.resolution, opts.camera) {
                    (AutoOr::Value(n), _, _) => n,
                    (AutoOr::Auto, Some(n), _) => n,
                    (AutoOr::Auto, None, Some(cam)) => {
                        let (n, d) = auto_resolution(mesh, &placed, cam, opts.max_resolution);
                        report.auto_distance = Some(d);
                        n
                    }
                    (AutoOr::Auto, None, None) => DEFAULT_RESOLUTION,
                };
                check_resolution(res)?;
                let auto = opts.resolution == AutoOr::Auto && t.resolution.is_none();
                let fitted = crate::texture::fit::build_fitting(ctx, pipes, mesh, res, auto)?;
                let (gm, gp, res) = (fitted.mesh, fitted.pyramid, fitted.resolution);
                report.lowered = fitted.lowered;
                report.degenerate = gm.degenerate;
                report.triangles = gm.triangles.len();
                report.resolution = Some(res);
                report.wall_ms = gp.wall_ms.clone();
                report.gpu_ms = gp.gpu_ms.clone();
                let t = &mut self.textures[ti];
                t.resolution = Some(res);
                t.gpu = Some(gp);
            }
            report.culled = self.apply_culling(ctx, ti, opts)?;
            reports.push(report);
        }
        Ok(reports)
    }

    /// Culls texture `ti` where the policy and the camera say so; an error where a culled
    /// pyramid would be seen from inside.
    fn apply_culling(
        &mut self,
        ctx: &GpuContext,
        ti: usize,
        opts: &BuildOptions,
    ) -> Result<Option<Vec<u64>>> {
        let t = &self.textures[ti];
        let Some(grid) = t.grid() else {
            return Ok(None);
        };
        let (lo, hi) = grid_box(&grid);
        let inside = opts.camera.is_some_and(|cam| {
            self.instances
                .iter()
                .filter(|i| i.texture as usize == ti)
                .any(|i| {
                    let l = i.to_local(cam.eye);
                    (0..3).all(|a| l[a] >= lo[a] && l[a] <= hi[a])
                })
        });
        if t.culled() {
            if inside {
                return Err(Error::Culling(format!(
                    "texture \"{}\": the pyramid is culled, so the camera must stay outside its instances (it is inside one)",
                    t.name
                )));
            }
            return Ok(None);
        }
        let voxels = grid.voxel_count();
        let cull = match opts.cull {
            CullPolicy::Off => false,
            CullPolicy::Auto => {
                opts.camera.is_some() && !inside && voxels <= crate::build::cull::MAX_CULL_VOXELS
            }
            CullPolicy::On => {
                if inside {
                    return Err(Error::Culling(format!(
                        "texture \"{}\": culling was asked for, but the camera is inside its grid, where culled voxels could be seen",
                        t.name
                    )));
                }
                true
            }
        };
        if !cull {
            return Ok(None);
        }
        let t = &mut self.textures[ti];
        let mut p = match t.pyramid.take() {
            Some(p) => p,
            None => t.gpu.take().expect("a built texture").download(ctx)?,
        };
        let culled = crate::build::cull::cull(&mut p)?;
        t.pyramid = Some(p);
        t.gpu = None;
        Ok(Some(culled))
    }

    /// The pyramids on the CPU (downloading GPU-built ones), for the CPU mirror and `.htex`.
    pub fn download(&mut self, ctx: &GpuContext) -> Result<()> {
        for t in &mut self.textures {
            if t.pyramid.is_none() {
                if let Some(g) = &t.gpu {
                    t.pyramid = Some(g.download(ctx)?);
                }
            }
        }
        Ok(())
    }

    /// The CPU pyramids and instances, as the CPU mirror takes them (after `download`).
    pub fn instanced(&self) -> Result<Instanced<'_>> {
        let pyramids = self
            .textures
            .iter()
            .map(|t| {
                t.pyramid.as_ref().ok_or_else(|| {
                    Error::Input(format!(
                        "texture \"{}\" has no CPU pyramid (build and download it first)",
                        t.name
                    ))
                })
            })
            .collect::<Result<_>>()?;
        Ok(Instanced {
            pyramids,
            instances: self.instances.clone(),
        })
    }

    /// The scene resident on the GPU for the cone march. Pyramids built on the GPU stay there;
    /// loaded ones are uploaded. A culled pyramid (its payload masks differ from its occupancy)
    /// makes the whole scene go through the CPU arrays.
    pub fn upload(&self, ctx: &GpuContext, renderer: &Renderer) -> Result<GpuScene> {
        if self.textures.iter().any(|t| t.levels() == 0) {
            return Err(Error::Input("the scene has textures not yet built".into()));
        }
        if self.textures.iter().any(Texture::culled) {
            let downloaded: Vec<Option<Pyramid>> = self
                .textures
                .iter()
                .map(|t| match (&t.pyramid, &t.gpu) {
                    (None, Some(g)) => g.download(ctx).map(Some),
                    _ => Ok(None),
                })
                .collect::<Result<_>>()?;
            let pyramids = self
                .textures
                .iter()
                .zip(&downloaded)
                .map(|(t, d)| t.pyramid.as_ref().or(d.as_ref()).expect("a built texture"))
                .collect();
            let s = Instanced {
                pyramids,
                instances: self.instances.clone(),
            };
            return renderer.upload_instanced(ctx, &s);
        }
        let uploaded: Vec<Option<GpuPyramid>> = self
            .textures
            .iter()
            .map(|t| match (&t.gpu, &t.pyramid) {
                (None, Some(p)) => p.upload(ctx).map(Some),
                _ => Ok(None),
            })
            .collect::<Result<_>>()?;
        let pyramids: Vec<&GpuPyramid> = self
            .textures
            .iter()
            .zip(&uploaded)
            .map(|(t, u)| t.gpu.as_ref().or(u.as_ref()).expect("a built texture"))
            .collect();
        renderer.upload_built(ctx, &pyramids, self.instances.clone())
    }
}

/// The scene kinds `Textures::load` reads, for messages and help text.
pub const SCENE_KINDS: &str =
    "a .obj mesh, a .gltf or .glb scene, a .htex pyramid or a .toml scene file";

/// An OBJ mesh, validated and with triangles; `what` names it in errors.
fn load_mesh(path: &Path, what: &str) -> Result<Mesh> {
    let m = Mesh::load_obj(path)?;
    m.validate()?;
    if m.bbox().is_none() {
        return Err(Error::Input(format!("{what}: the mesh has no triangles")));
    }
    Ok(m)
}
