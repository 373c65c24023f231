//! Gratings (issue "Foliage-accurate aggregates"): identical square plates one unit apart, each
//! cut into strips of width w with period 2w — partial coverage repeated along a beam, the case
//! where composing voxels as independent fails (two plates of strips finer than a mask cell
//! must cover what one covers, not 1 − ½·½). Built at `--resolution` = the side, one unit is
//! one voxel. Each plate may be turned in place about its strip axis (y), which keeps the strips
//! of all plates over each other, and shifted by `shift`·w per plate, whose union then exceeds
//! one plate. The truth is exact: the union of the strips' projections along z.

use crate::texture::mesh::Mesh;

/// A grating's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grating {
    /// Plates, at z = 0, 1, …, plates − 1.
    pub plates: u32,
    /// Strip width (units, = voxels at resolution `side`); the period is twice that.
    pub width: f64,
    /// The plates' side: x, y ∈ [0, side] before turning.
    pub side: f64,
    /// Each plate turned about its own line x = side/2, z = i (degrees).
    pub turn_deg: f64,
    /// Plate i's strips moved by i·shift·width along x.
    pub shift: f64,
    /// The first strip's start (units), off the voxel and mask-cell boundaries by default.
    pub phase: f64,
}

impl Grating {
    /// Head-on plates of strips of width `width`, side 128, phase 0.13 (a voxel's origin lies at
    /// −½, its mask cells ¼ apart: 0.13 falls on neither).
    pub fn new(plates: u32, width: f64) -> Self {
        Self {
            plates,
            width,
            side: 128.0,
            turn_deg: 0.0,
            shift: 0.0,
            phase: 0.13,
        }
    }

    /// Plate i's strips as x intervals before turning, clipped to the plate.
    fn strips(&self, i: u32) -> Vec<[f64; 2]> {
        let w = self.width;
        let off = self.phase + i as f64 * self.shift * w;
        // From the last strip starting left of the plate.
        let mut k = (-off / (2.0 * w)).floor() as i64 - 1;
        let mut out = Vec::new();
        loop {
            let a = off + k as f64 * 2.0 * w;
            if a >= self.side {
                return out;
            }
            let (lo, hi) = (a.max(0.0), (a + w).min(self.side));
            if hi > lo {
                out.push([lo, hi]);
            }
            k += 1;
        }
    }

    /// x after the turn of a point at plate-local x.
    fn turned_x(&self, x: f64) -> f64 {
        let c = self.side / 2.0;
        c + (x - c) * self.turn_deg.to_radians().cos()
    }

    /// The triangles: two per strip.
    pub fn mesh(&self) -> Mesh {
        let (c, sin) = (self.side / 2.0, self.turn_deg.to_radians().sin());
        let mut p = Vec::new();
        let mut tris = Vec::new();
        for i in 0..self.plates {
            let z = i as f64;
            for [a, b] in self.strips(i) {
                let base = p.len() as u32;
                for (x, y) in [(a, 0.0), (b, 0.0), (b, self.side), (a, self.side)] {
                    p.push([self.turned_x(x), y, z - (x - c) * sin]);
                }
                tris.push([base, base + 1, base + 2]);
                tris.push([base, base + 2, base + 3]);
            }
        }
        Mesh::from_triangles("grating", p, tris)
    }

    /// The mesh as OBJ text (fixed formatting: the same bytes on every machine).
    pub fn obj(&self) -> String {
        let header = format!(
            "hitex grating: {} plates, strips {} wide, turned {}°, shifted {}·w per plate",
            self.plates, self.width, self.turn_deg, self.shift
        );
        super::obj_text(&header, &self.mesh())
    }

    /// The plates' common projection along z: the x range every plate covers, inset by `inset`
    /// on each side (y spans the whole side).
    pub fn window(&self, inset: f64) -> [f64; 2] {
        [
            self.turned_x(0.0).min(self.turned_x(self.side)) + inset,
            self.turned_x(0.0).max(self.turned_x(self.side)) - inset,
        ]
    }

    /// The exact coverage seen along z over `window(inset)`: the length of the union of every
    /// plate's projected strips there, over the window's.
    pub fn coverage(&self, inset: f64) -> f64 {
        let [lo, hi] = self.window(inset);
        self.coverage_over(lo, hi)
    }

    /// The exact coverage seen along z over x ∈ [wlo, whi] (inside the common projection).
    pub fn coverage_over(&self, wlo: f64, whi: f64) -> f64 {
        let iv: Vec<[f64; 2]> = (0..self.plates)
            .flat_map(|i| self.strips(i))
            .map(|[a, b]| {
                let (x, y) = (self.turned_x(a), self.turned_x(b));
                [x.min(y).max(wlo), x.max(y).min(whi)]
            })
            .collect();
        super::union_length(iv) / (whi - wlo)
    }
}

/// `hitex gen grating`: writes the OBJ; returns the exact head-on coverage over the plates'
/// common projection.
pub fn write(g: &Grating, out: &std::path::Path) -> crate::error::Result<f64> {
    if g.plates == 0 || g.plates > 1024 {
        crate::bail_input!("{} plates: use 1..=1024", g.plates);
    }
    if !(g.width.is_finite() && g.width >= 0.01 && g.width <= g.side / 2.0) {
        crate::bail_input!(
            "strip width {}: use 0.01..={} (half the side)",
            g.width,
            g.side / 2.0
        );
    }
    if !(g.turn_deg.is_finite() && g.turn_deg.abs() <= 80.0) {
        crate::bail_input!("turn {}°: use −80..=80", g.turn_deg);
    }
    if !(g.shift.is_finite() && g.shift.abs() <= 4.0) {
        crate::bail_input!("shift {}: use −4..=4 strip widths per plate", g.shift);
    }
    crate::output::write_atomic(out, g.obj().as_bytes())?;
    Ok(g.coverage(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_plates_cover_what_one_covers() {
        for w in [0.3, 0.7, 1.3, 2.06, 3.5] {
            let one = Grating::new(1, w).coverage(1.0);
            assert!((one - 0.5).abs() < 0.02, "w {w}: one plate {one}");
            for n in [2, 8, 16] {
                let g = Grating::new(n, w);
                assert_eq!(g.coverage(1.0), one, "w {w} n {n}");
                // Turned in place, the strips stay over each other.
                let t = Grating {
                    turn_deg: 40.0,
                    ..g
                };
                assert!((t.coverage(1.0) - one).abs() < 0.02, "w {w} n {n} turned");
            }
        }
    }

    #[test]
    fn shifted_plates_cover_their_union() {
        // Strips [i·s·w, w + i·s·w) mod 2w: the union is (1 + (n − 1)·s)/2 of the period, at most 1.
        for (n, s) in [(2u32, 0.05), (8, 0.05), (16, 0.05), (2, 0.25), (8, 0.25)] {
            let g = Grating {
                shift: s,
                ..Grating::new(n, 1.3)
            };
            let want = ((1.0 + (n - 1) as f64 * s) / 2.0).min(1.0);
            let got = g.coverage(2.0);
            assert!((got - want).abs() < 0.02, "n {n} s {s}: {got} vs {want}");
        }
    }

    #[test]
    fn the_mesh_is_the_strips() {
        let g = Grating::new(3, 2.06);
        let m = g.mesh();
        let strips: usize = (0..3).map(|i| g.strips(i).len()).sum();
        assert_eq!(m.triangles.len(), 2 * strips);
        // Two triangles per strip of area w × side (less the clipped ends).
        let area: f64 = (0..3)
            .flat_map(|i| g.strips(i))
            .map(|[a, b]| (b - a) * g.side)
            .sum();
        assert!((area / (3.0 * g.side * g.side) - g.coverage(0.0)).abs() < 1e-9);
    }
}
