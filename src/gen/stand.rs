//! A stand of thin vertical cylinders (issue "Foliage-accurate aggregates"): culms thinner than a
//! voxel (diameters 0.1–0.5) at random places, seen from the side — partial coverage that is
//! neither one sheet nor a fog: each culm is a sliver of its voxel's cross-section, repeated along
//! the beam by culms at random depths. Built at `--resolution 128` (the grid box [0, 128]³, one
//! unit a voxel). The truth is exact: the union of the culms' projections along z (each an
//! octagonal prism, its projection the span of its vertices).

use crate::gen::rng::SplitMix64;
use crate::texture::mesh::Mesh;

/// Sides of each culm's prism.
const SIDES: u32 = 8;

/// A stand's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stand {
    /// Number of culms.
    pub count: u32,
    /// Random seed.
    pub seed: u64,
    /// Culm diameters are uniform in [lo, hi] (units = voxels at resolution 128).
    pub diameter: [f64; 2],
}

/// One culm: centre (x, z), radius, the angle of its first vertex.
#[derive(Clone, Copy, Debug)]
struct Culm {
    x: f64,
    z: f64,
    r: f64,
    phase: f64,
}

/// Where the culms stand (x, z ∈ [8, 120]) and how high they reach (y ∈ [4, 124]).
pub const FOOTPRINT: [f64; 2] = [8.0, 120.0];
/// The culms' foot and top.
pub const HEIGHT: [f64; 2] = [4.0, 124.0];
/// The grid box's side the stand is built for (one unit a voxel).
pub const SIDE: f64 = 128.0;

impl Stand {
    /// `count` culms of diameters 0.1–0.5.
    pub fn new(count: u32, seed: u64) -> Self {
        Self {
            count,
            seed,
            diameter: [0.1, 0.5],
        }
    }

    fn culms(&self) -> Vec<Culm> {
        let mut rng = SplitMix64(self.seed ^ 0x73_7461_6e64);
        let [lo, hi] = FOOTPRINT;
        (0..self.count)
            .map(|_| Culm {
                x: rng.range(lo, hi),
                z: rng.range(lo, hi),
                r: 0.5 * rng.range(self.diameter[0], self.diameter[1]),
                phase: rng.range(0.0, std::f64::consts::TAU),
            })
            .collect()
    }

    fn angle(c: &Culm, k: u32) -> f64 {
        c.phase + std::f64::consts::TAU * k as f64 / SIDES as f64
    }

    /// The triangles: each culm an open octagonal prism, two triangles a side.
    pub fn mesh(&self) -> Mesh {
        let mut p = Vec::new();
        let mut tris = Vec::new();
        for c in self.culms() {
            let base = p.len() as u32;
            for k in 0..SIDES {
                let a = Self::angle(&c, k);
                let (x, z) = (c.x + c.r * a.cos(), c.z + c.r * a.sin());
                p.push([x, HEIGHT[0], z]);
                p.push([x, HEIGHT[1], z]);
            }
            for k in 0..SIDES {
                let (i, j) = (base + 2 * k, base + 2 * ((k + 1) % SIDES));
                tris.push([i, j, j + 1]);
                tris.push([i, j + 1, i + 1]);
            }
        }
        Mesh::from_triangles("stand", p, tris)
    }

    /// The mesh as OBJ text (fixed formatting: the same bytes on every machine).
    pub fn obj(&self) -> String {
        let header = format!(
            "hitex stand: {} vertical culms, diameters {}–{}, seed {}",
            self.count, self.diameter[0], self.diameter[1], self.seed
        );
        super::obj_text(&header, &self.mesh())
    }

    /// The exact coverage seen along z over x ∈ [wlo, whi] (y between the feet and the tops):
    /// the length of the union of the culms' projected spans there, over the window's.
    pub fn coverage_over(&self, wlo: f64, whi: f64) -> f64 {
        let iv: Vec<[f64; 2]> = self
            .culms()
            .iter()
            .map(|c| {
                let xs = (0..SIDES).map(|k| c.x + c.r * Self::angle(c, k).cos());
                let lo = xs.clone().fold(f64::INFINITY, f64::min);
                let hi = xs.fold(f64::NEG_INFINITY, f64::max);
                [lo.max(wlo), hi.min(whi)]
            })
            .collect();
        super::union_length(iv) / (whi - wlo)
    }
}

/// `hitex gen stand`: writes the OBJ; returns the exact coverage seen along z over the footprint.
pub fn write(s: &Stand, out: &std::path::Path) -> crate::error::Result<f64> {
    if s.count == 0 || s.count > 1 << 20 {
        crate::bail_input!("{} culms: use 1..=1048576", s.count);
    }
    crate::output::write_atomic(out, s.obj().as_bytes())?;
    Ok(s.coverage_over(FOOTPRINT[0], FOOTPRINT[1]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coverage_is_the_union_of_the_spans() {
        // Sparse: nearly the sum of the spans (mean width ≈ 0.3·0.96); dense: 1 − e^(−density).
        let one = Stand::new(1, 3);
        let c = one.culms()[0];
        let w = one.coverage_over(FOOTPRINT[0], FOOTPRINT[1]) * (FOOTPRINT[1] - FOOTPRINT[0]);
        assert!(
            w > 2.0 * c.r * 0.92 && w <= 2.0 * c.r + 1e-12,
            "{w} vs {}",
            2.0 * c.r
        );
        for n in [150u32, 420] {
            let s = Stand::new(n, 1);
            let got = s.coverage_over(FOOTPRINT[0], FOOTPRINT[1]);
            let density = n as f64 * 0.3 * 0.96 / (FOOTPRINT[1] - FOOTPRINT[0]);
            let want = 1.0 - (-density).exp();
            assert!((got - want).abs() < 0.06, "{n}: {got} vs {want}");
            assert!((0.3..=0.7).contains(&got), "{n}: {got}");
        }
    }
}
