//! A scene made in code: one bamboo mesh (generated, not read from a file) built once as a 3D
//! texture and placed twelve times in a ring, each instance turned, scaled and tinted; rendered
//! with the cone march and saved as a PNG.
//!
//! ```text
//! cargo run --release --example instances_from_code -- ring.png
//! ```

use glam::{DMat3, DVec3};
use hitex::auto::AutoOr;
use hitex::build::pipelines::Pipelines;
use hitex::gpu::context::GpuContext;
use hitex::render::camera::Camera;
use hitex::render::cone_march::Renderer;
use hitex::render::march_layout::Settings;
use hitex::render::scene::Instance;
use hitex::render::textures::{BuildOptions, Texture, Textures};
use hitex::texture::mesh::Mesh;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args().nth(1).unwrap_or_else(|| "ring.png".into());
    let (obj, _mtl) = hitex::gen::bamboo::generate(7, "bamboo.mtl");
    let mesh = Mesh::parse_obj("bamboo", obj.as_bytes(), None)?;

    let n = 12;
    let instances: Vec<Instance> = (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            Instance {
                texture: 0,
                rotation: DMat3::from_rotation_y(a),
                scale: 0.8 + 0.4 * (i % 3) as f64 / 2.0,
                translation: DVec3::new(3.0 * a.cos(), 0.0, 3.0 * a.sin()),
                tint: [0.7 + 0.3 * (i % 2) as f32, 1.0, 0.8],
            }
        })
        .collect();
    let mut scene = Textures::new(vec![Texture::from_mesh("bamboo", mesh)], instances)?;

    let ctx = GpuContext::new()?;
    let pipes = Pipelines::new(&ctx)?;
    let (lo, hi) = scene.world_box();
    let camera = Camera::default_for(lo, hi, false, 40.0, 256, 256);
    // Resolution from the camera: one voxel about one pixel at the nearest instance.
    let opts = BuildOptions {
        resolution: AutoOr::Auto,
        camera: Some(&camera),
        ..Default::default()
    };
    let reports = scene.build(&ctx, &pipes, &opts)?;
    let renderer = Renderer::new(&ctx)?;
    let gpu_scene = scene.upload(&ctx, &renderer)?;
    let settings = Settings::new(camera);
    let (image, _gpu_ms) = renderer.render(&ctx, &gpu_scene, &settings, 1)?;
    hitex::render::image::save(std::path::Path::new(&out), &image, 256, 256)?;
    let covered = image.iter().filter(|p| p[3] > 0.5).count();
    println!(
        "{n} instances of one texture built at {:?}; {covered} of {} pixels covered; wrote {out}",
        reports[0].resolution,
        image.len()
    );
    Ok(())
}
