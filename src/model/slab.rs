//! The surface slab of a voxel (payload word 5): bounds [lo, hi] of n·(p − ½) over the voxel's
//! surface, in voxel-local units, n the visible normal of its densest axis. The cone march uses
//! it to tell a ray that passes near a voxel's surface from one that crosses it (a grazing ray
//! beside a curved rim must not take the voxel's side density). Mirror of the slab passes in
//! `shaders/payload.wgsl` (level 0) and `shaders/reduce.wgsl` (coarser levels).

/// Triangle `tri` (voxel-local coordinates) clipped to the unit box: the extreme values of
/// n·(p − ½) over the clipped polygon, or None when nothing is left.
pub fn clipped_extent(tri: [[f64; 3]; 3], n: [f64; 3]) -> Option<[f64; 2]> {
    // Sutherland–Hodgman against the six faces; a triangle cut by six planes has ≤ 9 vertices.
    let mut poly: Vec<[f64; 3]> = tri.to_vec();
    for a in 0..3 {
        for side in [0.0, 1.0] {
            if poly.is_empty() {
                return None;
            }
            let inside = |p: &[f64; 3]| {
                if side == 0.0 {
                    p[a] >= 0.0
                } else {
                    p[a] <= 1.0
                }
            };
            let mut next = Vec::with_capacity(poly.len() + 1);
            for i in 0..poly.len() {
                let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
                if inside(&p) {
                    next.push(p);
                }
                if inside(&p) != inside(&q) {
                    let t = (side - p[a]) / (q[a] - p[a]);
                    next.push([0, 1, 2].map(|c| p[c] + t * (q[c] - p[c])));
                }
            }
            poly = next;
        }
    }
    extent(
        poly.iter()
            .map(|p| dot(n, [p[0] - 0.5, p[1] - 0.5, p[2] - 0.5])),
    )
}

/// A child voxel's slab as seen by its parent: the extreme values of n_p·(q − ½) over the child
/// box ∩ the child slab, q in parent-local coordinates (the child at `offset` ∈ {0, 1}³ halves).
/// The polytope's vertices are the box corners inside the slab and the box edges' crossings of
/// its two planes.
pub fn child_extent(
    n_child: [f64; 3],
    slab: [f64; 2],
    offset: [u32; 3],
    n_parent: [f64; 3],
) -> Option<[f64; 2]> {
    let corner = |i: usize| [(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64];
    let d = |p: [f64; 3]| dot(n_child, [p[0] - 0.5, p[1] - 0.5, p[2] - 0.5]);
    let mut pts = Vec::new();
    for i in 0..8 {
        let c = corner(i);
        if (slab[0]..=slab[1]).contains(&d(c)) {
            pts.push(c);
        }
    }
    for i in 0..8usize {
        for a in 0..3 {
            let j = i | (1 << a);
            if j == i {
                continue;
            }
            let (p, q) = (corner(i), corner(j));
            let (dp, dq) = (d(p), d(q));
            for plane in slab {
                if dp != dq && (dp - plane) * (dq - plane) <= 0.0 {
                    let t = (plane - dp) / (dq - dp);
                    pts.push([0, 1, 2].map(|c| p[c] + t * (q[c] - p[c])));
                }
            }
        }
    }
    extent(pts.iter().map(|p| {
        let q = [0, 1, 2].map(|c| (p[c] + offset[c] as f64) * 0.5 - 0.5);
        dot(n_parent, q)
    }))
}

fn extent(values: impl Iterator<Item = f64>) -> Option<[f64; 2]> {
    values.fold(None, |acc, v| match acc {
        None => Some([v, v]),
        Some([lo, hi]) => Some([lo.min(v), hi.max(v)]),
    })
}

/// Union of two extents.
pub fn union(a: Option<[f64; 2]>, b: Option<[f64; 2]>) -> Option<[f64; 2]> {
    match (a, b) {
        (Some(a), Some(b)) => Some([a[0].min(b[0]), a[1].max(b[1])]),
        (a, None) => a,
        (None, b) => b,
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plane_across_the_voxel_has_a_flat_slab() {
        // z = 0.3 across the whole voxel (two triangles' worth: one big triangle covers it).
        let tri = [[-1.0, -1.0, 0.3], [3.0, -1.0, 0.3], [-1.0, 3.0, 0.3]];
        let e = clipped_extent(tri, [0.0, 0.0, 1.0]).unwrap();
        assert!(
            (e[0] + 0.2).abs() < 1e-12 && (e[1] + 0.2).abs() < 1e-12,
            "{e:?}"
        );
        // Tilted normal: the extent spans the plane's values over the clipped square.
        let e = clipped_extent(tri, [0.6, 0.0, 0.8]).unwrap();
        assert!((e[0] - (0.6 * -0.5 + 0.8 * -0.2)).abs() < 1e-12);
        assert!((e[1] - (0.6 * 0.5 + 0.8 * -0.2)).abs() < 1e-12);
        // A triangle outside the box leaves nothing.
        let far = [[2.0, 2.0, 2.0], [3.0, 2.0, 2.0], [2.0, 3.0, 2.0]];
        assert!(clipped_extent(far, [0.0, 0.0, 1.0]).is_none());
    }

    #[test]
    fn a_child_slab_maps_into_the_parent() {
        // Child at offset (0, 0, 1) holding the plane z = 0.25 (d = −0.25): in the parent the
        // plane is at z = (0.25 + 1) / 2 = 0.625, d = 0.125.
        let e = child_extent([0.0, 0.0, 1.0], [-0.25, -0.25], [0, 0, 1], [0.0, 0.0, 1.0]).unwrap();
        assert!(
            (e[0] - 0.125).abs() < 1e-12 && (e[1] - 0.125).abs() < 1e-12,
            "{e:?}"
        );
        // A full-voxel slab bounds the child box: along x the child at offset 0 spans [−½, 0].
        let e = child_extent([0.0, 0.0, 1.0], [-1.0, 1.0], [0, 0, 0], [1.0, 0.0, 0.0]).unwrap();
        assert!((e[0] + 0.5).abs() < 1e-12 && e[1].abs() < 1e-12, "{e:?}");
    }
}
