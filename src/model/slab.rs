//! The surface slab of a voxel (payload word 5): bounds [lo, hi] of n·(p − ½) over the voxel's
//! surface, in voxel-local units, n the visible normal of its densest axis. The cone march uses
//! it to tell a ray that passes near a voxel's surface from one that crosses it (a grazing ray
//! beside a curved rim must not take the voxel's side density). Mirror of the slab passes in
//! `shaders/payload.wgsl` (level 0) and `shaders/reduce.wgsl` (coarser levels).

/// Triangle `tri` (voxel-local coordinates) clipped to the unit box: the extreme values of
/// n·(p − ½) over the clipped polygon, or None when nothing is left. A linear function takes its
/// extremes over a convex polygon at its vertices, and the vertices of triangle ∩ box are the
/// triangle's vertices inside the box, its edges' crossings of the box faces inside the box and
/// the box edges' crossings of the triangle: a fixed set of 3 + 18 + 12 candidates, no clipped
/// polygon to keep (the shader's private arrays were its slowest part).
pub fn clipped_extent(tri: [[f64; 3]; 3], n: [f64; 3]) -> Option<[f64; 2]> {
    let inside = |p: [f64; 3]| p.iter().all(|&c| (-SLAB_EPS..=1.0 + SLAB_EPS).contains(&c));
    let mut pts = Vec::new();
    for v in tri {
        if inside(v) {
            pts.push(v);
        }
    }
    for i in 0..3 {
        let (p, q) = (tri[i], tri[(i + 1) % 3]);
        for a in 0..3 {
            let d = q[a] - p[a];
            if d == 0.0 {
                continue;
            }
            for side in [0.0, 1.0] {
                let t = (side - p[a]) / d;
                if (0.0..=1.0).contains(&t) {
                    let x = [0, 1, 2].map(|c| p[c] + t * (q[c] - p[c]));
                    if inside(x) {
                        pts.push(x);
                    }
                }
            }
        }
    }
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let nt = cross(sub(tri[1], tri[0]), sub(tri[2], tri[0]));
    let nn = dot(nt, nt);
    for a in 0..3 {
        if nt[a] * nt[a] <= 1e-12 * nn || nn == 0.0 {
            continue;
        }
        for corner in 0..4 {
            let mut x = [0.0; 3];
            x[(a + 1) % 3] = (corner & 1) as f64;
            x[(a + 2) % 3] = (corner >> 1) as f64;
            let t = dot(nt, sub(tri[0], x)) / nt[a];
            if !(-SLAB_EPS..=1.0 + SLAB_EPS).contains(&t) {
                continue;
            }
            x[a] = t;
            let on = (0..3).all(|i| {
                let (p, q) = (tri[i], tri[(i + 1) % 3]);
                dot(cross(sub(q, p), sub(x, p)), nt) >= -SLAB_EPS * nn
            });
            if on {
                pts.push(x);
            }
        }
    }
    extent(
        pts.iter()
            .map(|p| dot(n, [p[0] - 0.5, p[1] - 0.5, p[2] - 0.5])),
    )
}

/// How far outside the box (voxel units) a candidate vertex may lie and still count: boundary
/// points computed in floating point (f32 in the shader) land on either side. Below one step of
/// the slab's fixed point (1/65536 ≈ 1.5·10⁻⁵), so the extent moves by at most a step.
pub const SLAB_EPS: f64 = 1e-5;

/// The same extent by Sutherland–Hodgman clipping: the definition `clipped_extent` is tested
/// against.
pub fn clipped_extent_by_clipping(tri: [[f64; 3]; 3], n: [f64; 3]) -> Option<[f64; 2]> {
    // A triangle cut by six planes has ≤ 9 vertices.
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
    fn the_candidate_vertices_give_the_clipped_polygons_extent() {
        let mut rng = crate::gen::rng::SplitMix64(7);
        let (mut both, mut checked) = (0, 0);
        for k in 0..20000 {
            // Triangles around the box at every scale, some far smaller than a voxel.
            let scale = [0.05, 0.5, 3.0][k % 3];
            let c = [0, 1, 2].map(|_| rng.range(-0.5, 1.5));
            let tri = [0, 1, 2].map(|_| [0, 1, 2].map(|a| c[a] + scale * rng.range(-1.0, 1.0)));
            let n = {
                let v = [0, 1, 2].map(|_| rng.range(-1.0, 1.0));
                let l = dot(v, v).sqrt();
                v.map(|x| x / l)
            };
            let (a, b) = (clipped_extent(tri, n), clipped_extent_by_clipping(tri, n));
            match (a, b) {
                (Some(a), Some(b)) => {
                    both += 1;
                    assert!(
                        (a[0] - b[0]).abs() < 4.0 * SLAB_EPS
                            && (a[1] - b[1]).abs() < 4.0 * SLAB_EPS,
                        "{tri:?} {n:?}: {a:?} vs {b:?}"
                    );
                }
                (None, None) => {}
                // Only a triangle touching the box within the tolerance may differ.
                (a, b) => {
                    let e = a.or(b).unwrap();
                    assert!(e[1] - e[0] < 10.0 * SLAB_EPS, "{tri:?}: {a:?} vs {b:?}");
                }
            }
            checked += 1;
        }
        assert!(both > checked / 4, "{both} of {checked} overlap the box");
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
