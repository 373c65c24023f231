//! The cone-march renderer on the GPU (`shaders/cone_march.wgsl`): places pyramids (built on the
//! GPU, or uploaded from the CPU) into one scene, and records the march into a colour target the
//! caller owns, through the caller's encoder; or renders an image and reads it back. The target
//! receives linear premultiplied RGBA (alpha = coverage); an sRGB target format encodes it.
//! CPU mirror: `src/cpu/cone_march.rs`.

use crate::build::pool::{RankParams, RANKS_LAYOUT};
use crate::error::Result;
use crate::gpu::context::{Bind, GpuContext, Profiler, Stage};
use crate::gpu::paged::Paged;
use crate::render::march_layout::{
    params, records, scene_arrays, texture_table, top_grid, top_grid_over, InstanceGpu, Instanced,
    LevelShape, Settings, TextureInfo, TextureShape, TopGrid,
};
use crate::render::scene::Instance;
use crate::texture::grid::Grid;
use crate::texture::pyramid::GpuPyramid;
use crate::texture::pyramid::Pyramid;
use glam::DVec3;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use wgpu::util::DeviceExt;

/// The pyramids and the top grid resident on the GPU, with what each frame's instance records
/// are made from.
pub struct GpuScene {
    /// Brick index, occupancy masks, payload masks, ranks, top grid.
    buffers: [wgpu::Buffer; 5],
    /// The payload, in pages.
    payload: Paged,
    textures: Vec<TextureInfo>,
    /// Bytes resident on the GPU for the scene.
    pub bytes: u64,
    /// The top-level grid over the instances.
    pub top: TopGrid,
    grids: Vec<Grid>,
    levels: Vec<u32>,
    /// The placements.
    pub instances: Vec<Instance>,
}

impl GpuScene {
    /// Pages the scene's payload spans (one on a device whose binding holds it).
    pub fn payload_pages(&self) -> usize {
        self.payload.pages.len()
    }
}

/// The cone march's pipelines on one device: one render pipeline per target format (made on
/// first use), and the small compute pass that places GPU-built pyramids into a scene.
pub struct Renderer {
    /// The march over a one-page payload.
    one: Arc<March>,
    /// The march over more pages, compiled on first use: (pages, page shift) → march.
    paged: Mutex<HashMap<(u32, u32), Arc<March>>>,
    ranks: Stage,
}

/// The cone march compiled for one page count of the payload.
struct March {
    layout: wgpu::BindGroupLayout,
    pipeline: wgpu::RenderPipeline,
    module: wgpu::ShaderModule,
    pl: wgpu::PipelineLayout,
    /// Pipelines for the caller's target formats: (format, blended over the target) → pipeline.
    targets: Mutex<HashMap<(wgpu::TextureFormat, bool), wgpu::RenderPipeline>>,
}

impl March {
    fn new(ctx: &GpuContext, pages: u32, shift: u32) -> Self {
        let module = ctx
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("cone_march"),
                source: wgpu::ShaderSource::Wgsl(
                    crate::gpu::shaders::source_paged("cone_march", pages, shift).into(),
                ),
            });
        let layout = crate::gpu::context::paged_layout(
            ctx,
            "cone_march",
            MARCH_BINDS,
            MARCH_PAGED,
            pages,
            wgpu::ShaderStages::FRAGMENT,
        );
        let pl = ctx
            .device
            .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("cone_march"),
                bind_group_layouts: &[Some(&layout)],
                immediate_size: 0,
            });
        let pipeline = make_pipeline(ctx, &module, &pl, FORMAT, None);
        Self {
            layout,
            pipeline,
            module,
            pl,
            targets: Mutex::new(HashMap::new()),
        }
    }

    /// The pipeline for `format`, writing (or, `blended`, compositing over) the target.
    fn target(
        &self,
        ctx: &GpuContext,
        format: wgpu::TextureFormat,
        blended: bool,
    ) -> wgpu::RenderPipeline {
        if format == FORMAT && !blended {
            return self.pipeline.clone();
        }
        let blend = blended.then_some(wgpu::BlendState::PREMULTIPLIED_ALPHA_BLENDING);
        let mut t = self.targets.lock().unwrap_or_else(|p| p.into_inner());
        t.entry((format, blended))
            .or_insert_with(|| make_pipeline(ctx, &self.module, &self.pl, format, blend))
            .clone()
    }
}

/// The format `render` reads back (full precision; the image writers quantize).
pub const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Float;

/// Target formats `encode` draws into (any renderable colour format works; these are tested).
pub const TARGET_FORMATS: [wgpu::TextureFormat; 3] = [
    wgpu::TextureFormat::Rgba8UnormSrgb,
    wgpu::TextureFormat::Rgba16Float,
    wgpu::TextureFormat::Rgba32Float,
];

/// Bindings of `shaders/cone_march.wgsl` (fragment stage): the uniform block, then the scene's
/// brick index, occupancy masks, payload masks, ranks, payload, instance records, top grid.
pub const MARCH_BINDS: &[Bind] = &[
    Bind::Uniform,
    Bind::Read,
    Bind::Read,
    Bind::Read,
    Bind::Read,
    Bind::Read,
    Bind::Read,
    Bind::Read,
];

/// The paged arrays of the cone march (page 0's binding and access): the scene's payload.
pub const MARCH_PAGED: &[(u32, Bind)] = &[(5, Bind::Read)];

/// Timestamp queries around one render pass recorded into the caller's encoder: `encode` writes
/// and resolves them, `read_ms` (after the caller's submit) returns the pass's GPU time.
pub struct RenderTimer {
    set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
}

impl RenderTimer {
    /// None when the device has no timestamp queries.
    pub fn new(ctx: &GpuContext) -> Option<Self> {
        ctx.timestamps.then(|| Self {
            set: ctx.device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("cone march timer"),
                ty: wgpu::QueryType::Timestamp,
                count: 2,
            }),
            resolve: ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("cone march timer"),
                size: 16,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            }),
        })
    }

    /// The GPU milliseconds of the last pass `encode` timed; call after its submission.
    pub fn read_ms(&self, ctx: &GpuContext) -> Result<f64> {
        let raw: Vec<u64> = bytemuck::pod_collect_to_vec(&ctx.read_bytes(&self.resolve, 0, 16)?);
        let period = ctx.queue.get_timestamp_period() as f64;
        Ok(raw[1].saturating_sub(raw[0]) as f64 * period * 1e-6)
    }
}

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
    /// The march compiled for `scene`'s page count.
    fn march(&self, ctx: &GpuContext, scene: &GpuScene) -> Result<Arc<March>> {
        let pages = scene.payload.pages.len() as u32;
        if pages <= 1 {
            return Ok(self.one.clone());
        }
        let key = (pages, scene.payload.shift);
        crate::gpu::context::made_once(
            ctx,
            &self.paged,
            key,
            "compiling the paged cone march",
            || March::new(ctx, key.0, key.1),
        )
    }

    /// A pipeline drawing `scene` into a window's `format`: the premultiplied image over what
    /// the pass cleared to (an sRGB surface format encodes the linear colour).
    pub fn display_pipeline(
        &self,
        ctx: &GpuContext,
        format: wgpu::TextureFormat,
        scene: &GpuScene,
    ) -> Result<wgpu::RenderPipeline> {
        Ok(self.march(ctx, scene)?.target(ctx, format, true))
    }

    /// The per-frame buffers and bind group (the caller draws a fullscreen triangle).
    pub fn bind(
        &self,
        ctx: &GpuContext,
        scene: &GpuScene,
        s: &Settings,
    ) -> Result<(Vec<wgpu::Buffer>, wgpu::BindGroup)> {
        let march = self.march(ctx, scene)?;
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
        let bufs: [&wgpu::Buffer; 8] = [
            &uni,
            &scene.buffers[0],
            &scene.buffers[1],
            &scene.buffers[2],
            &scene.buffers[3],
            scene.payload.page(0),
            &inst,
            &scene.buffers[4],
        ];
        let pages = scene.payload.pages.len() as u32;
        let entries = crate::gpu::context::paged_entries(
            &bufs,
            MARCH_PAGED,
            pages,
            &[&scene.payload.bound(pages)],
        );
        let bg = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("cone_march"),
            layout: &march.layout,
            entries: &entries,
        });
        Ok((vec![uni, inst], bg))
    }

    /// Compiles the cone march (over a one-page payload; more pages on first use) and the
    /// ranks pass.
    pub fn new(ctx: &GpuContext) -> Result<Self> {
        ctx.scoped("compiling the cone march", || {
            let (name, binds, entries) = RANKS_LAYOUT;
            Ok(Self {
                one: Arc::new(March::new(ctx, 1, 31)),
                paged: Mutex::new(HashMap::new()),
                ranks: Stage::new(ctx, name, binds, entries),
            })
        })
    }

    /// One pyramid as it is (one instance, identity transform).
    pub fn upload(&self, ctx: &GpuContext, p: &Pyramid) -> Result<GpuScene> {
        self.upload_instanced(ctx, &Instanced::single(p))
    }

    /// Pyramids on the CPU placed into one scene (their arrays concatenated and uploaded).
    pub fn upload_instanced(&self, ctx: &GpuContext, s: &Instanced) -> Result<GpuScene> {
        let a = scene_arrays(s)?;
        let top = top_grid(s);
        let arrays: [(&str, &[u8]); 5] = [
            ("brick index", bytemuck::cast_slice(&a.index)),
            ("occupancy masks", bytemuck::cast_slice(&a.masks)),
            ("payload masks", bytemuck::cast_slice(&a.kept)),
            ("payload ranks", bytemuck::cast_slice(&a.ranks)),
            ("top grid", bytemuck::cast_slice(&top.cells)),
        ];
        let records = (s.instances.len() * std::mem::size_of::<InstanceGpu>()) as u64;
        ctx.check_binding("the scene's instances", records)?;
        let mut bytes = records;
        for (what, v) in &arrays {
            ctx.check_binding(&format!("the scene's {what}"), v.len() as u64)?;
            bytes += v.len() as u64;
        }
        ctx.check_paged("the scene's payload", a.payload.len() as u64 * 4)?;
        bytes += a.payload.len() as u64 * 4;
        let buffers = arrays.map(|(what, v)| ctx.storage_init(what, v));
        Ok(GpuScene {
            buffers,
            payload: Paged::init(ctx, "payload", &a.payload, ctx.page_shift()),
            textures: a.textures.clone(),
            bytes,
            top,
            grids: s.grids(),
            levels: s.pyramids.iter().map(|p| p.levels.len() as u32).collect(),
            instances: s.instances.clone(),
        })
    }

    /// Pyramids built on the GPU placed into one scene without leaving the GPU: their levels are
    /// copied into the scene's concatenated arrays and the per-word ranks computed there
    /// (byte-identical to `upload_instanced` of the same pyramids downloaded).
    pub fn upload_built(
        &self,
        ctx: &GpuContext,
        pyramids: &[&GpuPyramid],
        instances: Vec<Instance>,
    ) -> Result<GpuScene> {
        let shapes: Vec<TextureShape> = pyramids.iter().map(|p| shape_of(p)).collect();
        let textures = texture_table(&shapes)?;
        let grids: Vec<Grid> = shapes.iter().map(|t| t.levels[0].grid).collect();
        let top = top_grid_over(&grids, &instances);
        let levels = || pyramids.iter().flat_map(|p| p.levels.iter());
        let index_bytes: u64 = levels().map(|l| l.index_bytes()).sum();
        let mask_bytes: u64 = levels().map(|l| l.mask_bytes()).sum();
        let payload_bytes: u64 = levels().map(|l| l.payload_bytes()).sum();
        let records = (instances.len() * std::mem::size_of::<InstanceGpu>()) as u64;
        let top_bytes = top.cells.len() as u64 * 4;
        let sizes = [
            ("brick index", index_bytes),
            ("occupancy masks", mask_bytes),
            ("payload masks", mask_bytes),
            ("payload ranks", mask_bytes),
            ("payload", payload_bytes),
            ("instances", records),
            ("top grid", top_bytes),
        ];
        for (what, b) in sizes {
            if what == "payload" {
                ctx.check_paged("the scene's payload", b)?;
            } else {
                ctx.check_binding(&format!("the scene's {what}"), b)?;
            }
        }
        ctx.scoped("placing the pyramids", || {
            let [index, masks, kept, ranks] =
                [0, 1, 2, 3].map(|i| ctx.storage(sizes[i].0, sizes[i].1));
            let payload = Paged::new(ctx, "payload", payload_bytes / 4, ctx.page_shift());
            let top_buf = ctx.storage_init("top grid", bytemuck::cast_slice(&top.cells));
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            let mut prof = Profiler::new(ctx, 0);
            let (mut at_index, mut at_masks, mut at_payload) = (0u64, 0u64, 0u64);
            let mut uniforms = Vec::new();
            for p in pyramids {
                let mut voxel_base = 0u32;
                for l in &p.levels {
                    let copy = |enc: &mut wgpu::CommandEncoder, src, dst, at, n| {
                        if n > 0 {
                            enc.copy_buffer_to_buffer(src, 0, dst, at, n);
                        }
                    };
                    copy(&mut enc, &l.index, &index, at_index, l.index_bytes());
                    copy(&mut enc, &l.masks, &masks, at_masks, l.mask_bytes());
                    copy(&mut enc, &l.masks, &kept, at_masks, l.mask_bytes());
                    payload.copy_from(
                        &mut enc,
                        &l.payload,
                        0,
                        at_payload / 4,
                        l.payload_bytes() / 4,
                    );
                    let rp = RankParams {
                        slots: l.bricks,
                        voxel_base,
                        out_base: (at_masks / 4) as u32,
                        _pad: 0,
                    };
                    let u = ctx.uniform("rank params", &rp);
                    let bg = self.ranks.bind(ctx, &[&u, &l.masks, &l.offsets, &ranks]);
                    self.ranks
                        .dispatch(&mut enc, &mut prof, "mask_ranks", &bg, l.bricks as u64);
                    uniforms.push(u);
                    at_index += l.index_bytes();
                    at_masks += l.mask_bytes();
                    at_payload += l.payload_bytes();
                    voxel_base += l.voxels;
                }
            }
            ctx.queue.submit([enc.finish()]);
            ctx.wait()?;
            Ok(GpuScene {
                buffers: [index, masks, kept, ranks, top_buf],
                payload,
                textures,
                bytes: sizes.iter().map(|(_, b)| b).sum(),
                top,
                grids,
                levels: pyramids.iter().map(|p| p.levels.len() as u32).collect(),
                instances,
            })
        })
    }

    /// Records the cone march of `scene` into `target` (a view of a `format` texture with
    /// RENDER_ATTACHMENT usage, the camera's size) through the caller's `encoder`: the pass
    /// clears the target to transparent black and writes linear premultiplied RGBA. With a
    /// `timer`, the pass is timed and resolved in the same encoder. Nothing is submitted.
    #[allow(clippy::too_many_arguments)]
    pub fn encode(
        &self,
        ctx: &GpuContext,
        encoder: &mut wgpu::CommandEncoder,
        scene: &GpuScene,
        s: &Settings,
        target: &wgpu::TextureView,
        format: wgpu::TextureFormat,
        timer: Option<&RenderTimer>,
    ) -> Result<()> {
        let pipeline = self.march(ctx, scene)?.target(ctx, format, false);
        let (_bufs, bg) = self.bind(ctx, scene, s)?;
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("cone_march"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: target,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: timer.map(|t| wgpu::RenderPassTimestampWrites {
                    query_set: &t.set,
                    beginning_of_pass_write_index: Some(0),
                    end_of_pass_write_index: Some(1),
                }),
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &bg, &[]);
            pass.draw(0..3, 0..1);
        }
        if let Some(t) = timer {
            encoder.resolve_query_set(&t.set, 0..2, &t.resolve, 0);
        }
        Ok(())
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
            });
        }
        ctx.scoped("rendering", || {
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
            let timer = RenderTimer::new(ctx);
            let mut times = Vec::new();
            for _ in 0..runs {
                let mut enc = ctx.device.create_command_encoder(&Default::default());
                self.encode(ctx, &mut enc, scene, s, &view, FORMAT, timer.as_ref())?;
                ctx.queue.submit([enc.finish()]);
                ctx.wait()?;
                if let Some(t) = &timer {
                    times.push(t.read_ms(ctx)?);
                }
            }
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

/// The sizes of a pyramid built on the GPU.
pub fn shape_of(p: &GpuPyramid) -> TextureShape {
    TextureShape {
        levels: p
            .levels
            .iter()
            .map(|l| LevelShape {
                grid: l.grid,
                bricks: l.bricks,
                payload_words: l.voxels as u64 * l.stride as u64,
            })
            .collect(),
        stride: p.levels[0].stride,
        albedo: p.albedo,
    }
}
