//! Rendering: the camera, the light and scenes of instances, the cone march over pyramids, and the two baselines (mesh raster, reference ray tracer).

pub mod camera;
pub mod cone_march;
pub mod gltf;
pub mod image;
pub mod light;
pub mod march_layout;
pub mod raster;
pub mod reference;
pub mod scene;
pub mod textures;
