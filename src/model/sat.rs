//! The triangle–box separating-axis test (Akenine-Möller 2001) in f64, and the separating margin
//! that tells a near tie from a real disagreement between GPU (f32) and mirror.

use crate::texture::grid::{cross, dot, sub};

/// A triangle's 13 candidate axes: 3 box normals, the triangle normal, 9 edge × box-normal crosses.
pub struct TriangleAxes {
    /// The triangle's vertices.
    pub v: [[f64; 3]; 3],
    /// The 13 separating axes (3 box normals, the triangle normal, 9 edge cross products).
    pub axes: [[f64; 3]; 13],
}

impl TriangleAxes {
    /// The triangle's separating axes.
    pub fn new(v: [[f64; 3]; 3]) -> Self {
        let e = [sub(v[1], v[0]), sub(v[2], v[1]), sub(v[0], v[2])];
        let mut axes = [[0.0; 3]; 13];
        axes[0] = [1.0, 0.0, 0.0];
        axes[1] = [0.0, 1.0, 0.0];
        axes[2] = [0.0, 0.0, 1.0];
        axes[3] = cross(e[0], e[1]);
        for (i, e) in e.iter().enumerate() {
            axes[4 + 3 * i] = [0.0, -e[2], e[1]];
            axes[5 + 3 * i] = [e[2], 0.0, -e[0]];
            axes[6 + 3 * i] = [-e[1], e[0], 0.0];
        }
        Self { v, axes }
    }

    /// Gap on axis `a` between the triangle and the box (centre `c`, half-size `half`), in units of
    /// |a|: positive where the axis separates them.
    fn gap(&self, a: [f64; 3], c: [f64; 3], half: f64) -> f64 {
        let p = self.v.map(|v| dot(a, sub(v, c)));
        let r = half * (a[0].abs() + a[1].abs() + a[2].abs());
        let lo = p[0].min(p[1]).min(p[2]);
        let hi = p[0].max(p[1]).max(p[2]);
        (lo - r).max(-r - hi)
    }

    /// True iff the closed triangle and the closed box overlap: no axis separates them strictly.
    pub fn overlaps_box(&self, c: [f64; 3], half: f64) -> bool {
        self.axes.iter().all(|&a| self.gap(a, c, half) <= 0.0)
    }

    /// The largest over the 13 axes of gap / |axis|, in grid units (voxels): positive = separated,
    /// ≤ 0 = overlapping; |margin| small = a near tie. Zero axes (from degenerate edges) are skipped.
    pub fn margin(&self, c: [f64; 3], half: f64) -> f64 {
        self.axes
            .iter()
            .filter(|a| dot(**a, **a) > 0.0)
            .map(|&a| self.gap(a, c, half) / dot(a, a).sqrt())
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Whether the closed triangle overlaps the closed voxel box `x`.
    pub fn overlaps_voxel(&self, x: [i64; 3]) -> bool {
        self.overlaps_box(voxel_centre(x), 0.5)
    }

    /// The largest separation over the axes (≤ 0: overlap), for tie analysis.
    pub fn voxel_margin(&self, x: [i64; 3]) -> f64 {
        self.margin(voxel_centre(x), 0.5)
    }
}

/// The centre of voxel `x`.
pub fn voxel_centre(x: [i64; 3]) -> [f64; 3] {
    x.map(|c| c as f64 + 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_boxes_touch_on_faces_edges_and_corners() {
        // A triangle lying in the plane x = 1: both voxels x = 0 and x = 1 touch it.
        let t = TriangleAxes::new([[1.0, 0.2, 0.2], [1.0, 0.8, 0.2], [1.0, 0.2, 0.8]]);
        assert!(t.overlaps_voxel([0, 0, 0]) && t.overlaps_voxel([1, 0, 0]));
        assert!(!t.overlaps_voxel([2, 0, 0]));
        assert_eq!(t.voxel_margin([0, 0, 0]), 0.0);
        // A triangle touching only the corner (1,1,1) of voxel 0.
        let c = TriangleAxes::new([[1.0, 1.0, 1.0], [3.0, 1.0, 1.5], [1.0, 3.0, 1.5]]);
        assert!(c.overlaps_voxel([0, 0, 0]));
        assert!((c.voxel_margin([0, 0, 0])).abs() < 1e-12);
    }

    #[test]
    fn margin_is_the_separating_distance() {
        let t = TriangleAxes::new([[2.25, 0.2, 0.2], [2.25, 0.8, 0.2], [2.25, 0.2, 0.8]]);
        assert!((t.voxel_margin([0, 0, 0]) - 1.25).abs() < 1e-12);
        assert!((t.voxel_margin([2, 0, 0]) + 0.25).abs() < 1e-12);
    }
}
