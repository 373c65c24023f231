//! The cone-march renderer on the GPU (`shaders/cone_march.wgsl`): uploads a pyramid, renders an
//! image into an Rgba32Float target (linear, premultiplied; alpha = coverage) and reads it back.
//! CPU mirror: `src/cpu/cone_march.rs`.

use crate::gpu::context::GpuContext;
use crate::model::composite::Model;
use crate::render::camera::Camera;
use crate::render::light::Light;
use crate::render::scene::Instance;
use crate::texture::grid::Grid;
use crate::texture::pyramid::Pyramid;
use anyhow::{bail, Result};
use glam::DVec3;
use wgpu::util::DeviceExt;

pub const MAX_LEVELS: usize = 16;
/// Textures per scene: their level tables live in the uniform block, which the march reads at
/// every step (a storage table cost 1.6× the render time on lavapipe).
pub const MAX_TEXTURES: usize = 16;
pub const AUTO_LEVEL: u32 = u32::MAX;

/// What to render besides the camera: the shading model of DESIGN and the ablations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    pub camera: Camera,
    /// None: the level matching the cone width.
    pub level: Option<u32>,
    pub lod_bias: f64,
    pub model: Model,
    pub isotropic: bool,
    pub light: Light,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LevelInfo {
    pub dims: [u32; 4],
    pub bricks: [u32; 4],
}

/// Per texture (`TextureInfo` in the shader): level count, payload stride and first payload
/// word; albedo; the level table into the concatenated arrays.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct TextureInfo {
    pub info: [u32; 4],
    pub albedo: [f32; 4],
    pub levels: [LevelInfo; MAX_LEVELS],
}

/// Per instance and frame (`Instance` in the shader): the rows of the world → grid rotation
/// (w of the first: world units per grid unit), the eye in the instance's grid space (w: the
/// texture, bitcast), the tint.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct InstanceGpu {
    pub rot0: [f32; 4],
    pub rot1: [f32; 4],
    pub rot2: [f32; 4],
    pub eye: [f32; 4],
    pub tint: [f32; 4],
}

/// Uniform block of `cone_march.wgsl` (`RenderParams`); a test checks the layout against naga.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub struct RenderParams {
    pub eye: [f32; 4],
    pub right: [f32; 4],
    pub up: [f32; 4],
    pub fwd: [f32; 4],
    pub sun: [f32; 4],
    pub albedo: [f32; 4],
    pub size: [u32; 4],
    pub flags: [u32; 4],
    pub top_lo: [f32; 4],
    pub top_cell: [f32; 4],
    pub top_dims: [u32; 4],
    pub textures: [TextureInfo; MAX_TEXTURES],
}

/// Pyramids and the instances placing them: what the cone march renders. A plain mesh or
/// `.htex` is one instance of one texture with the identity transform.
pub struct Instanced<'a> {
    pub pyramids: Vec<&'a Pyramid>,
    pub instances: Vec<Instance>,
}

impl<'a> Instanced<'a> {
    pub fn single(p: &'a Pyramid) -> Self {
        Self {
            pyramids: vec![p],
            instances: vec![Instance::identity(0)],
        }
    }

    /// The texture's grid box in its own (mesh) coordinates.
    pub fn local_box(&self, texture: u32) -> (DVec3, DVec3) {
        let g = self.pyramids[texture as usize].levels[0].grid();
        let lo = DVec3::from(g.origin);
        let size = DVec3::new(g.dims[0] as f64, g.dims[1] as f64, g.dims[2] as f64) * g.h;
        (lo, lo + size)
    }

    /// The world box around every instance.
    pub fn world_box(&self) -> (DVec3, DVec3) {
        crate::render::scene::world_box(&self.instances, |t| self.local_box(t))
    }

    pub fn grids(&self) -> Vec<Grid> {
        self.pyramids.iter().map(|p| p.levels[0].grid()).collect()
    }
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
    pub lo: DVec3,
    pub cell: DVec3,
    pub dims: [u32; 3],
    /// cell c lists cells[cells[c]..cells[c + 1]].
    pub cells: Vec<u32>,
}

pub fn top_grid(s: &Instanced) -> TopGrid {
    let boxes: Vec<(DVec3, DVec3)> = s
        .instances
        .iter()
        .map(|i| {
            let (a, b) = s.local_box(i.texture);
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
    pub index: Vec<u32>,
    pub masks: Vec<u32>,
    pub kept: Vec<u32>,
    /// Per slot and mask word: texture-local voxel number of the word's first kept voxel.
    pub ranks: Vec<u32>,
    pub payload: Vec<u32>,
    pub textures: Vec<TextureInfo>,
}

/// Per texture: its level table into the concatenated arrays (`scene_arrays` lays them out in
/// this order), from the arrays' lengths alone — the CPU mirror needs the table, not the copies.
pub fn texture_table(s: &Instanced) -> Result<Vec<TextureInfo>> {
    if s.pyramids.len() > MAX_TEXTURES {
        bail!(
            "the scene has {} textures; the renderer takes at most {MAX_TEXTURES}",
            s.pyramids.len()
        );
    }
    let (mut index, mut slots, mut words) = (0u32, 0u32, 0u32);
    let mut table = Vec::new();
    for p in &s.pyramids {
        if p.levels.len() > MAX_LEVELS {
            bail!(
                "the pyramid has {} levels; the renderer takes at most {MAX_LEVELS}",
                p.levels.len()
            );
        }
        let mut levels = [LevelInfo::default(); MAX_LEVELS];
        let first_word = words;
        for (k, l) in p.levels.iter().enumerate() {
            let (g, bd) = (l.grid(), l.grid().brick_dims());
            levels[k] = LevelInfo {
                dims: [g.dims[0], g.dims[1], g.dims[2], index],
                bricks: [bd[0], bd[1], bd[2], slots],
            };
            index += l.pool.index.len() as u32;
            slots += (l.pool.masks.len() / 16) as u32;
            words += l.payload.len() as u32;
        }
        table.push(TextureInfo {
            info: [p.levels.len() as u32, p.levels[0].stride, first_word, 0],
            albedo: [p.albedo[0], p.albedo[1], p.albedo[2], 0.0],
            levels,
        });
    }
    Ok(table)
}

pub fn scene_arrays(s: &Instanced) -> Result<SceneArrays> {
    let mut a = SceneArrays {
        index: Vec::new(),
        masks: Vec::new(),
        kept: Vec::new(),
        ranks: Vec::new(),
        payload: Vec::new(),
        textures: texture_table(s)?,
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

/// The pyramids and the top grid resident on the GPU, with what each frame's instance records
/// are made from.
pub struct GpuScene {
    buffers: [wgpu::Buffer; 6],
    textures: Vec<TextureInfo>,
    pub bytes: u64,
    pub top: TopGrid,
    grids: Vec<Grid>,
    levels: Vec<u32>,
    pub instances: Vec<Instance>,
}

pub struct Renderer {
    layout: wgpu::BindGroupLayout,
    pipeline: wgpu::RenderPipeline,
    module: wgpu::ShaderModule,
    pl: wgpu::PipelineLayout,
}

pub const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Float;

fn make_pipeline(
    ctx: &GpuContext,
    module: &wgpu::ShaderModule,
    pl: &wgpu::PipelineLayout,
    format: wgpu::TextureFormat,
    blend: Option<wgpu::BlendState>,
) -> wgpu::RenderPipeline {
    ctx.device
        .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("cone_march"),
            layout: Some(pl),
            vertex: wgpu::VertexState {
                module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            fragment: Some(wgpu::FragmentState {
                module,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format,
                    blend,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            primitive: Default::default(),
            depth_stencil: None,
            multisample: Default::default(),
            multiview_mask: None,
            cache: None,
        })
}

impl Renderer {
    /// A pipeline drawing into a window's `format`: the premultiplied image over what the pass
    /// cleared to (an sRGB surface format encodes the linear colour).
    pub fn display_pipeline(
        &self,
        ctx: &GpuContext,
        format: wgpu::TextureFormat,
    ) -> wgpu::RenderPipeline {
        make_pipeline(
            ctx,
            &self.module,
            &self.pl,
            format,
            Some(wgpu::BlendState::PREMULTIPLIED_ALPHA_BLENDING),
        )
    }

    /// The per-frame buffers and bind group (the caller draws a fullscreen triangle).
    pub fn bind(
        &self,
        ctx: &GpuContext,
        scene: &GpuScene,
        s: &Settings,
    ) -> (Vec<wgpu::Buffer>, wgpu::BindGroup) {
        let uni = ctx
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("render params"),
                contents: bytemuck::bytes_of(&params(
                    &scene.textures,
                    scene.instances.len(),
                    &scene.top,
                    s,
                )),
                usage: wgpu::BufferUsages::UNIFORM,
            });
        let recs = records(&scene.grids, &scene.instances, s.camera.eye);
        let inst = ctx.storage_init("instances", bytemuck::cast_slice(&recs));
        let mut entries = vec![wgpu::BindGroupEntry {
            binding: 0,
            resource: uni.as_entire_binding(),
        }];
        let bufs: [&wgpu::Buffer; 7] = [
            &scene.buffers[0],
            &scene.buffers[1],
            &scene.buffers[2],
            &scene.buffers[3],
            &scene.buffers[4],
            &inst,
            &scene.buffers[5],
        ];
        for (i, b) in bufs.iter().enumerate() {
            entries.push(wgpu::BindGroupEntry {
                binding: i as u32 + 1,
                resource: b.as_entire_binding(),
            });
        }
        let bg = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("cone_march"),
            layout: &self.layout,
            entries: &entries,
        });
        (vec![uni, inst], bg)
    }

    pub fn new(ctx: &GpuContext) -> Result<Self> {
        ctx.scoped("compiling the cone march", || {
            let module = ctx
                .device
                .create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some("cone_march"),
                    source: wgpu::ShaderSource::Wgsl(
                        crate::gpu::shaders::source("cone_march").into(),
                    ),
                });
            let entry = |b: u32, ty: wgpu::BufferBindingType| wgpu::BindGroupLayoutEntry {
                binding: b,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            };
            let ro = wgpu::BufferBindingType::Storage { read_only: true };
            let layout = ctx
                .device
                .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                    label: Some("cone_march"),
                    entries: &[
                        entry(0, wgpu::BufferBindingType::Uniform),
                        entry(1, ro),
                        entry(2, ro),
                        entry(3, ro),
                        entry(4, ro),
                        entry(5, ro),
                        entry(6, ro),
                        entry(7, ro),
                    ],
                });
            let pl = ctx
                .device
                .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                    label: Some("cone_march"),
                    bind_group_layouts: &[Some(&layout)],
                    immediate_size: 0,
                });
            let pipeline = make_pipeline(ctx, &module, &pl, FORMAT, None);
            Ok(Self {
                layout,
                pipeline,
                module,
                pl,
            })
        })
    }

    /// One pyramid as it is (one instance, identity transform).
    pub fn upload(&self, ctx: &GpuContext, p: &Pyramid) -> Result<GpuScene> {
        self.upload_instanced(ctx, &Instanced::single(p))
    }

    pub fn upload_instanced(&self, ctx: &GpuContext, s: &Instanced) -> Result<GpuScene> {
        let a = scene_arrays(s)?;
        let top = top_grid(s);
        let arrays: [(&str, &[u8]); 6] = [
            ("brick index", bytemuck::cast_slice(&a.index)),
            ("occupancy masks", bytemuck::cast_slice(&a.masks)),
            ("payload masks", bytemuck::cast_slice(&a.kept)),
            ("payload ranks", bytemuck::cast_slice(&a.ranks)),
            ("payload", bytemuck::cast_slice(&a.payload)),
            ("top grid", bytemuck::cast_slice(&top.cells)),
        ];
        let records = (s.instances.len() * std::mem::size_of::<InstanceGpu>()) as u64;
        ctx.check_binding("the scene's instances", records)?;
        let mut bytes = records;
        for (what, v) in &arrays {
            ctx.check_binding(&format!("the scene's {what}"), v.len() as u64)?;
            bytes += v.len() as u64;
        }
        let buffers = arrays.map(|(what, v)| ctx.storage_init(what, v));
        Ok(GpuScene {
            buffers,
            textures: a.textures.clone(),
            bytes,
            top,
            grids: s.grids(),
            levels: s.pyramids.iter().map(|p| p.levels.len() as u32).collect(),
            instances: s.instances.clone(),
        })
    }

    /// Renders `runs` times (timing the last with timestamp queries) and returns the image as
    /// linear premultiplied RGBA rows (row 0 at the top) and the GPU ms of the last run.
    pub fn render(
        &self,
        ctx: &GpuContext,
        scene: &GpuScene,
        s: &Settings,
        runs: u32,
    ) -> Result<(Vec<[f32; 4]>, Vec<f64>)> {
        let (w, h) = (s.camera.width, s.camera.height);
        let max_dim = ctx.limits.max_texture_dimension_2d;
        if w > max_dim || h > max_dim {
            bail!("--size {w}x{h} exceeds the device's {max_dim}-pixel texture limit");
        }
        ctx.scoped("rendering", || {
            let (_bufs, bg) = self.bind(ctx, scene, s);
            let tex = ctx.device.create_texture(&wgpu::TextureDescriptor {
                label: Some("image"),
                size: wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: FORMAT,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
                view_formats: &[],
            });
            let view = tex.create_view(&Default::default());
            let mut prof = crate::gpu::context::Profiler::new(ctx, runs);
            for run in 0..runs {
                let mut enc = ctx.device.create_command_encoder(&Default::default());
                {
                    let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                        label: Some("cone_march"),
                        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                            view: &view,
                            depth_slice: None,
                            resolve_target: None,
                            ops: wgpu::Operations {
                                load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                                store: wgpu::StoreOp::Store,
                            },
                        })],
                        depth_stencil_attachment: None,
                        timestamp_writes: prof.render_pass(&format!("run {run}")),
                        occlusion_query_set: None,
                        multiview_mask: None,
                    });
                    pass.set_pipeline(&self.pipeline);
                    pass.set_bind_group(0, &bg, &[]);
                    pass.draw(0..3, 0..1);
                }
                ctx.queue.submit([enc.finish()]);
                ctx.wait()?;
            }
            let times = prof.finish(ctx)?.into_iter().map(|(_, ms)| ms).collect();
            let bytes = ctx.read_texture(&tex, w, h, 16)?;
            let img = bytemuck::pod_collect_to_vec::<u8, f32>(&bytes)
                .chunks_exact(4)
                .map(|c| [c[0], c[1], c[2], c[3]])
                .collect();
            Ok((img, times))
        })
    }
}

/// The range of levels the auto level selection uses over the instances' grids as seen from
/// the camera (or the forced level, clamped per texture as the shader does).
pub fn levels_used(scene: &GpuScene, s: &Settings) -> (u32, u32) {
    let (mut k0, mut k1) = (u32::MAX, 0);
    for (i, r) in scene
        .instances
        .iter()
        .zip(records(&scene.grids, &scene.instances, s.camera.eye))
    {
        let g = scene.grids[i.texture as usize];
        let top = scene.levels[i.texture as usize] - 1;
        let (a, b) = match s.level {
            Some(k) => (k.min(top), k.min(top)),
            None => {
                let eye = DVec3::new(r.eye[0] as f64, r.eye[1] as f64, r.eye[2] as f64);
                let hi = DVec3::new(g.dims[0] as f64, g.dims[1] as f64, g.dims[2] as f64);
                let near = eye.clamp(DVec3::ZERO, hi).distance(eye);
                let far = (0..8)
                    .map(|c| {
                        DVec3::new(
                            if c & 1 != 0 { hi.x } else { 0.0 },
                            if c & 2 != 0 { hi.y } else { 0.0 },
                            if c & 4 != 0 { hi.z } else { 0.0 },
                        )
                    })
                    .map(|c| c.distance(eye))
                    .fold(0.0, f64::max);
                let k = |t: f64| {
                    let w = (t * s.camera.pixel_angle()).max(1e-6);
                    ((w.log2() + s.lod_bias).floor()).clamp(0.0, top as f64) as u32
                };
                (k(near), k(far))
            }
        };
        k0 = k0.min(a);
        k1 = k1.max(b);
    }
    (k0, k1)
}
