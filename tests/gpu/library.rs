//! hitex as a library on a caller's device: the limits checked up front, pyramids kept on the GPU
//! between build and render, the march recorded into the caller's target through the caller's
//! encoder.

use crate::common::sphere;
use crate::gpu;
use hitex::auto::AutoOr;
use hitex::error::Error;
use hitex::gpu::context::GpuContext;
use hitex::render::camera::Camera;
use hitex::render::cone_march::{RenderTimer, Renderer, TARGET_FORMATS};
use hitex::render::march_layout::Settings;
use hitex::render::scene::Instance;
use hitex::render::textures::{BuildOptions, Texture, Textures};
use std::path::Path;

fn bamboo() -> hitex::texture::mesh::Mesh {
    hitex::texture::mesh::Mesh::load_obj(Path::new("assets/bamboo.obj")).unwrap()
}

/// Two textures (the bamboo and a sphere), three instances.
fn scene() -> Textures {
    let mut turned = Instance::identity(0);
    turned.rotation = glam::DMat3::from_rotation_y(0.7);
    turned.translation = glam::DVec3::new(1.2, 0.0, -0.4);
    let mut ball = Instance::identity(1);
    ball.translation = glam::DVec3::new(-1.0, 0.5, 0.0);
    Textures::new(
        vec![
            Texture::from_mesh("bamboo", bamboo()),
            Texture::from_mesh("sphere", sphere([0.0; 3], 0.4, 24, 12)),
        ],
        vec![Instance::identity(0), turned, ball],
    )
    .unwrap()
}

#[test]
fn a_device_short_of_the_limits_is_one_typed_error() {
    let g = gpu();
    let adapter = g.ctx.adapter.as_ref().unwrap();
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        required_limits: wgpu::Limits::downlevel_defaults(),
        ..Default::default()
    }))
    .unwrap();
    match GpuContext::from_device(&device, &queue) {
        Err(Error::Unsupported { missing }) => {
            assert!(
                missing.iter().any(|m| m.starts_with(&format!(
                    "max_storage_buffers_per_shader_stage: 4 < {}",
                    hitex::gpu::context::STORAGE_BUFFERS_NEEDED
                ))),
                "{missing:?}"
            );
        }
        Err(e) => panic!("wrong error: {e}"),
        Ok(_) => panic!("a downlevel device was accepted"),
    }
    // The caller's full device is taken as it is.
    let ctx = GpuContext::from_device(&g.ctx.device, &g.ctx.queue).unwrap();
    assert_eq!(ctx.limits, g.ctx.limits);
    assert_eq!(ctx.timestamps, g.ctx.timestamps);
}

#[test]
fn pyramids_built_on_the_gpu_render_as_the_downloaded_ones() {
    let r = Renderer::new(&gpu().ctx).unwrap();
    let g = gpu();
    let mut s = scene();
    let (lo, hi) = s.world_box();
    let cam = Camera::default_for(lo, hi, false, 40.0, 96, 96);
    let opts = BuildOptions {
        resolution: AutoOr::Value(64),
        camera: Some(&cam),
        ..Default::default()
    };
    s.build(&g.ctx, &g.pipes, &opts).unwrap();
    assert!(s
        .textures
        .iter()
        .all(|t| t.gpu.is_some() && t.pyramid.is_none()));
    let resident = s.upload(&g.ctx, &r).unwrap();
    s.download(&g.ctx).unwrap();
    let uploaded = r.upload_instanced(&g.ctx, &s.instanced().unwrap()).unwrap();
    assert_eq!(resident.bytes, uploaded.bytes);
    for shadows in [false, true] {
        let mut st = Settings::new(cam);
        st.light.shadows = shadows;
        let a = r.render(&g.ctx, &resident, &st, 1).unwrap().0;
        let b = r.render(&g.ctx, &uploaded, &st, 1).unwrap().0;
        assert!(a.iter().any(|p| p[3] > 0.5));
        assert!(
            a == b,
            "shadows {shadows}: the GPU-resident scene renders differently"
        );
    }
}

#[test]
fn encode_draws_into_the_callers_target_formats() {
    let r = Renderer::new(&gpu().ctx).unwrap();
    let g = gpu();
    let mut s = Textures::single(Texture::from_mesh("bamboo", bamboo()));
    let opts = BuildOptions {
        resolution: AutoOr::Value(64),
        ..Default::default()
    };
    s.build(&g.ctx, &g.pipes, &opts).unwrap();
    let scene = s.upload(&g.ctx, &r).unwrap();
    let (lo, hi) = s.world_box();
    let (w, h) = (80, 64);
    let st = Settings::new(Camera::default_for(lo, hi, false, 40.0, w, h));
    let want = r.render(&g.ctx, &scene, &st, 1).unwrap().0;
    for format in TARGET_FORMATS {
        let tex = g.ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: None,
            size: wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let view = tex.create_view(&Default::default());
        let timer = RenderTimer::new(&g.ctx);
        let mut enc = g.ctx.device.create_command_encoder(&Default::default());
        r.encode(&g.ctx, &mut enc, &scene, &st, &view, format, timer.as_ref())
            .unwrap();
        g.ctx.queue.submit([enc.finish()]);
        let bpp = format.block_copy_size(None).unwrap();
        let bytes = g.ctx.read_texture(&tex, w, h, bpp).unwrap();
        let got: Vec<[f32; 4]> = match format {
            wgpu::TextureFormat::Rgba8UnormSrgb => bytes
                .chunks_exact(4)
                .map(|p| {
                    let c = |v: u8| hitex::render::image::srgb_to_linear(v as f32 / 255.0);
                    [c(p[0]), c(p[1]), c(p[2]), p[3] as f32 / 255.0]
                })
                .collect(),
            wgpu::TextureFormat::Rgba16Float => bytemuck::cast_slice::<u8, u16>(&bytes)
                .chunks_exact(4)
                .map(|p| [0, 1, 2, 3].map(|i| half_to_f32(p[i])))
                .collect(),
            _ => bytemuck::cast_slice::<u8, f32>(&bytes)
                .chunks_exact(4)
                .map(|p| [p[0], p[1], p[2], p[3]])
                .collect(),
        };
        // 8-bit sRGB steps are at most ~1/80 in linear terms near 1; f16 keeps 11 bits.
        let tol = match format {
            wgpu::TextureFormat::Rgba8UnormSrgb => 0.013,
            wgpu::TextureFormat::Rgba16Float => 1e-3,
            _ => 0.0,
        };
        let worst = got
            .iter()
            .zip(&want)
            .flat_map(|(a, b)| (0..4).map(move |i| (a[i] - b[i]).abs()))
            .fold(0.0f32, f32::max);
        assert!(worst <= tol, "{format:?}: differs by {worst} from render()");
        if let Some(t) = timer {
            let ms = t.read_ms(&g.ctx).unwrap();
            assert!(ms.is_finite() && ms >= 0.0, "{format:?}: timer {ms}");
        }
    }
}

/// IEEE half to f32 (the test reads an Rgba16Float target back).
fn half_to_f32(h: u16) -> f32 {
    let s = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let e = ((h >> 10) & 0x1f) as i32;
    let m = (h & 0x3ff) as f32;
    match e {
        0 => s * m * 2f32.powi(-24),
        31 => s * f32::INFINITY,
        _ => s * (1.0 + m / 1024.0) * 2f32.powi(e - 15),
    }
}
