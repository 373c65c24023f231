//! The compositing model: how the transmittance of a beam combines over the voxels it crosses.
//! This is the CPU mirror the cone-march shader implements; the beam measurement uses it.
//!
//! Each step of a digitized line crosses one voxel and composites it with its coverage along an
//! axis a: ρ, the fraction of the voxel's cross-section covered, and M, 32 point samples of that
//! cross-section (two per cell of a 4×4 grid), each set where the voxel's geometry, projected
//! along a, covers it.
//!
//! - **Exponential** (independent voxels, what Kajiya's texels and voxel cone tracers assume):
//!   T ← T·(1 − ρ). Right for a fog of specks, wrong for stacked occluders: eight plates each
//!   covering the same half of the beam transmit ½, not ½⁸.
//! - **Union** (ours): the beam carries the same 32 samples and closes those any voxel covers;
//!   T is the fraction left open. The samples sit where the grid puts them — the same cells, the
//!   same positions, at any depth — so what the samples see is what a ray per sample would see:
//!   plates repeating one partial pattern close the same samples once (T = ½ for the eight
//!   plates), shifted plates close their union, the two halves of a surface split over two
//!   voxels close the whole, and specks at independent places close independent samples, so a
//!   fog stays exponential in expectation. The price is sampling noise: 32 samples per voxel.

use crate::texture::format::Voxel;

/// How a beam composites the voxels it crosses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Model {
    /// Independent voxels, T ← T·(1 − ρ): the voxel-cone-tracing ablation.
    Exponential,
    /// The union of the voxels' coverage samples along the beam (the default).
    #[default]
    Correlated,
}

/// The transmittance state of one beam.
#[derive(Clone, Debug)]
pub struct BeamState {
    /// The compositing model.
    pub model: Model,
    exp: f64,
    /// The samples closed so far.
    closed: u32,
}

impl BeamState {
    /// A beam not yet attenuated.
    pub fn new(model: Model) -> Self {
        Self {
            model,
            exp: 1.0,
            closed: 0,
        }
    }

    /// Composites a voxel with density `rho` and coverage samples `mask` along the beam's axis.
    pub fn add(&mut self, rho: f64, mask: u32) {
        match self.model {
            Model::Exponential => self.exp *= 1.0 - rho,
            Model::Correlated => self.closed |= mask,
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
            Model::Correlated => 1.0 - self.closed.count_ones() as f64 / 32.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plates_on_the_same_half_transmit_half() {
        let half = 0x3333_3333; // columns 0-1 of every row, both samples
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
    fn halves_close_the_beam_and_scattered_samples_add_up() {
        let mut c = BeamState::new(Model::Correlated);
        c.add(0.5, 0x00ff_00ff);
        c.add(0.5, 0xff00_ff00);
        assert_eq!(c.transmittance(), 0.0);
        // Samples at different places: each closes its own.
        let mut s = BeamState::new(Model::Correlated);
        s.add(1.0 / 32.0, 1);
        s.add(1.0 / 32.0, 2);
        s.add(1.0 / 32.0, 2);
        assert!((s.transmittance() - 30.0 / 32.0).abs() < 1e-12);
    }

    #[test]
    fn a_full_voxel_is_opaque_in_both_models() {
        for m in [Model::Exponential, Model::Correlated] {
            let mut s = BeamState::new(m);
            s.add(1.0, u32::MAX);
            assert_eq!(s.transmittance(), 0.0);
        }
    }
}
