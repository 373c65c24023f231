//! Build the pyramid of a mesh on the GPU and save it as a `.htex` file, which `hitex render`,
//! `hitex view` and `Textures::load` read back without rebuilding.
//!
//! ```text
//! cargo run --release --example build_and_save -- assets/bamboo.obj 128 bamboo.htex
//! ```

use hitex::auto::AutoOr;
use hitex::build::pipelines::Pipelines;
use hitex::gpu::context::GpuContext;
use hitex::render::textures::{BuildOptions, Textures};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let mesh = PathBuf::from(args.next().unwrap_or_else(|| "assets/bamboo.obj".into()));
    let resolution: u32 = args.next().map_or(Ok(128), |s| s.parse())?;
    let out = PathBuf::from(args.next().unwrap_or_else(|| "bamboo.htex".into()));

    let ctx = GpuContext::new()?;
    let pipes = Pipelines::new(&ctx)?;
    let mut scene = Textures::load(&mesh)?;
    let opts = BuildOptions {
        resolution: AutoOr::Value(resolution),
        ..Default::default()
    };
    let reports = scene.build(&ctx, &pipes, &opts)?;
    // The build keeps the pyramid on the GPU; saving it is the one reason to bring it back.
    scene.download(&ctx)?;
    let pyramid = scene.textures[0].pyramid.as_ref().expect("downloaded");
    hitex::texture::htex::save(&out, pyramid)?;
    let voxels: usize = pyramid.levels.iter().map(|l| l.voxels()).sum();
    println!(
        "built {} at {resolution}: {} levels, {voxels} voxels, {:.0} ms; wrote {}",
        mesh.display(),
        pyramid.levels.len(),
        reports[0].wall_ms.iter().map(|(_, ms)| ms).sum::<f64>(),
        out.display()
    );
    Ok(())
}
