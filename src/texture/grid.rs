//! The voxel grid and the conversion of a mesh into grid space.
//!
//! Grid space measures positions in voxels from the grid origin. The conversion happens in f64 on
//! the CPU, and the GPU receives each vertex as an integer cell plus an f32 fraction in [0, 1):
//! differences of nearby vertices are then exact in their integer part, so precision does not
//! depend on where the mesh sits in the world. The CPU mirror uses the very same `cell + frac`
//! values in f64, so both sides test the same triangles.

use crate::error::Result;
use crate::texture::mesh::Mesh;

/// Voxels per brick edge. 8 keeps the dense brick index small (one u32 per 512 voxels: 8 MiB at
/// 1024³ instead of 64 MiB for B = 4) while one brick's occupancy is still only 64 bytes.
pub const BRICK: u32 = 8;
/// Voxels per brick.
pub const BRICK_VOXELS: u32 = BRICK * BRICK * BRICK;
/// u32 words of one brick's occupancy mask.
pub const BRICK_WORDS: u32 = BRICK_VOXELS / 32;
/// Largest `--resolution` accepted before any device limit is consulted.
pub const MAX_RESOLUTION: u32 = 4096;
/// Grid coordinates beyond this are refused: the GPU's i32 cell and f32 offsets stay exact.
const MAX_GRID_COORD: f64 = (1u32 << 24) as f64;

#[derive(Clone, Copy, Debug, PartialEq)]
/// A regular grid: origin, voxel size h, dims (DESIGN step 2).
pub struct Grid {
    /// World position of the corner of voxel (0,0,0).
    pub origin: [f64; 3],
    /// Voxel edge length at level 0.
    pub h: f64,
    /// Level-0 voxels per axis.
    pub dims: [u32; 3],
}

impl Grid {
    /// The default grid (DESIGN "Grid"): h = longest bbox side / n, origin = bbox min − h/2 so faces
    /// on the bounding-box planes fall mid-voxel at every level, dims rounded up to whole bricks.
    pub fn fit(lo: [f64; 3], hi: [f64; 3], n: u32) -> Result<Self> {
        check_resolution(n)?;
        let size = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
        let longest = size[0].max(size[1]).max(size[2]);
        if longest.is_nan() || longest < 0.0 || !longest.is_finite() {
            crate::bail_input!("the mesh's bounding box is not finite, so no grid can be fitted");
        }
        // All vertices in one point (only degenerate faces): any voxel size gives an empty pyramid.
        let h = if longest > 0.0 {
            longest / n as f64
        } else {
            1.0 / n as f64
        };
        if h.is_nan() || h <= 0.0 || !h.is_finite() {
            crate::bail_input!(
                "the mesh extent {longest} gives no usable voxel size at resolution {n}"
            );
        }
        let origin = [lo[0] - h / 2.0, lo[1] - h / 2.0, lo[2] - h / 2.0];
        let mut dims = [0u32; 3];
        for a in 0..3 {
            let need = ((size[a] / h) + 1.0).ceil().max(1.0) as u32;
            dims[a] = need.div_ceil(BRICK) * BRICK;
        }
        Ok(Self { origin, h, dims })
    }

    /// An explicit grid, as tests use.
    pub fn explicit(origin: [f64; 3], h: f64, dims: [u32; 3]) -> Result<Self> {
        if h.is_nan() || h <= 0.0 || !h.is_finite() || origin.iter().any(|o| !o.is_finite()) {
            crate::bail_input!("an explicit grid needs a finite origin and a positive voxel size");
        }
        if dims.iter().any(|&d| d == 0 || d > MAX_RESOLUTION * 2) {
            crate::bail_input!(
                "grid dims {dims:?} must each lie in 1..={}",
                MAX_RESOLUTION * 2
            );
        }
        Ok(Self { origin, h, dims })
    }

    /// Bricks per axis.
    pub fn brick_dims(&self) -> [u32; 3] {
        self.dims.map(|d| d.div_ceil(BRICK))
    }

    /// Bricks in all.
    pub fn brick_count(&self) -> u64 {
        self.brick_dims().iter().map(|&d| d as u64).product()
    }

    /// Voxels in all.
    pub fn voxel_count(&self) -> u64 {
        self.dims.iter().map(|&d| d as u64).product()
    }

    /// The grid of level k: same origin, voxel 2^k·h, dims halved k times, rounding up.
    pub fn level(&self, k: u32) -> Self {
        let dims = self.dims.map(|d| d.div_ceil(1 << k).max(1));
        Self {
            origin: self.origin,
            h: self.h * (1u64 << k) as f64,
            dims,
        }
    }
}

/// A resolution in 1..=MAX_RESOLUTION, else `Error::Resolution`.
pub fn check_resolution(n: u32) -> Result<()> {
    if n == 0 || n > MAX_RESOLUTION {
        return Err(crate::error::Error::Resolution {
            n,
            max: MAX_RESOLUTION,
        });
    }
    Ok(())
}

/// A vertex as the GPU receives it: position in voxels = cell + frac, frac in [0, 1).
/// Shared with WGSL (`shaders/common.wgsl`, `GridVertex`); a test checks the layouts agree.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GridVertex {
    /// xyz: the integer cell.
    pub cell: [i32; 4],
    /// xyz: the f32 fraction in [0, 1).
    pub frac: [f32; 4],
}

impl GridVertex {
    fn from_grid_space(g: [f64; 3]) -> Self {
        let mut v = GridVertex::default();
        for (a, &ga) in g.iter().enumerate() {
            let mut c = ga.floor();
            let mut f = (ga - c) as f32;
            // Rounding to f32 may carry a fraction just below 1 up to 1.0.
            if f >= 1.0 {
                f = 0.0;
                c += 1.0;
            }
            v.cell[a] = c as i32;
            v.frac[a] = f;
        }
        v
    }

    /// The exact position the GPU sees, in f64 (the mirror's input).
    pub fn position(&self) -> [f64; 3] {
        [0, 1, 2].map(|a| self.cell[a] as f64 + self.frac[a] as f64)
    }
}

/// A mesh in grid space, degenerate triangles dropped.
#[derive(Clone, Debug)]
pub struct GridMesh {
    /// The grid.
    pub grid: Grid,
    /// Grid-space vertices.
    pub vertices: Vec<GridVertex>,
    /// Triangles (degenerate ones dropped).
    pub triangles: Vec<[u32; 3]>,
    /// Albedo per triangle.
    pub face_albedo: Vec<[f32; 3]>,
    /// Triangles the mesh had before degenerate ones were dropped.
    pub input_triangles: usize,
    /// Triangles whose edge cross product is exactly zero on the GPU's vertices.
    pub degenerate: usize,
}

impl GridMesh {
    /// Converts `mesh` into grid space on the default grid of resolution `n`.
    pub fn fit(mesh: &Mesh, n: u32) -> Result<Self> {
        mesh.validate()?;
        let Some((lo, hi)) = mesh.bbox() else {
            crate::bail_input!("{}: the mesh has no triangles", mesh.name)
        };
        let grid = Grid::fit(lo, hi, n).map_err(|e| anyhow::anyhow!("{}: {e}", mesh.name))?;
        Self::new(mesh, grid)
    }

    /// Converts `mesh` into grid space on an explicit grid.
    pub fn new(mesh: &Mesh, grid: Grid) -> Result<Self> {
        mesh.validate()?;
        let inv = 1.0 / grid.h;
        let mut vertices = Vec::with_capacity(mesh.positions.len());
        for (i, p) in mesh.positions.iter().enumerate() {
            let g = [0, 1, 2].map(|a| (p[a] - grid.origin[a]) * inv);
            if g.iter().any(|c| !c.is_finite() || c.abs() > MAX_GRID_COORD) {
                crate::bail_input!(
                    "{}: vertex {} lies {:.3e} voxels from the grid, too far to voxelize",
                    mesh.name,
                    i + 1,
                    g.iter().fold(0.0f64, |m, c| m.max(c.abs()))
                );
            }
            vertices.push(GridVertex::from_grid_space(g));
        }
        let mut triangles = Vec::with_capacity(mesh.triangles.len());
        let mut face_albedo = Vec::with_capacity(mesh.triangles.len());
        let mut degenerate = 0;
        for (t, a) in mesh.triangles.iter().zip(&mesh.face_albedo) {
            let p = t.map(|i| vertices[i as usize].position());
            if is_degenerate(p) {
                degenerate += 1;
            } else {
                triangles.push(*t);
                face_albedo.push(*a);
            }
        }
        let (triangles, face_albedo) = spatial_order(&vertices, triangles, face_albedo);
        Ok(Self {
            grid,
            vertices,
            triangles,
            face_albedo,
            input_triangles: mesh.triangles.len(),
            degenerate,
        })
    }

    /// Triangle `t`'s vertices in grid space, f64.
    pub fn triangle(&self, t: usize) -> [[f64; 3]; 3] {
        self.triangles[t].map(|i| self.vertices[i as usize].position())
    }
}

/// The triangles (and their albedo) in Morton order of their centroids' voxels, ties in input
/// order. Nothing the build computes depends on the order (its sums are integer, its coverage a
/// union, its slab a min/max), but the GPU passes take the overlaps in triangle order, and
/// neighbouring triangles then touch neighbouring voxels: the bunny at 512 builds ~8 % faster
/// than in its file's order.
fn spatial_order(
    vertices: &[GridVertex],
    triangles: Vec<[u32; 3]>,
    face_albedo: Vec<[f32; 3]>,
) -> (Vec<[u32; 3]>, Vec<[f32; 3]>) {
    use rayon::prelude::*;
    let morton = |t: &[u32; 3]| -> u64 {
        let p = t.map(|i| vertices[i as usize].position());
        let mut key = 0u64;
        for a in 0..3 {
            let c = ((p[0][a] + p[1][a] + p[2][a]) / 3.0).clamp(0.0, MORTON_MAX) as u64;
            for b in 0..MORTON_BITS {
                key |= ((c >> b) & 1) << (3 * b + a as u32);
            }
        }
        key
    };
    let mut order: Vec<(u64, u32)> = triangles
        .par_iter()
        .enumerate()
        .map(|(i, t)| (morton(t), i as u32))
        .collect();
    order.par_sort_unstable();
    let tris = order.iter().map(|&(_, i)| triangles[i as usize]).collect();
    let albedo = order
        .iter()
        .map(|&(_, i)| face_albedo[i as usize])
        .collect();
    (tris, albedo)
}

/// Bits per axis of the Morton key (grids of up to 2^21 voxels a side).
const MORTON_BITS: u32 = 21;
const MORTON_MAX: f64 = ((1u64 << MORTON_BITS) - 1) as f64;

/// Edge cross product exactly zero in f64 (DESIGN step 1).
pub fn is_degenerate(p: [[f64; 3]; 3]) -> bool {
    let e0 = sub(p[1], p[0]);
    let e1 = sub(p[2], p[0]);
    cross(e0, e1) == [0.0; 3]
}

/// a − b.
pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// a × b.
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// a · b.
pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_puts_bbox_planes_mid_voxel_and_rounds_to_bricks() {
        let g = Grid::fit([1.0, 2.0, 3.0], [11.0, 7.0, 4.0], 10).unwrap();
        assert_eq!(g.h, 1.0);
        assert_eq!(g.origin, [0.5, 1.5, 2.5]);
        // 10 + 1 voxels → 16; 5 + 1 → 8; 1 + 1 → 8
        assert_eq!(g.dims, [16, 8, 8]);
        assert_eq!(g.level(1).dims, [8, 4, 4]);
        assert_eq!(g.level(4).dims, [1, 1, 1]);
    }

    #[test]
    fn grid_vertex_is_exact_far_from_the_origin() {
        // 447 km away, 0.1 mm detail: f64 keeps it, and cell + frac carries it to the GPU.
        let v = GridVertex::from_grid_space([447_000.000_1 / 0.01, 0.5, -3.25]);
        assert_eq!(v.cell[0], 44_700_000);
        assert!((v.frac[0] as f64 - 0.01).abs() < 1e-6);
        assert_eq!((v.cell[2], v.frac[2]), (-4, 0.75));
        let r = GridVertex::from_grid_space([2.0 - 1e-12, 0.0, 0.0]);
        assert!(r.frac[0] < 1.0 && r.position()[0] <= 2.0);
    }

    #[test]
    fn degenerate_is_exact_zero_cross_product() {
        assert!(is_degenerate([[0.0; 3], [1.0, 1.0, 1.0], [2.0, 2.0, 2.0]]));
        assert!(is_degenerate([[1.0; 3], [1.0; 3], [0.0, 5.0, 1.0]]));
        assert!(!is_degenerate([
            [0.0; 3],
            [1.0, 0.0, 0.0],
            [0.5, 1e-300, 0.0]
        ]));
    }

    #[test]
    fn bad_resolutions_and_flat_meshes_are_errors() {
        assert!(check_resolution(0).is_err());
        assert!(check_resolution(MAX_RESOLUTION + 1).is_err());
        assert!(Grid::fit([1.0; 3], [1.0; 3], 64).is_ok_and(|g| g.h > 0.0));
        assert!(Grid::fit([0.0; 3], [f64::INFINITY, 0.0, 0.0], 64).is_err());
    }
}
