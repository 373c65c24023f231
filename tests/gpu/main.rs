//! Every GPU test, in one binary sharing one device and one set of compiled pipelines
//! (lavapipe compiles shaders slowly; each test binary would compile them again).

#[path = "../common/mod.rs"]
mod common;

mod accuracy;
mod beams;
mod coverage;
mod cull;
mod fit;
mod hard;
mod instances;
mod library;
mod pages;
mod pyramid;
mod raster;
mod render;
mod voxelize;

use hitex::build::pipelines::Pipelines;
use hitex::gpu::context::GpuContext;
use std::path::PathBuf;
use std::sync::{Mutex, OnceLock};

pub struct Gpu {
    pub ctx: GpuContext,
    pub pipes: Pipelines,
}

/// The shared device. The lock serialises GPU work: lavapipe runs one queue anyway, and timings
/// or error scopes from parallel tests would otherwise interleave.
pub fn gpu() -> std::sync::MutexGuard<'static, Gpu> {
    static GPU: OnceLock<Mutex<Gpu>> = OnceLock::new();
    GPU.get_or_init(|| {
        let ctx = GpuContext::new().unwrap_or_else(|e| panic!("GPU tests need a device: {e:#}"));
        eprintln!("GPU tests on {}", ctx.adapter_line());
        let pipes = Pipelines::new(&ctx).expect("compiling pipelines");
        Mutex::new(Gpu { ctx, pipes })
    })
    .lock()
    .unwrap_or_else(|p| p.into_inner())
}

/// A mesh from ../shared/meshes, or None (with a message) when the folder is absent.
pub fn shared_mesh(name: &str) -> Option<hitex::texture::mesh::Mesh> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/meshes");
    if !dir.is_dir() {
        common::cannot_run(&format!(
            "{} not found (the shared test meshes live there)",
            dir.display()
        ));
        return None;
    }
    Some(hitex::texture::mesh::Mesh::load_obj(&dir.join(name)).expect("loading a shared mesh"))
}
