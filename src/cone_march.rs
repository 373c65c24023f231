//! The cone-march renderer on the GPU (`shaders/cone_march.wgsl`): uploads a pyramid, renders an
//! image into an Rgba32Float target (linear, premultiplied; alpha = coverage) and reads it back.
//! CPU mirror: `src/cpu/cone_march.rs`.

use crate::camera::Camera;
use crate::cpu::composite::Model;
use crate::gpu::GpuContext;
use crate::pyramid::Pyramid;
use anyhow::{bail, Result};
use wgpu::util::DeviceExt;

pub const MAX_LEVELS: usize = 16;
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
    pub shadows: bool,
    /// Unit vector toward the sun.
    pub sun: [f64; 3],
    pub irradiance: f64,
    pub ambient: f64,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LevelInfo {
    pub dims: [u32; 4],
    pub bricks: [u32; 4],
}

/// Uniform block of `cone_march.wgsl` (`RenderParams`); a test checks the layout against naga.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct RenderParams {
    pub eye: [f32; 4],
    pub right: [f32; 4],
    pub up: [f32; 4],
    pub fwd: [f32; 4],
    pub sun: [f32; 4],
    pub albedo: [f32; 4],
    pub size: [u32; 4],
    pub flags: [u32; 4],
    pub levels: [LevelInfo; MAX_LEVELS],
}

/// The pyramid's levels concatenated, as the shader reads them.
pub struct SceneArrays {
    pub index: Vec<u32>,
    pub masks: Vec<u32>,
    pub kept: Vec<u32>,
    /// Per slot and mask word: payload index of the word's first kept voxel.
    pub ranks: Vec<u32>,
    pub payload: Vec<u32>,
    pub stride: u32,
}

pub fn scene_arrays(p: &Pyramid) -> Result<SceneArrays> {
    if p.levels.len() > MAX_LEVELS {
        bail!(
            "the pyramid has {} levels; the renderer takes at most {MAX_LEVELS}",
            p.levels.len()
        );
    }
    let mut s = SceneArrays {
        index: Vec::new(),
        masks: Vec::new(),
        kept: Vec::new(),
        ranks: Vec::new(),
        payload: Vec::new(),
        stride: p.levels[0].stride,
    };
    for l in &p.levels {
        let voxel_base = (s.payload.len() / s.stride as usize) as u32;
        s.index.extend_from_slice(&l.pool.index);
        s.masks.extend_from_slice(&l.pool.masks);
        s.kept.extend_from_slice(l.payload_masks());
        let mut run = voxel_base;
        for w in l.payload_masks() {
            s.ranks.push(run);
            run += w.count_ones();
        }
        s.payload.extend_from_slice(&l.payload);
    }
    Ok(s)
}

/// Per level: dims and the level's first entry in the concatenated index, brick dims and its
/// first slot in the concatenated per-slot arrays (the order `scene_arrays` lays them out in).
pub fn level_table(p: &Pyramid) -> Vec<LevelInfo> {
    let (mut index_base, mut slot_base) = (0u32, 0u32);
    p.levels
        .iter()
        .map(|l| {
            let (g, bd) = (l.grid(), l.grid().brick_dims());
            let info = LevelInfo {
                dims: [g.dims[0], g.dims[1], g.dims[2], index_base],
                bricks: [bd[0], bd[1], bd[2], slot_base],
            };
            index_base += l.pool.index.len() as u32;
            slot_base += l.pool.bricks() as u32;
            info
        })
        .collect()
}

/// Grid-space camera frame and the rest of the uniform block.
pub fn params(p: &Pyramid, s: &Settings) -> RenderParams {
    let g = p.levels[0].grid();
    let cam = &s.camera;
    let f = cam.frame();
    let eye = [0, 1, 2].map(|a| ((cam.eye[a] - g.origin[a]) / g.h) as f32);
    let aspect = cam.width as f64 / cam.height as f64;
    let v4 = |v: glam::DVec3, w: f64| [v.x as f32, v.y as f32, v.z as f32, w as f32];
    let mut levels = [LevelInfo::default(); MAX_LEVELS];
    let table = level_table(p);
    levels[..table.len()].copy_from_slice(&table);
    let sun = glam::DVec3::from(s.sun).normalize();
    RenderParams {
        eye: [eye[0], eye[1], eye[2], cam.pixel_angle() as f32],
        right: v4(f.right, f.tan_half * aspect),
        up: v4(f.up, f.tan_half),
        fwd: v4(f.fwd, s.lod_bias),
        sun: v4(sun, s.irradiance / std::f64::consts::PI),
        albedo: [p.albedo[0], p.albedo[1], p.albedo[2], s.ambient as f32],
        size: [
            cam.width,
            cam.height,
            p.levels.len() as u32,
            s.level.unwrap_or(AUTO_LEVEL),
        ],
        flags: [
            (s.model == Model::Exponential) as u32,
            s.isotropic as u32,
            s.shadows as u32,
            p.levels[0].stride,
        ],
        levels,
    }
}

/// The pyramid resident on the GPU for rendering.
pub struct GpuScene {
    buffers: [wgpu::Buffer; 5],
    pub bytes: u64,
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

    /// The uniform buffer and bind group of one frame (the caller draws a fullscreen triangle).
    pub fn bind(
        &self,
        ctx: &GpuContext,
        scene: &GpuScene,
        p: &Pyramid,
        s: &Settings,
    ) -> (wgpu::Buffer, wgpu::BindGroup) {
        let uni = ctx
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("render params"),
                contents: bytemuck::bytes_of(&params(p, s)),
                usage: wgpu::BufferUsages::UNIFORM,
            });
        let mut entries = vec![wgpu::BindGroupEntry {
            binding: 0,
            resource: uni.as_entire_binding(),
        }];
        for (i, b) in scene.buffers.iter().enumerate() {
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
        (uni, bg)
    }

    pub fn new(ctx: &GpuContext) -> Result<Self> {
        ctx.scoped("compiling the cone march", || {
            let module = ctx
                .device
                .create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some("cone_march"),
                    source: wgpu::ShaderSource::Wgsl(crate::shaders::source("cone_march").into()),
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

    pub fn upload(&self, ctx: &GpuContext, p: &Pyramid) -> Result<GpuScene> {
        let a = scene_arrays(p)?;
        let arrays: [(&str, &Vec<u32>); 5] = [
            ("brick index", &a.index),
            ("occupancy masks", &a.masks),
            ("payload masks", &a.kept),
            ("payload ranks", &a.ranks),
            ("payload", &a.payload),
        ];
        let mut bytes = 0;
        for (what, v) in &arrays {
            ctx.check_binding(&format!("the pyramid's {what}"), v.len() as u64 * 4)?;
            bytes += v.len() as u64 * 4;
        }
        let buffers = arrays.map(|(what, v)| ctx.storage_init(what, bytemuck::cast_slice(v)));
        Ok(GpuScene { buffers, bytes })
    }

    /// Renders `runs` times (timing the last with timestamp queries) and returns the image as
    /// linear premultiplied RGBA rows (row 0 at the top) and the GPU ms of the last run.
    pub fn render(
        &self,
        ctx: &GpuContext,
        scene: &GpuScene,
        p: &Pyramid,
        s: &Settings,
        runs: u32,
    ) -> Result<(Vec<[f32; 4]>, Vec<f64>)> {
        let (w, h) = (s.camera.width, s.camera.height);
        let max_dim = ctx.limits.max_texture_dimension_2d;
        if w > max_dim || h > max_dim {
            bail!("--size {w}x{h} exceeds the device's {max_dim}-pixel texture limit");
        }
        ctx.scoped("rendering", || {
            let (_uni, bg) = self.bind(ctx, scene, p, s);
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
            let mut prof = crate::gpu::Profiler::new(ctx, runs);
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

/// The range of levels the auto level selection uses over the grid as seen from the camera (or the
/// forced level).
pub fn levels_used(p: &Pyramid, s: &Settings) -> (u32, u32) {
    if let Some(k) = s.level {
        return (k, k);
    }
    let g = p.levels[0].grid();
    let eye = glam::DVec3::from([0, 1, 2].map(|a| (s.camera.eye[a] - g.origin[a]) / g.h));
    let hi = glam::DVec3::new(g.dims[0] as f64, g.dims[1] as f64, g.dims[2] as f64);
    let near = eye.clamp(glam::DVec3::ZERO, hi).distance(eye);
    let far = (0..8)
        .map(|c| {
            glam::DVec3::new(
                if c & 1 != 0 { hi.x } else { 0.0 },
                if c & 2 != 0 { hi.y } else { 0.0 },
                if c & 4 != 0 { hi.z } else { 0.0 },
            )
        })
        .map(|c| c.distance(eye))
        .fold(0.0, f64::max);
    let k = |t: f64| {
        let w = (t * s.camera.pixel_angle()).max(1e-6);
        ((w.log2() + s.lod_bias).floor()).clamp(0.0, (p.levels.len() - 1) as f64) as u32
    };
    (k(near), k(far))
}
