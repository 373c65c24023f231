//! hitex: a hierarchical 3D texture (Shinya, "Hierarchical 3D-Texture", GI '92) built from
//! triangle meshes with wgpu compute shaders and rendered by marching digitized cones through
//! it, each step at the level that matches the cone's width: prefiltered foliage and other
//! sub-pixel geometry at a cost that grows with pixels, not triangles.
//!
//! The folders follow the pipeline: [`texture`] (mesh → grid → pyramid and its file),
//! [`build`] (the GPU stages that make a pyramid), [`render`] (the cone march, scenes of
//! instances, and the raster and reference baselines), [`report`] (measurements); [`cpu`] holds
//! the CPU mirror of each GPU stage (its readable spec), [`model`] what both sides share.
//!
//! # On your own device
//!
//! hitex runs on the caller's wgpu device: [`gpu::context::GpuContext::from_device`] checks its
//! limits once; the pyramid is built on the GPU and stays there; the march is recorded into the
//! caller's texture view through the caller's encoder.
//!
//! ```no_run
//! use hitex::build::pipelines::Pipelines;
//! use hitex::gpu::context::GpuContext;
//! use hitex::render::camera::Camera;
//! use hitex::render::cone_march::Renderer;
//! use hitex::render::march_layout::Settings;
//! use hitex::render::textures::{BuildOptions, Textures};
//!
//! # fn engine(device: &wgpu::Device, queue: &wgpu::Queue, view: &wgpu::TextureView)
//! #     -> Result<(), hitex::error::Error> {
//! let ctx = GpuContext::from_device(device, queue)?;
//! let (pipes, renderer) = (Pipelines::new(&ctx)?, Renderer::new(&ctx)?);
//!
//! // A mesh (.obj), a glTF scene (.gltf / .glb), a saved pyramid (.htex) or a scene file of
//! // instances (.toml); `scene.warnings` names what the file uses that the image ignores.
//! let mut scene = Textures::load("assets/bamboo.obj".as_ref())?;
//! let (lo, hi) = scene.world_box();
//! let camera = Camera::default_for(lo, hi, false, 40.0, 512, 512);
//! // Resolution from the camera: one voxel about one pixel at the nearest point.
//! scene.build(&ctx, &pipes, &BuildOptions { camera: Some(&camera), ..Default::default() })?;
//! let gpu_scene = scene.upload(&ctx, &renderer)?;
//!
//! let mut encoder = device.create_command_encoder(&Default::default());
//! let format = wgpu::TextureFormat::Rgba16Float; // the view's format
//! renderer.encode(&ctx, &mut encoder, &gpu_scene, &Settings::new(camera), view, format, None)?;
//! queue.submit([encoder.finish()]);
//! # Ok(())
//! # }
//! ```
//!
//! [`render::cone_march::Renderer::render`] is the convenience that submits, waits and returns
//! the image; `examples/` has the whole programs.

// The CPU mirrors index axes and words the way the shaders do; iterator rewrites would hide that.
#![allow(clippy::needless_range_loop)]
#![deny(missing_docs)]

pub mod auto;
pub mod build;
pub mod cpu;
pub mod error;
pub mod gen;
pub mod gpu;
pub mod model;
pub mod output;
pub mod render;
pub mod report;
pub mod texture;
#[cfg(feature = "viewer")]
pub mod viewer;
