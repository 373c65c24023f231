//! hitex inside an engine: the engine makes its own wgpu device, hitex builds a pyramid on it
//! and records the cone march into the engine's offscreen texture through the engine's command
//! encoder. Here the "engine" then reads the texture back and writes a PNG.
//!
//! ```text
//! cargo run --release --example render_to_texture -- assets/bamboo.obj out.png
//! ```

use hitex::build::pipelines::Pipelines;
use hitex::gpu::context::GpuContext;
use hitex::render::camera::Camera;
use hitex::render::cone_march::{RenderTimer, Renderer};
use hitex::render::march_layout::Settings;
use hitex::render::textures::{BuildOptions, Textures};
use std::path::PathBuf;

const SIZE: u32 = 256;
const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let mesh = PathBuf::from(args.next().unwrap_or_else(|| "assets/bamboo.obj".into()));
    let out = PathBuf::from(
        args.next()
            .unwrap_or_else(|| "render_to_texture.png".into()),
    );

    // The engine's device: its own adapter choice and features. hitex needs at least
    // `required_limits()`; the adapter's own limits let it hold the largest grids.
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle());
    let adapter = pollster::block_on(instance.request_adapter(&Default::default()))?;
    let features = adapter.features() & wgpu::Features::TIMESTAMP_QUERY;
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("engine"),
        required_features: features,
        required_limits: adapter.limits(),
        ..Default::default()
    }))?;

    // hitex over the engine's device: the limits are checked here, once.
    let ctx = GpuContext::from_device(&device, &queue)?;
    let pipes = Pipelines::new(&ctx)?;
    let renderer = Renderer::new(&ctx)?;
    let mut scene = Textures::load(&mesh)?;
    let (lo, hi) = scene.world_box();
    let camera = Camera::default_for(lo, hi, false, 40.0, SIZE, SIZE);
    let opts = BuildOptions {
        camera: Some(&camera),
        ..Default::default()
    };
    scene.build(&ctx, &pipes, &opts)?;
    let gpu_scene = scene.upload(&ctx, &renderer)?;

    // The engine's offscreen target and encoder.
    let target = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("offscreen"),
        size: wgpu::Extent3d {
            width: SIZE,
            height: SIZE,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: FORMAT,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    });
    let view = target.create_view(&Default::default());
    let timer = RenderTimer::new(&ctx);
    let mut encoder = device.create_command_encoder(&Default::default());
    renderer.encode(
        &ctx,
        &mut encoder,
        &gpu_scene,
        &Settings::new(camera),
        &view,
        FORMAT,
        timer.as_ref(),
    )?;
    queue.submit([encoder.finish()]);

    // The engine would composite the (premultiplied) texture or present it; here it is read
    // back and saved as it is.
    let bytes = ctx.read_texture(&target, SIZE, SIZE, 4)?;
    let png = image::RgbaImage::from_raw(SIZE, SIZE, bytes).ok_or("short read-back")?;
    png.save(&out)?;
    let covered = png.pixels().filter(|p| p[3] > 127).count();
    let ms = match &timer {
        Some(t) => format!("{:.1} GPU ms", t.read_ms(&ctx)?),
        None => "no timestamps".into(),
    };
    println!(
        "rendered {} into the engine's {SIZE}x{SIZE} {FORMAT:?} texture ({ms}); {covered} pixels covered; wrote {}",
        mesh.display(),
        out.display()
    );
    Ok(())
}
