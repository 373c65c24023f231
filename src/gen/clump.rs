//! A clump of random leaves: foliage with no culm, each leaf turned every way (uniform
//! directions), so its voxels hold leaves of many orientations at every level — the case where
//! one normal per voxel would light them all alike. Deterministic for a seed like the bamboo.

use crate::gen::bamboo::{write_obj, Builder, LEAF};
use crate::gen::rng::SplitMix64;
use glam::DVec3;

/// A uniform random unit vector.
fn direction(rng: &mut SplitMix64) -> DVec3 {
    let z = rng.range(-1.0, 1.0);
    let a = rng.range(0.0, std::f64::consts::TAU);
    let r = (1.0 - z * z).max(0.0).sqrt();
    DVec3::new(r * a.cos(), z, r * a.sin())
}

/// `count` leaves (the bamboo's shape, 0.15–0.3 long) at uniform points of an ellipsoid of radii
/// 1, 0.7, 1 above the origin, each along a uniform direction and rolled by a uniform angle.
/// Returns (OBJ text, MTL text).
pub fn generate(count: u32, seed: u64, mtl_name: &str) -> (String, String) {
    let mut rng = SplitMix64(seed ^ 0x6c65_6176_6573);
    let mut b = Builder::default();
    for _ in 0..count {
        let p = loop {
            let q = DVec3::new(
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            );
            if q.length_squared() <= 1.0 {
                break q;
            }
        };
        let at = DVec3::new(p.x, 1.0 + 0.7 * p.y, p.z);
        let dir = direction(&mut rng);
        let roll = rng.range(0.0, std::f64::consts::TAU);
        let side = dir.any_orthonormal_vector();
        let normal = side * roll.cos() + dir.cross(side) * roll.sin();
        let len = rng.range(0.15, 0.3);
        b.leaf(at, dir, normal, len, len * rng.range(0.08, 0.12));
    }
    let title = format!("clump of {count} random leaves, seed {seed}");
    b.obj_mtl(&title, mtl_name, |m| m == LEAF)
}

/// Writes the clump to `out` (OBJ) with its MTL beside it (same stem), the MTL first.
pub fn write(
    count: u32,
    seed: u64,
    out: &std::path::Path,
) -> crate::error::Result<std::path::PathBuf> {
    write_obj(out, |mtl_name| generate(count, seed, mtl_name))
}
