//! Which bricks a triangle's voxel range covers: the triangle×brick pairs the voxelizer and the
//! payload pass walk. Shared by the GPU stages (to size their buffers) and the mirrors.

use crate::texture::grid::{GridMesh, GridVertex, BRICK};

/// Voxels whose closed box can touch the triangle: [min cell − 1, max cell], clamped to the grid
/// (the same integer rule as `triangle_voxel_range` in the shader). None when it misses the grid.
pub fn triangle_voxel_range(v: [&GridVertex; 3], dims: [u32; 3]) -> Option<([i64; 3], [i64; 3])> {
    let mut lo = [0i64; 3];
    let mut hi = [0i64; 3];
    for a in 0..3 {
        let c = v.map(|g| g.cell[a] as i64);
        lo[a] = (c[0].min(c[1]).min(c[2]) - 1).max(0);
        hi[a] = c[0].max(c[1]).max(c[2]).min(dims[a] as i64 - 1);
        if lo[a] > hi[a] {
            return None;
        }
    }
    Some((lo, hi))
}

/// Triangle×brick pairs the GPU gives this triangle (mirror of `count_pairs`).
pub fn pair_count(v: [&GridVertex; 3], dims: [u32; 3]) -> u64 {
    let b = BRICK as i64;
    triangle_voxel_range(v, dims)
        .map(|(lo, hi)| (0..3).map(|a| (hi[a] / b - lo[a] / b + 1) as u64).product())
        .unwrap_or(0)
}

/// Triangle `t`'s grid vertices.
pub fn verts(m: &GridMesh, t: usize) -> [&GridVertex; 3] {
    m.triangles[t].map(|i| &m.vertices[i as usize])
}

/// Pairs per triangle, for the whole mesh.
pub fn pair_counts(m: &GridMesh) -> Vec<u64> {
    (0..m.triangles.len())
        .map(|t| pair_count(verts(m, t), m.grid.dims))
        .collect()
}
