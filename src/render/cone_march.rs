//! The cone-march renderer on the GPU (`shaders/cone_march.wgsl`): uploads a pyramid, renders an
//! image into an Rgba32Float target (linear, premultiplied; alpha = coverage) and reads it back.
//! CPU mirror: `src/cpu/cone_march.rs`.

use crate::gpu::context::GpuContext;
use crate::render::march_layout::{
    params, records, scene_arrays, top_grid, InstanceGpu, Instanced, Settings, TextureInfo, TopGrid,
};
use crate::render::scene::Instance;
use crate::texture::grid::Grid;
use crate::texture::pyramid::Pyramid;
use anyhow::Result;
use glam::DVec3;
use wgpu::util::DeviceExt;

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
            return Err(crate::error::Error::ImageSize {
                width: w,
                height: h,
                max: max_dim,
            }
            .into());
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
