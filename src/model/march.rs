//! The cone march's fixed parameters, shared by the shader (through the generated prelude), the
//! GPU renderer and its CPU mirror.

use crate::texture::format::Voxel;

/// Levels a texture may have.
pub const MAX_LEVELS: usize = 16;
/// Textures per scene: their level tables live in the uniform block, which the march reads at
/// every step (a storage table cost 1.6× the render time on lavapipe).
pub const MAX_TEXTURES: usize = 16;
/// The level value meaning "by the cone width".
pub const AUTO_LEVEL: u32 = u32::MAX;
/// Steps a pixel's march may take before it gives up (a bound, not a budget: rays end earlier).
pub const MAX_STEPS: u32 = 4096;
/// Transmittance below which the march stops (early exit).
pub const T_MIN: f32 = 1.0e-3;
/// The beam's half width, in cone widths, that counts as meeting a voxel's surface slab: a beam
/// beside a sheet meets nothing of it, so a margin grows every silhouette (0.1 made the bamboo's
/// culms 7 % too wide) and none shrinks the parts of a wide beam that do overlap the sheet.
pub const BEAM_HALF: f32 = 0.05;
/// How far outside its voxel, in voxels, the ray may cross a sheet's mid plane for the voxel to
/// composite the sheet. A ray at grazing incidence passes through several voxels whose slab holds
/// the same plane; each read the beam's samples at another place along the sheet, so their union
/// covered a strip of it, and partly covered silhouettes seen edge-on went opaque. The plane is
/// crossed once, so the voxel where that happens composites it; the margin keeps a curved surface
/// (each voxel's plane only approximates it) from letting the crossing fall between two voxels,
/// which leaves pinholes.
pub const CROSS_MARGIN: f32 = 0.25;
/// How closely a thicker voxel's slab must face the ray's dominant axis (|n̂_dom| at least this)
/// for its layer to be read where the ray reaches the slab's mid plane instead of the layer's.
/// The layer's projection keeps no depth: a culm split between two layers was read at two mid
/// planes a layer's lateral travel apart, and their union widened it by that travel. The slab
/// tells how deep the content lies only along its own normal (at 0.5 the culms read 0.5 points
/// wider at levels 2–3; with every slab, 5 points wider at level 3).
pub const LAYER_SLAB_FACING: f32 = 0.7;
/// The widest a thicker layer's read may stretch along the ray's lateral travel, in voxels: the
/// beam's four lanes then still fall in at most two voxels across each axis (`gather`).
pub const MAX_STRETCH: f32 = 1.33;
/// A voxel whose surface slab is at most this thick (voxel-local units, of 2) holds one sheet of
/// surface: a beam that meets the slab crosses the sheet, and meets it along the sheet's normal
/// axis. A thicker slab holds specks, folds or several sheets, a volume met along the ray's
/// dominant axis once per layer (1.0 made voxels of sparse specks sheets: the fog +7 % head-on,
/// the bamboo up to +6 %).
pub const SHEET_SLAB: f32 = 0.5;

/// ... and whose normals agree: the spread of its slab axis's normals (u8 steps of 1/255) at
/// least this. A culm thinner than the slab bound is no sheet — its normals turn half round
/// (spread ≈ 0.785 along a side axis) — and met as one, along whichever axis saw it densest, a
/// stand of them seen from the side lost half its coverage. A curved surface of radius R voxels
/// keeps a spread of about 1 − 1/(6R²) in a voxel.
pub const SHEET_SPREAD: u32 = 230;

/// Whether voxel `v` holds one sheet: a thin slab (`SHEET_SLAB`) and agreeing normals along its
/// slab axis (`SHEET_SPREAD`), in f32 / u8 as the shader decides (`one_sheet`).
pub fn is_sheet(v: &Voxel) -> bool {
    let spread = (v.spread[v.slab_axis()] * 255.0).round() as u32;
    v.slab[1] as f32 - v.slab[0] as f32 <= SHEET_SLAB && spread >= SHEET_SPREAD
}

/// Instances a ray interleaves at once (overlapping boxes composite in depth order).
pub const ACTIVE: u32 = 8;
/// Steps a run takes before the march looks at the other active instances.
pub const BURST: u32 = 16;
