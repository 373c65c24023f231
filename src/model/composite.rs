//! The compositing model: how the transmittance of a beam combines over the voxels it crosses.
//! This is the CPU mirror the cone-march shader implements; the beam measurement uses it.
//!
//! Each step of a digitized line crosses one voxel face, of axis a, and composites the voxel
//! entered with its density along a: ρ, the fraction of the voxel's cross-section covered, and M,
//! the 4×4 mask of where.
//!
//! - **Exponential** (independent voxels, what Kajiya's texels and voxel cone tracers assume):
//!   T ← T·(1 − ρ). Right for a fog of specks, wrong for stacked occluders: eight plates each
//!   covering the same half of the beam transmit ½, not ½⁸.
//! - **Correlated** (ours): the beam carries its transmittance per cell of the 4×4 mask. A voxel
//!   closes the cells its mask marks full, and in the cells it only touches it blocks the fill p
//!   that ρ leaves after the full cells, spread evenly. A voxel with full cells holds a surface
//!   edge: its partial cells are one side of a surface that continues in a neighbour, so in a cell
//!   an edge has touched all partial fills add up (two halves close it); in other cells (specks)
//!   they combine independently, Π(1 − p). T = mean over the cells.
//!   Occluders covering the same part of the beam (the plates) block the same cells once;
//!   occluders in different parts (a tilted wall split over two voxels) close different cells and
//!   add up; specks far smaller than a cell touch cells at random and combine independently, so a
//!   fog stays as good as exponential.
//!
//! The beams here are axis-aligned and cross each voxel over one voxel's length. The cone march's
//! rays cross a voxel over a path of ℓ voxels (up to √3) and meet 1 − (1 − x)^ℓ of each partial
//! coverage x (`thinned` in `shaders/cone_march.wgsl`): the rays visiting a voxel cover up to √3
//! of its face on a diagonal, and each meeting all of x over-covered by that factor.

use crate::texture::format::{partial_fill, Voxel};

/// Edge fills summing to at least this close their cell, in the reduction and along a beam: the
/// fills are per-voxel means of ρ quantized in 1/255 steps, so sides that meet fall a little short.
/// The shaders take it from the generated prelude.
pub const EDGE_CLOSE: f64 = 0.97;
/// Edge fills summing past this along a beam overlap too much to be the sides of one surface (the
/// fills are per-voxel means, so sides that meet can sum past 1): they then combine independently.
pub const EDGE_OVERLAP: f64 = 1.9;

/// How a beam composites the voxels it crosses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Model {
    /// Independent voxels, T ← T·(1 − ρ): the voxel-cone-tracing ablation.
    Exponential,
    /// The beam's per-cell transmittance over the coverage masks (the default).
    #[default]
    Correlated,
}

/// The transmittance state of one beam.
#[derive(Clone, Debug)]
pub struct BeamState {
    /// The compositing model.
    pub model: Model,
    exp: f64,
    /// Per cell: closed by a full cell.
    closed: u32,
    /// Per cell: a surface edge left it partly filled.
    edge: u32,
    /// Per cell: the product of (1 − partial fill) (independent occluders)…
    cells: [f64; 16],
    /// …and the sum of the partial fills (the sides of a surface edge).
    sums: [f64; 16],
}

impl BeamState {
    /// A beam not yet attenuated.
    pub fn new(model: Model) -> Self {
        Self {
            model,
            exp: 1.0,
            closed: 0,
            edge: 0,
            cells: [1.0; 16],
            sums: [0.0; 16],
        }
    }

    /// Composites a voxel with density `rho` and mask `mask` (touched | full << 16) along the
    /// beam's axis.
    pub fn add(&mut self, rho: f64, mask: u32) {
        match self.model {
            Model::Exponential => self.exp *= 1.0 - rho,
            Model::Correlated => {
                if rho <= 0.0 {
                    return;
                }
                let full = mask >> 16;
                let partial = (mask & 0xffff) & !full;
                let p = partial_fill(rho, mask);
                self.closed |= full;
                if full != 0 {
                    self.edge |= partial;
                }
                for c in 0..16 {
                    if partial & (1 << c) != 0 {
                        self.cells[c] *= 1.0 - p;
                        self.sums[c] += p;
                    }
                }
            }
        }
    }

    /// Composites voxel `v` crossed along `axis`.
    pub fn add_voxel(&mut self, v: &Voxel, axis: usize) {
        self.add(v.rho[axis], v.mask[axis]);
    }

    /// The beam's mean transmittance.
    pub fn transmittance(&self) -> f64 {
        match self.model {
            Model::Exponential => self.exp,
            Model::Correlated => {
                let t: f64 = (0..16)
                    .map(|c| {
                        if self.closed & (1 << c) != 0 {
                            0.0
                        } else if self.edge & (1 << c) != 0 && self.sums[c] <= EDGE_OVERLAP {
                            // The sides of a surface edge: they add up, and close the cell when
                            // they (nearly) meet; fills summing well past 1 overlap instead, and
                            // combine independently below.
                            let s = self.sums[c];
                            if s >= EDGE_CLOSE {
                                0.0
                            } else {
                                1.0 - s
                            }
                        } else {
                            self.cells[c]
                        }
                    })
                    .sum();
                t / 16.0
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FULL: u32 = 0xffff_ffff;

    #[test]
    fn plates_on_the_same_half_transmit_half() {
        let half = 0x3333 | (0x3333 << 16); // columns 0-1 of every row, fully covered
        let mut c = BeamState::new(Model::Correlated);
        let mut e = BeamState::new(Model::Exponential);
        for _ in 0..8 {
            c.add(0.5, half);
            e.add(0.5, half);
        }
        assert!((c.transmittance() - 0.5).abs() < 1e-12);
        assert!((e.transmittance() - 0.5f64.powi(8)).abs() < 1e-12);
    }

    #[test]
    fn a_surface_split_over_two_voxels_closes_the_beam() {
        // Rows 0-1 full and row 2 half in one voxel; the other half of row 2 and row 3 in the
        // next: the two halves of row 2 close it.
        let a = 0x0fff | (0x00ff << 16);
        let b = 0xff00 | (0xf000 << 16);
        let mut c = BeamState::new(Model::Correlated);
        c.add(10.0 / 16.0, a);
        c.add(6.0 / 16.0, b);
        assert!(c.transmittance().abs() < 1e-12);
        // Specks (no full cell) combine independently.
        let mut s = BeamState::new(Model::Correlated);
        s.add(2.0 / 16.0, 0x0f00);
        s.add(2.0 / 16.0, 0x0f00);
        assert!((s.transmittance() - (12.0 + 4.0 * 0.25) / 16.0).abs() < 1e-12);
    }

    #[test]
    fn one_voxel_transmits_one_minus_rho() {
        for (rho, m) in [
            (0.3, 0x00ff | (0x000f << 16)),
            (0.125, 0x8421),
            (0.9375, FULL & !(1 << 20)),
        ] {
            let mut c = BeamState::new(Model::Correlated);
            c.add(rho, m);
            assert!(
                (c.transmittance() - (1.0 - rho)).abs() < 1e-12,
                "{rho} {m:x}"
            );
        }
    }

    #[test]
    fn a_full_voxel_is_opaque_in_both_models() {
        for m in [Model::Exponential, Model::Correlated] {
            let mut s = BeamState::new(m);
            s.add(1.0, FULL);
            assert_eq!(s.transmittance(), 0.0);
        }
    }
}
