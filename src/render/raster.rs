//! The mesh raster baseline (`--method raster`, `shaders/raster.wgsl`): what a user would
//! otherwise pick. The triangles rasterized by wgpu on the same device with the same camera and
//! shading as the other renderers. S samples per pixel: S = 1 plain, S = 4·n² as 4× MSAA on an
//! n×n supersampled target, box-filtered down (16 = 4× MSAA × 2×2, 64 = 4× MSAA × 4×4). Shadows:
//! a 2048² shadow map from the sun (orthographic over the scene's bounding sphere, 2×2 filtered
//! compare, slope-scaled depth bias and a normal offset of about one shadow-map texel), so it
//! misses contact shadows finer than a texel and self-shadows thin grazing parts by up to one.
//!
//! Vertices are expanded per triangle (flat face normal and albedo) and made relative to the eye
//! in f64, so a scene far from the origin keeps its precision.

use crate::error::Result;
use crate::gpu::context::GpuContext;
use crate::render::camera::Camera;
use crate::render::scene::Instance;
use crate::texture::mesh::Mesh;
use glam::{DMat4, DVec3};
use wgpu::util::DeviceExt;

const COLOR: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;
const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Texels per side of each cascade's shadow map (2048 left the grove's inside view at FLIP 0.060
/// against the reference, 4096 at 0.044 with the old normal offset; see README "Shadows").
const SHADOW_SIZE: u32 = 4096;
pub use crate::gpu::shaders::CASCADES;
/// How the cascade splits mix logarithmic (1) and uniform (0) spacing of the view depth range.
const SPLIT_LAMBDA: f64 = 0.8;

/// Uniform block of `raster.wgsl` (`RasterParams`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct RasterParams {
    /// World (eye-relative) to clip.
    pub view_proj: [[f32; 4]; 4],
    /// Per cascade: world (eye-relative) to its shadow map.
    pub light_proj: [[[f32; 4]; 4]; CASCADES],
    /// View depth where each cascade ends.
    pub splits: [f32; 4],
    /// Normal offset per cascade (a fifth of its texels, world units).
    pub offsets: [f32; 4],
    /// xyz: view direction; w: the cascade the shadow pass draws.
    pub fwd: [f32; 4],
    /// xyz: toward the sun; w: irradiance / π.
    pub sun: [f32; 4],
    /// x: ambient; y: 1 with shadows; z: depth bias.
    pub shade: [f32; 4],
}

/// Shading inputs, as the other renderers take them.
#[derive(Clone, Copy, Debug)]
pub struct Shading {
    /// Unit vector toward the sun.
    pub light: crate::render::light::Light,
    /// Samples per pixel: 1 or 4·n².
    pub samples: u32,
}

/// The supersampling factor per axis for `samples` per pixel (MSAA 4 below it), or an error.
pub fn supersampling(samples: u32) -> Result<(u32, u32)> {
    if samples == 1 {
        return Ok((1, 1));
    }
    let n = ((samples / 4) as f64).sqrt().round() as u32;
    if n == 0 || 4 * n * n != samples || n > 8 {
        return Err(crate::error::Error::Samples(samples));
    }
    Ok((4, n))
}

/// The mesh rasterizer (the baseline a user would otherwise pick): compiled pipelines on one device.
pub struct Raster {
    layout: wgpu::BindGroupLayout,
    shadow_layout: wgpu::BindGroupLayout,
    shadow_pipeline: wgpu::RenderPipeline,
    /// The main pass without MSAA (1 sample) and with 4× MSAA: the only two counts used.
    plain: wgpu::RenderPipeline,
    msaa4: wgpu::RenderPipeline,
}

/// Meshes on the device, expanded per triangle around their centres, each with its instances'
/// transforms relative to one eye.
pub struct GpuMesh {
    /// Per mesh: vertices, vertex count, instance buffer, instance count.
    draws: Vec<(wgpu::Buffer, u32, wgpu::Buffer, u32)>,
    /// The scene's world box (for the depth range and the shadow map).
    bbox: (DVec3, DVec3),
    /// Triangles drawn over all instances.
    pub triangles: u64,
}

impl GpuMesh {
    /// Every mesh with its instances (the shadow pass and the main pass draw the same).
    fn draw(&self, pass: &mut wgpu::RenderPass<'_>) {
        for (v, n, i, k) in &self.draws {
            pass.set_vertex_buffer(0, v.slice(..));
            pass.set_vertex_buffer(1, i.slice(..));
            pass.draw(0..*n, 0..*k);
        }
    }
}

fn vertex_layouts() -> [Option<wgpu::VertexBufferLayout<'static>>; 2] {
    const ATTRS: [wgpu::VertexAttribute; 3] =
        wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x3];
    const INST: [wgpu::VertexAttribute; 5] = wgpu::vertex_attr_array![3 => Float32x3, 4 => Float32x3, 5 => Float32x3, 6 => Float32x3, 7 => Float32x3];
    [
        Some(wgpu::VertexBufferLayout {
            array_stride: 36,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &ATTRS,
        }),
        Some(wgpu::VertexBufferLayout {
            array_stride: 60,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &INST,
        }),
    ]
}

fn main_pipeline(
    ctx: &GpuContext,
    module: &wgpu::ShaderModule,
    pl: &wgpu::PipelineLayout,
    msaa: u32,
) -> wgpu::RenderPipeline {
    ctx.device
        .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("raster"),
            layout: Some(pl),
            vertex: wgpu::VertexState {
                module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &vertex_layouts(),
            },
            fragment: Some(wgpu::FragmentState {
                module,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: COLOR,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            primitive: Default::default(),
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: wgpu::MultisampleState {
                count: msaa,
                ..Default::default()
            },
            multiview_mask: None,
            cache: None,
        })
}

impl Raster {
    /// Compiles the raster's pipelines.
    pub fn new(ctx: &GpuContext) -> Result<Self> {
        ctx.scoped("compiling the raster", || {
            let module = ctx
                .device
                .create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some("raster"),
                    source: wgpu::ShaderSource::Wgsl(crate::gpu::shaders::source("raster").into()),
                });
            let uniform = wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            };
            let layout = ctx
                .device
                .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                    label: Some("raster"),
                    entries: &[
                        uniform,
                        wgpu::BindGroupLayoutEntry {
                            binding: 1,
                            visibility: wgpu::ShaderStages::FRAGMENT,
                            ty: wgpu::BindingType::Texture {
                                sample_type: wgpu::TextureSampleType::Depth,
                                view_dimension: wgpu::TextureViewDimension::D2Array,
                                multisampled: false,
                            },
                            count: None,
                        },
                        wgpu::BindGroupLayoutEntry {
                            binding: 2,
                            visibility: wgpu::ShaderStages::FRAGMENT,
                            ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Comparison),
                            count: None,
                        },
                    ],
                });
            let shadow_layout =
                ctx.device
                    .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                        label: Some("raster shadow"),
                        entries: &[uniform],
                    });
            let pl = ctx
                .device
                .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                    label: Some("raster"),
                    bind_group_layouts: &[Some(&layout)],
                    immediate_size: 0,
                });
            let spl = ctx
                .device
                .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                    label: Some("raster shadow"),
                    bind_group_layouts: &[Some(&shadow_layout)],
                    immediate_size: 0,
                });
            let shadow_pipeline =
                ctx.device
                    .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                        label: Some("raster shadow"),
                        layout: Some(&spl),
                        vertex: wgpu::VertexState {
                            module: &module,
                            entry_point: Some("vs_shadow"),
                            compilation_options: Default::default(),
                            buffers: &vertex_layouts(),
                        },
                        fragment: None,
                        primitive: Default::default(),
                        depth_stencil: Some(wgpu::DepthStencilState {
                            format: DEPTH,
                            depth_write_enabled: Some(true),
                            depth_compare: Some(wgpu::CompareFunction::Less),
                            stencil: Default::default(),
                            bias: wgpu::DepthBiasState {
                                constant: 2,
                                slope_scale: 2.0,
                                clamp: 0.0,
                            },
                        }),
                        multisample: Default::default(),
                        multiview_mask: None,
                        cache: None,
                    });
            Ok(Self {
                layout,
                shadow_layout,
                shadow_pipeline,
                plain: main_pipeline(ctx, &module, &pl, 1),
                msaa4: main_pipeline(ctx, &module, &pl, 4),
            })
        })
    }

    /// Uploads `mesh` as it is, relative to `eye`.
    pub fn upload(&self, ctx: &GpuContext, mesh: &Mesh, eye: DVec3) -> Result<GpuMesh> {
        self.upload_instanced(ctx, &[mesh], &[Instance::identity(0)], eye)
    }

    /// Uploads each mesh once and the instances of it (`Instance::texture` indexes `meshes`).
    pub fn upload_instanced(
        &self,
        ctx: &GpuContext,
        meshes: &[&Mesh],
        instances: &[Instance],
        eye: DVec3,
    ) -> Result<GpuMesh> {
        let max = ctx.device.limits().max_buffer_size;
        let mut draws = Vec::new();
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        let mut triangles = 0u64;
        for (mi, mesh) in meshes.iter().enumerate() {
            let placed: Vec<&Instance> = instances
                .iter()
                .filter(|i| i.texture as usize == mi)
                .collect();
            let Some((mlo, mhi)) = mesh.bbox() else {
                continue;
            };
            if placed.is_empty() {
                continue;
            }
            let centre = (DVec3::from(mlo) + DVec3::from(mhi)) * 0.5;
            let mut data: Vec<f32> = Vec::with_capacity(mesh.triangles.len() * 27);
            for (t, tri) in mesh.triangles.iter().enumerate() {
                let p = tri.map(|i| DVec3::from(mesh.positions[i as usize]));
                let n = (p[1] - p[0]).cross(p[2] - p[0]);
                if n.length_squared() == 0.0 || !n.is_finite() {
                    continue;
                }
                let n = n.normalize().as_vec3();
                let a = mesh.face_albedo[t];
                for v in p {
                    let r = (v - centre).as_vec3();
                    data.extend_from_slice(&[r.x, r.y, r.z, n.x, n.y, n.z, a[0], a[1], a[2]]);
                }
            }
            let bytes = data.len() as u64 * 4;
            if bytes > max {
                crate::bail_input!(
                    "{}: {} triangles need {} MiB of vertices, over the device's {} MiB buffer limit",
                    mesh.name,
                    mesh.triangles.len(),
                    bytes >> 20,
                    max >> 20
                );
            }
            if data.is_empty() {
                continue;
            }
            let mut inst: Vec<f32> = Vec::with_capacity(placed.len() * 15);
            for i in &placed {
                let m = i.rotation * i.scale;
                // The mesh's centre is where its local vertices start from.
                let t = i.to_world(centre) - eye;
                for v in [m.x_axis, m.y_axis, m.z_axis, t] {
                    inst.extend_from_slice(&[v.x as f32, v.y as f32, v.z as f32]);
                }
                inst.extend_from_slice(&i.tint);
                let (a, b) = i.world_box(DVec3::from(mlo), DVec3::from(mhi));
                lo = lo.min(a);
                hi = hi.max(b);
            }
            triangles += (data.len() / 27) as u64 * placed.len() as u64;
            let buf = |label, contents: &[u8]| {
                ctx.device
                    .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: Some(label),
                        contents,
                        usage: wgpu::BufferUsages::VERTEX,
                    })
            };
            draws.push((
                buf("raster vertices", bytemuck::cast_slice(&data)),
                (data.len() / 9) as u32,
                buf("raster instances", bytemuck::cast_slice(&inst)),
                placed.len() as u32,
            ));
        }
        if draws.is_empty() {
            lo = DVec3::ZERO;
            hi = DVec3::ZERO;
        }
        Ok(GpuMesh {
            draws,
            bbox: (lo, hi),
            triangles,
        })
    }

    /// Renders `runs` times (timing each with timestamp queries: shadow pass + main pass) and
    /// returns linear premultiplied RGBA (row 0 at the top) and the GPU ms per run.
    pub fn render(
        &self,
        ctx: &GpuContext,
        gm: &GpuMesh,
        cam: &Camera,
        sh: &Shading,
        runs: u32,
    ) -> Result<(Vec<[f32; 4]>, Vec<f64>)> {
        let (msaa, ss) = supersampling(sh.samples)?;
        let (w, h) = (cam.width, cam.height);
        let (bw, bh) = (w * ss, h * ss);
        let max_dim = ctx.limits.max_texture_dimension_2d;
        if bw > max_dim || bh > max_dim {
            return Err(crate::error::Error::ImageSize {
                width: w,
                height: h,
                max: max_dim / ss,
            });
        }
        let params = params(gm.bbox, cam, sh);
        ctx.scoped("rasterizing", || {
            let uni = ctx.uniform("raster params", &params);
            let tex = |label, w, h, samples, format, usage| {
                ctx.device.create_texture(&wgpu::TextureDescriptor {
                    label: Some(label),
                    size: wgpu::Extent3d {
                        width: w,
                        height: h,
                        depth_or_array_layers: 1,
                    },
                    mip_level_count: 1,
                    sample_count: samples,
                    dimension: wgpu::TextureDimension::D2,
                    format,
                    usage,
                    view_formats: &[],
                })
            };
            use wgpu::TextureUsages as U;
            let shadow = ctx.device.create_texture(&wgpu::TextureDescriptor {
                label: Some("shadow cascades"),
                size: wgpu::Extent3d {
                    width: SHADOW_SIZE,
                    height: SHADOW_SIZE,
                    depth_or_array_layers: CASCADES as u32,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: DEPTH,
                usage: U::RENDER_ATTACHMENT | U::TEXTURE_BINDING,
                view_formats: &[],
            });
            let shadow_view = shadow.create_view(&wgpu::TextureViewDescriptor {
                dimension: Some(wgpu::TextureViewDimension::D2Array),
                ..Default::default()
            });
            // Each cascade's pass: its layer, and the uniform block naming it.
            let cascades: Vec<(wgpu::TextureView, wgpu::BindGroup)> = (0..CASCADES)
                .map(|k| {
                    let view = shadow.create_view(&wgpu::TextureViewDescriptor {
                        dimension: Some(wgpu::TextureViewDimension::D2),
                        base_array_layer: k as u32,
                        array_layer_count: Some(1),
                        ..Default::default()
                    });
                    let mut p = params;
                    p.fwd[3] = k as f32;
                    let u = ctx.uniform("raster cascade params", &p);
                    let bg = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                        label: Some("raster shadow"),
                        layout: &self.shadow_layout,
                        entries: &[wgpu::BindGroupEntry {
                            binding: 0,
                            resource: u.as_entire_binding(),
                        }],
                    });
                    (view, bg)
                })
                .collect();
            let sampler = ctx.device.create_sampler(&wgpu::SamplerDescriptor {
                label: Some("shadow compare"),
                mag_filter: wgpu::FilterMode::Linear,
                min_filter: wgpu::FilterMode::Linear,
                compare: Some(wgpu::CompareFunction::LessEqual),
                ..Default::default()
            });
            let resolved = tex(
                "raster image",
                bw,
                bh,
                1,
                COLOR,
                U::RENDER_ATTACHMENT | U::COPY_SRC,
            );
            let resolved_view = resolved.create_view(&Default::default());
            let msaa_tex =
                (msaa > 1).then(|| tex("raster msaa", bw, bh, msaa, COLOR, U::RENDER_ATTACHMENT));
            let msaa_view = msaa_tex
                .as_ref()
                .map(|t| t.create_view(&Default::default()));
            let depth = tex("raster depth", bw, bh, msaa, DEPTH, U::RENDER_ATTACHMENT);
            let depth_view = depth.create_view(&Default::default());
            let bg = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("raster"),
                layout: &self.layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: uni.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: wgpu::BindingResource::TextureView(&shadow_view),
                    },
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: wgpu::BindingResource::Sampler(&sampler),
                    },
                ],
            });
            let pipeline = if msaa > 1 { &self.msaa4 } else { &self.plain };
            let mut prof = crate::gpu::context::Profiler::new(ctx, (CASCADES as u32 + 1) * runs);
            for run in 0..runs {
                let mut enc = ctx.device.create_command_encoder(&Default::default());
                for (layer, sbg) in cascades.iter().filter(|_| sh.light.shadows) {
                    let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                        label: Some("shadow map"),
                        color_attachments: &[],
                        depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                            view: layer,
                            depth_ops: Some(wgpu::Operations {
                                load: wgpu::LoadOp::Clear(1.0),
                                store: wgpu::StoreOp::Store,
                            }),
                            stencil_ops: None,
                        }),
                        timestamp_writes: prof.render_pass(&format!("run {run}")),
                        occlusion_query_set: None,
                        multiview_mask: None,
                    });
                    pass.set_pipeline(&self.shadow_pipeline);
                    pass.set_bind_group(0, sbg, &[]);
                    gm.draw(&mut pass);
                }
                {
                    let (view, resolve) = match &msaa_view {
                        Some(v) => (v, Some(&resolved_view)),
                        None => (&resolved_view, None),
                    };
                    let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                        label: Some("raster"),
                        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                            view,
                            depth_slice: None,
                            resolve_target: resolve,
                            ops: wgpu::Operations {
                                load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                                store: wgpu::StoreOp::Store,
                            },
                        })],
                        depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                            view: &depth_view,
                            depth_ops: Some(wgpu::Operations {
                                load: wgpu::LoadOp::Clear(1.0),
                                store: wgpu::StoreOp::Discard,
                            }),
                            stencil_ops: None,
                        }),
                        timestamp_writes: prof.render_pass(&format!("run {run}")),
                        occlusion_query_set: None,
                        multiview_mask: None,
                    });
                    pass.set_pipeline(pipeline);
                    pass.set_bind_group(0, &bg, &[]);
                    gm.draw(&mut pass);
                }
                ctx.queue.submit([enc.finish()]);
                ctx.wait()?;
            }
            let times = prof.finish(ctx)?.into_iter().map(|(_, ms)| ms).collect();
            let bytes = ctx.read_texture(&resolved, bw, bh, 8)?;
            let half: Vec<u16> = bytemuck::pod_collect_to_vec(&bytes);
            let texel = |x: u32, y: u32| {
                let i = 4 * (y * bw + x) as usize;
                [0, 1, 2, 3].map(|c| half_to_f32(half[i + c]))
            };
            let k = (ss * ss) as f32;
            let mut img = Vec::with_capacity((w * h) as usize);
            for y in 0..h {
                for x in 0..w {
                    let mut acc = [0f32; 4];
                    for sy in 0..ss {
                        for sx in 0..ss {
                            let t = texel(x * ss + sx, y * ss + sy);
                            for c in 0..4 {
                                acc[c] += t[c];
                            }
                        }
                    }
                    img.push(acc.map(|v| v / k));
                }
            }
            Ok((img, times))
        })
    }
}

/// IEEE half to f32 (the resolved target is Rgba16Float: MSAA resolve is guaranteed for it).
fn half_to_f32(h: u16) -> f32 {
    let s = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let e = ((h >> 10) & 0x1f) as i32;
    let m = (h & 0x3ff) as f32;
    s * match e {
        0 => m * 2f32.powi(-24),
        31 => {
            if m == 0.0 {
                f32::INFINITY
            } else {
                f32::NAN
            }
        }
        _ => (1.0 + m / 1024.0) * 2f32.powi(e - 15),
    }
}

/// The uniform block: eye-relative view-projection (depth range from the scene's bounding sphere)
/// and the sun's cascades. The view's depth range over the scene is cut into `CASCADES` slices
/// (logarithmic and uniform spacing mixed by `SPLIT_LAMBDA`); each slice's shadow map is the
/// sun's orthographic view of the slice's frustum corners, clipped to the scene's sphere, with
/// depth over the whole sphere so every caster is in it.
pub fn params(bbox: (DVec3, DVec3), cam: &Camera, sh: &Shading) -> RasterParams {
    let (lo, hi) = bbox;
    let c = (lo + hi) * 0.5 - cam.eye;
    let r = ((hi - lo).length() * 0.5).max(1e-30);
    let f = cam.frame();
    let dist = c.dot(f.fwd);
    let far = (dist + r) * 1.01;
    let near = (dist - r).max(far * 1e-5);
    let aspect = cam.width as f64 / cam.height as f64;
    let view = DMat4::look_to_rh(DVec3::ZERO, f.fwd, f.up);
    let proj = DMat4::perspective_rh(cam.fov_y.to_radians(), aspect, near, far);
    // The sun looks along −l at the sphere, from r beyond it.
    let l = sh.light.sun.normalize();
    let up = if l.y.abs() > 0.9 { DVec3::X } else { DVec3::Y };
    let lview = DMat4::look_to_rh(c + l * (2.0 * r), -l, up);
    let split = |i: usize| {
        let t = i as f64 / CASCADES as f64;
        SPLIT_LAMBDA * near * (far / near).powf(t)
            + (1.0 - SPLIT_LAMBDA) * (near + (far - near) * t)
    };
    let centre = lview.transform_point3(c);
    let tan_h = (cam.fov_y.to_radians() * 0.5).tan();
    let mut light_proj = [[[0.0f32; 4]; 4]; CASCADES];
    let (mut splits, mut offsets) = ([0.0f32; 4], [0.0f32; 4]);
    for k in 0..CASCADES {
        let (d0, d1) = (split(k), split(k + 1));
        let (mut a, mut b) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for (d, sx, sy) in [d0, d1].into_iter().flat_map(|d| {
            [
                (d, -1.0, -1.0),
                (d, 1.0, -1.0),
                (d, -1.0, 1.0),
                (d, 1.0, 1.0),
            ]
        }) {
            let p = f.fwd * d + f.right * (sx * d * tan_h * aspect) + f.up * (sy * d * tan_h);
            let q = lview.transform_point3(p);
            a = a.min(q);
            b = b.max(q);
        }
        // Clipped to the scene's sphere, as seen from the sun.
        let (x0, x1) = (a.x.max(centre.x - r), b.x.min(centre.x + r));
        let (y0, y1) = (a.y.max(centre.y - r), b.y.min(centre.y + r));
        let (x0, x1, y0, y1) = if x0 < x1 && y0 < y1 {
            (x0, x1, y0, y1)
        } else {
            (centre.x - r, centre.x + r, centre.y - r, centre.y + r)
        };
        let lproj = DMat4::orthographic_rh(x0, x1, y0, y1, 0.0, 4.0 * r);
        light_proj[k] = (lproj * lview).as_mat4().to_cols_array_2d();
        splits[k] = d1 as f32;
        // A fifth of a texel: the depth-bias state handles acne; a larger offset moves thin
        // leaves' lookups off the leaf.
        offsets[k] = (0.2 * (x1 - x0).max(y1 - y0) / SHADOW_SIZE as f64) as f32;
    }
    let m = |m: DMat4| m.as_mat4().to_cols_array_2d();
    RasterParams {
        view_proj: m(proj * view),
        light_proj,
        splits,
        offsets,
        fwd: [f.fwd.x as f32, f.fwd.y as f32, f.fwd.z as f32, 0.0],
        sun: [
            l.x as f32,
            l.y as f32,
            l.z as f32,
            (sh.light.irradiance / std::f64::consts::PI) as f32,
        ],
        shade: [
            sh.light.ambient as f32,
            if sh.light.shadows { 1.0 } else { 0.0 },
            1.0e-4,
            0.0,
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_counts() {
        assert_eq!(supersampling(1).unwrap(), (1, 1));
        assert_eq!(supersampling(4).unwrap(), (4, 1));
        assert_eq!(supersampling(16).unwrap(), (4, 2));
        assert_eq!(supersampling(64).unwrap(), (4, 4));
        for bad in [0, 2, 8, 12, 1024] {
            assert!(supersampling(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn halves() {
        assert_eq!(half_to_f32(0x3c00), 1.0);
        assert_eq!(half_to_f32(0x3800), 0.5);
        assert_eq!(half_to_f32(0), 0.0);
        assert_eq!(half_to_f32(0xc000), -2.0);
    }
}
