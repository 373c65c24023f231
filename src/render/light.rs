//! The light every renderer shades with (DESIGN "Shading model"), defined once so the three
//! renderers and the bench cannot drift apart:
//!     L = albedo · (E/π · max(0, n·l) · V + A)
//! with V = 1 unless shadows are on. The cone march, which shades a voxel's aggregate of
//! surfaces, takes max(0, n·l) as its mean over the voxel's normals (their mean direction and
//! spread, `diffuse` in the shader): prefiltered like the coverage.

use glam::DVec3;

#[derive(Clone, Copy, Debug, PartialEq)]
/// The one lighting model of every renderer (DESIGN "Shading model").
pub struct Light {
    /// Unit vector toward the sun.
    pub sun: DVec3,
    /// E: a surface facing the sun with albedo 1 gets E/π (1 at the default π).
    pub irradiance: f64,
    /// A: constant, not occluded.
    pub ambient: f64,
    /// Sun visibility by shadow cones / maps / rays (else 1).
    pub shadows: bool,
}

impl Default for Light {
    /// DESIGN's defaults: sun normalize(0.3, 1, 0.5), E = π, A = 0.1, no shadows.
    fn default() -> Self {
        Self {
            sun: DVec3::new(0.3, 1.0, 0.5).normalize(),
            irradiance: std::f64::consts::PI,
            ambient: 0.1,
            shadows: false,
        }
    }
}

impl Light {
    /// The default light with or without shadows.
    pub fn shadows(shadows: bool) -> Self {
        Self {
            shadows,
            ..Self::default()
        }
    }
}
