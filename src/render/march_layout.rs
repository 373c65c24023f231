//! What the cone march reads, laid out as the shader reads it (`shaders/cone_march.wgsl`): the
//! render settings, the uniform block, per-texture level tables into the concatenated pyramid
//! arrays, per-instance records and the top-level grid over the instances. The GPU renderer and
//! its CPU mirror (`src/cpu/cone_march.rs`) both read this; neither owns it.

use crate::error::Result;
use crate::model::composite::Model;
use crate::model::march::{AUTO_LEVEL, MAX_LEVELS, MAX_TEXTURES};
use crate::render::camera::Camera;
use crate::render::light::Light;
use crate::render::scene::Instance;
use crate::texture::grid::Grid;
use crate::texture::pyramid::Pyramid;
use glam::DVec3;

/// What to render besides the camera: the shading model of DESIGN and the ablations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// The camera.
    pub camera: Camera,
    /// None: the level matching the cone width.
    pub level: Option<u32>,
    /// Added to the level the cone width picks.
    pub lod_bias: f64,
    /// Correlated or exponential compositing.
    pub model: Model,
    /// Average the directional densities (the ablation).
    pub isotropic: bool,
    /// The light.
    pub light: Light,
}

impl Settings {
    /// DESIGN's defaults for `camera`: auto level, no bias, correlated directional densities,
    /// the default light.
    pub fn new(camera: Camera) -> Self {
        Self {
            camera,
            level: None,
            lod_bias: 0.0,
            model: Model::Correlated,
            isotropic: false,
            light: Light::default(),
        }
    }
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
/// Per level (`LevelInfo` in the shader).
pub struct LevelInfo {
    /// xyz: voxel dims; w: first index word in the scene's index array.
    pub dims: [u32; 4],
    /// xyz: brick dims; w: first slot in the scene's mask arrays.
    pub bricks: [u32; 4],
}

/// Per texture (`TextureInfo` in the shader): level count, payload stride and first payload
/// word; albedo; the level table into the concatenated arrays.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct TextureInfo {
    /// x: levels; y: payload stride; z: first payload word.
    pub info: [u32; 4],
    /// rgb: the albedo where the payload carries none.
    pub albedo: [f32; 4],
    /// The level table.
    pub levels: [LevelInfo; MAX_LEVELS],
}

/// Per instance and frame (`Instance` in the shader): the rows of the world → grid rotation
/// (w of the first: world units per grid unit), the eye in the instance's grid space (w: the
/// texture, bitcast), the tint.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct InstanceGpu {
    /// First row of the world → grid rotation; w: world units per grid unit.
    pub rot0: [f32; 4],
    /// Second row.
    pub rot1: [f32; 4],
    /// Third row.
    pub rot2: [f32; 4],
    /// The eye in grid space; w: the texture index (bitcast).
    pub eye: [f32; 4],
    /// rgb: the albedo tint.
    pub tint: [f32; 4],
}

/// Uniform block of `cone_march.wgsl` (`RenderParams`); a test checks the layout against naga.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub struct RenderParams {
    /// xyz: 0 (the frame is eye-relative); w: the pixel angle.
    pub eye: [f32; 4],
    /// xyz: screen right; w: tan(fov/2)·aspect.
    pub right: [f32; 4],
    /// xyz: screen up; w: tan(fov/2).
    pub up: [f32; 4],
    /// xyz: view direction; w: LOD bias.
    pub fwd: [f32; 4],
    /// xyz: toward the sun; w: irradiance / π.
    pub sun: [f32; 4],
    /// w: ambient.
    pub albedo: [f32; 4],
    /// Width, height, instances, forced level (AUTO_LEVEL: by cone width).
    pub size: [u32; 4],
    /// 1 for exponential, 1 for isotropic, 1 with shadows.
    pub flags: [u32; 4],
    /// The top grid's low corner, eye-relative.
    pub top_lo: [f32; 4],
    /// The top grid's cell size.
    pub top_cell: [f32; 4],
    /// The top grid's dims.
    pub top_dims: [u32; 4],
    /// The texture table.
    pub textures: [TextureInfo; MAX_TEXTURES],
}

/// Pyramids and the instances placing them: what the cone march renders. A plain mesh or
/// `.htex` is one instance of one texture with the identity transform.
pub struct Instanced<'a> {
    /// The textures.
    pub pyramids: Vec<&'a Pyramid>,
    /// The placements.
    pub instances: Vec<Instance>,
}

impl<'a> Instanced<'a> {
    /// One pyramid as it is (one identity instance).
    pub fn single(p: &'a Pyramid) -> Self {
        Self {
            pyramids: vec![p],
            instances: vec![Instance::identity(0)],
        }
    }

    /// The texture's grid box in its own (mesh) coordinates.
    pub fn local_box(&self, texture: u32) -> (DVec3, DVec3) {
        grid_box(&self.pyramids[texture as usize].levels[0].grid())
    }

    /// The world box around every instance.
    pub fn world_box(&self) -> (DVec3, DVec3) {
        crate::render::scene::world_box(&self.instances, |t| self.local_box(t))
    }

    /// Each texture's level-0 grid.
    pub fn grids(&self) -> Vec<Grid> {
        self.pyramids.iter().map(|p| p.levels[0].grid()).collect()
    }

    /// The pyramids' sizes.
    pub fn shapes(&self) -> Vec<TextureShape> {
        self.pyramids.iter().map(|p| TextureShape::of(p)).collect()
    }
}

/// A grid's box in its own (mesh) coordinates.
pub fn grid_box(g: &Grid) -> (DVec3, DVec3) {
    let lo = DVec3::from(g.origin);
    let size = DVec3::new(g.dims[0] as f64, g.dims[1] as f64, g.dims[2] as f64) * g.h;
    (lo, lo + size)
}

/// The per-frame instance records: everything relative to `eye`, computed in f64 (a scene far
/// from the origin keeps its precision).
pub fn records(grids: &[Grid], instances: &[Instance], eye: DVec3) -> Vec<InstanceGpu> {
    instances
        .iter()
        .map(|i| {
            let g = grids[i.texture as usize];
            let sh = i.scale * g.h;
            let e = (i.to_local(eye) - DVec3::from(g.origin)) / g.h;
            let r = i.rotation;
            let v4 = |v: DVec3, w: f32| [v.x as f32, v.y as f32, v.z as f32, w];
            InstanceGpu {
                rot0: v4(r.x_axis, sh as f32),
                rot1: v4(r.y_axis, 0.0),
                rot2: v4(r.z_axis, 0.0),
                eye: v4(e, f32::from_bits(i.texture)),
                tint: [i.tint[0], i.tint[1], i.tint[2], 0.0],
            }
        })
        .collect()
}

/// The top-level grid over the instances' world boxes: each instance is listed in every cell its
/// box (padded by 10⁻⁴ of its diagonal, so rounding never loses an entry) overlaps. About four
/// cells per instance, near-cubical; one cell for one instance.
pub struct TopGrid {
    /// Low corner (world).
    pub lo: DVec3,
    /// Cell size (world).
    pub cell: DVec3,
    /// Cells per axis.
    pub dims: [u32; 3],
    /// Cell c lists `cells[cells[c]..cells[c + 1]]`.
    pub cells: Vec<u32>,
}

/// The top-level grid over a scene's instances.
pub fn top_grid(s: &Instanced) -> TopGrid {
    top_grid_over(&s.grids(), &s.instances)
}

/// The top-level grid over `instances` of textures with level-0 `grids`.
pub fn top_grid_over(grids: &[Grid], instances: &[Instance]) -> TopGrid {
    let boxes: Vec<(DVec3, DVec3)> = instances
        .iter()
        .map(|i| {
            let (a, b) = grid_box(&grids[i.texture as usize]);
            let (a, b) = i.world_box(a, b);
            let pad = (b - a).length() * 1e-4;
            (a - DVec3::splat(pad), b + DVec3::splat(pad))
        })
        .collect();
    let lo = boxes
        .iter()
        .fold(DVec3::splat(f64::INFINITY), |m, b| m.min(b.0));
    let hi = boxes
        .iter()
        .fold(DVec3::splat(f64::NEG_INFINITY), |m, b| m.max(b.1));
    let ext = (hi - lo).max(DVec3::splat(1e-30));
    let target = if boxes.len() <= 1 {
        1.0
    } else {
        4.0 * boxes.len() as f64
    };
    let c = (ext.x * ext.y * ext.z / target).cbrt();
    let dims = [0, 1, 2].map(|a| ((ext[a] / c).round() as u32).clamp(1, 128));
    let cell = DVec3::new(
        ext.x / dims[0] as f64,
        ext.y / dims[1] as f64,
        ext.z / dims[2] as f64,
    );
    let n = (dims[0] * dims[1] * dims[2]) as usize;
    let mut lists: Vec<Vec<u32>> = vec![Vec::new(); n];
    for (id, (a, b)) in boxes.iter().enumerate() {
        let r = |p: DVec3| {
            [0, 1, 2]
                .map(|k| (((p[k] - lo[k]) / cell[k]).floor() as i64).clamp(0, dims[k] as i64 - 1))
        };
        let (c0, c1) = (r(*a), r(*b));
        for z in c0[2]..=c1[2] {
            for y in c0[1]..=c1[1] {
                for x in c0[0]..=c1[0] {
                    let ci = x as usize
                        + dims[0] as usize * (y as usize + dims[1] as usize * z as usize);
                    lists[ci].push(id as u32);
                }
            }
        }
    }
    let mut cells = Vec::with_capacity(n + 1);
    let mut at = (n + 1) as u32;
    for l in &lists {
        cells.push(at);
        at += l.len() as u32;
    }
    cells.push(at);
    for l in &lists {
        cells.extend_from_slice(l);
    }
    TopGrid {
        lo,
        cell,
        dims,
        cells,
    }
}

/// The pyramids' levels concatenated, as the shader reads them.
pub struct SceneArrays {
    /// Brick indices of every level of every texture.
    pub index: Vec<u32>,
    /// Occupancy masks (what empty-space skipping sees).
    pub masks: Vec<u32>,
    /// Payload masks (the voxels that kept payload after culling).
    pub kept: Vec<u32>,
    /// Per slot and mask word: texture-local voxel number of the word's first kept voxel.
    pub ranks: Vec<u32>,
    /// Payloads.
    pub payload: Vec<u32>,
    /// The texture table into these arrays.
    pub textures: Vec<TextureInfo>,
}

/// One level's sizes: what the texture table needs of it.
#[derive(Clone, Copy, Debug)]
pub struct LevelShape {
    /// The level's grid.
    pub grid: Grid,
    /// Allocated bricks (slots).
    pub bricks: u32,
    /// Payload words (voxels × stride).
    pub payload_words: u64,
}

/// A pyramid's sizes, wherever it lives (CPU or GPU): the texture table is made from these.
#[derive(Clone, Debug)]
pub struct TextureShape {
    /// Finest level first.
    pub levels: Vec<LevelShape>,
    /// Payload words per voxel.
    pub stride: u32,
    /// The albedo where the payload carries none.
    pub albedo: [f32; 3],
}

impl TextureShape {
    /// The shape of a pyramid on the CPU.
    pub fn of(p: &Pyramid) -> Self {
        Self {
            levels: p
                .levels
                .iter()
                .map(|l| LevelShape {
                    grid: l.grid(),
                    bricks: (l.pool.masks.len() / crate::texture::grid::BRICK_WORDS as usize)
                        as u32,
                    payload_words: l.payload.len() as u64,
                })
                .collect(),
            stride: p.levels[0].stride,
            albedo: p.albedo,
        }
    }
}

/// Whether the cone march's texture table holds `n` textures (callers can ask before building
/// them).
pub fn check_texture_count(n: usize) -> Result<()> {
    if n > MAX_TEXTURES {
        crate::bail_input!(
            "the scene has {n} textures; the cone march takes at most {MAX_TEXTURES}"
        );
    }
    Ok(())
}

/// Per texture: its level table into the concatenated arrays (`scene_arrays` lays them out in
/// this order), from the sizes alone — the CPU mirror needs the table, not the copies.
pub fn texture_table(shapes: &[TextureShape]) -> Result<Vec<TextureInfo>> {
    check_texture_count(shapes.len())?;
    let (mut index, mut slots, mut words) = (0u32, 0u32, 0u32);
    let mut table = Vec::new();
    for p in shapes {
        if p.levels.len() > MAX_LEVELS {
            crate::bail_input!(
                "the pyramid has {} levels; the renderer takes at most {MAX_LEVELS}",
                p.levels.len()
            );
        }
        let mut levels = [LevelInfo::default(); MAX_LEVELS];
        let first_word = words;
        for (k, l) in p.levels.iter().enumerate() {
            let (g, bd) = (l.grid, l.grid.brick_dims());
            levels[k] = LevelInfo {
                dims: [g.dims[0], g.dims[1], g.dims[2], index],
                bricks: [bd[0], bd[1], bd[2], slots],
            };
            index += g.brick_count() as u32;
            slots += l.bricks;
            words += l.payload_words as u32;
        }
        table.push(TextureInfo {
            info: [p.levels.len() as u32, p.stride, first_word, 0],
            albedo: [p.albedo[0], p.albedo[1], p.albedo[2], 0.0],
            levels,
        });
    }
    Ok(table)
}

/// The CPU side of a scene: every level's arrays concatenated as the shader reads them (the spec of `Renderer::upload_built`).
pub fn scene_arrays(s: &Instanced) -> Result<SceneArrays> {
    let mut a = SceneArrays {
        index: Vec::new(),
        masks: Vec::new(),
        kept: Vec::new(),
        ranks: Vec::new(),
        payload: Vec::new(),
        textures: texture_table(&s.shapes())?,
    };
    for p in &s.pyramids {
        let mut voxel_base = 0u32;
        for l in &p.levels {
            a.index.extend_from_slice(&l.pool.index);
            a.masks.extend_from_slice(&l.pool.masks);
            a.kept.extend_from_slice(l.payload_masks());
            for w in l.payload_masks() {
                a.ranks.push(voxel_base);
                voxel_base += w.count_ones();
            }
            a.payload.extend_from_slice(&l.payload);
        }
    }
    Ok(a)
}

/// The uniform block: the camera frame (eye-relative world), shading, the top grid.
pub fn params(
    textures: &[TextureInfo],
    instances: usize,
    top: &TopGrid,
    st: &Settings,
) -> RenderParams {
    let mut table = [TextureInfo::default(); MAX_TEXTURES];
    table[..textures.len()].copy_from_slice(textures);
    let cam = &st.camera;
    let f = cam.frame();
    let aspect = cam.width as f64 / cam.height as f64;
    let v4 = |v: glam::DVec3, w: f64| [v.x as f32, v.y as f32, v.z as f32, w as f32];
    let l = &st.light;
    let sun = l.sun.normalize();
    RenderParams {
        eye: [0.0, 0.0, 0.0, cam.pixel_angle() as f32],
        right: v4(f.right, f.tan_half * aspect),
        up: v4(f.up, f.tan_half),
        fwd: v4(f.fwd, st.lod_bias),
        sun: v4(sun, l.irradiance / std::f64::consts::PI),
        albedo: [0.0, 0.0, 0.0, l.ambient as f32],
        size: [
            cam.width,
            cam.height,
            instances as u32,
            st.level.unwrap_or(AUTO_LEVEL),
        ],
        flags: [
            (st.model == Model::Exponential) as u32,
            st.isotropic as u32,
            l.shadows as u32,
            0,
        ],
        top_lo: v4(top.lo - cam.eye, 0.0),
        top_cell: v4(top.cell, 0.0),
        top_dims: [top.dims[0], top.dims[1], top.dims[2], 0],
        textures: table,
    }
}
