//! Ground truth by brute force: axis-aligned rays against the original triangles. Independent of
//! the payload's sampling code (barycentric hit test, not half-plane intervals), for measuring it.

use crate::texture::grid::GridMesh;

/// Does the axis-aligned ray along `a` at cross-section point (u, v) (coordinates of axes a+1, a+2)
/// hit triangle `t` at a depth within [w0, w1]? Closed on every boundary.
pub fn ray_hits(m: &GridMesh, t: usize, a: usize, u: f64, v: f64, w0: f64, w1: f64) -> bool {
    let p = m.triangle(t);
    let (iu, iv) = ((a + 1) % 3, (a + 2) % 3);
    let q = p.map(|x| (x[iu], x[iv], x[a]));
    let det = (q[1].0 - q[0].0) * (q[2].1 - q[0].1) - (q[2].0 - q[0].0) * (q[1].1 - q[0].1);
    if det == 0.0 {
        return false; // edge-on: a set of measure zero in the cross-section
    }
    // Barycentric coordinates of (u, v) in the projected triangle.
    let l1 = ((u - q[0].0) * (q[2].1 - q[0].1) - (q[2].0 - q[0].0) * (v - q[0].1)) / det;
    let l2 = ((q[1].0 - q[0].0) * (v - q[0].1) - (u - q[0].0) * (q[1].1 - q[0].1)) / det;
    let l0 = 1.0 - l1 - l2;
    if l0 < 0.0 || l1 < 0.0 || l2 < 0.0 {
        return false;
    }
    let depth = l0 * q[0].2 + l1 * q[1].2 + l2 * q[2].2;
    depth >= w0 && depth <= w1
}

/// Fraction of r×r rays along axis `a` through voxel `x` (of size `size` level-0 voxels) that hit
/// any of `tris` inside the voxel.
pub fn voxel_coverage(
    m: &GridMesh,
    tris: &[u32],
    x: [i64; 3],
    size: f64,
    a: usize,
    r: usize,
) -> f64 {
    let (iu, iv) = ((a + 1) % 3, (a + 2) % 3);
    let lo = x.map(|c| c as f64 * size);
    let mut hit = 0;
    for i in 0..r {
        for j in 0..r {
            let u = lo[iu] + (j as f64 + 0.5) / r as f64 * size;
            let v = lo[iv] + (i as f64 + 0.5) / r as f64 * size;
            if tris
                .iter()
                .any(|&t| ray_hits(m, t as usize, a, u, v, lo[a], lo[a] + size))
            {
                hit += 1;
            }
        }
    }
    hit as f64 / (r * r) as f64
}
