//! A resolution that fits the device, chosen by counting (`texture::footprint`) rather than
//! guessing: a probe voxelizes at a candidate resolution and counts what every level will hold,
//! so `auto` can lower itself to the largest resolution that builds and renders, and an explicit
//! one that does not fit is refused before any payload work with that resolution named.

use crate::build::pipelines::Pipelines;
use crate::error::{Error, Result};
use crate::gpu::context::{GpuContext, Profiler};
use crate::texture::footprint::Footprint;
use crate::texture::grid::GridMesh;
use crate::texture::mesh::Mesh;

/// Whether an error says the grid is too large for this device (so a smaller one may fit).
pub fn is_too_large(e: &Error) -> bool {
    matches!(e, Error::DoesNotFit { .. } | Error::GridTooLarge(_))
}

/// Counts the pyramid of `mesh` at resolution `n`: fit, voxelize, count (no payload work).
pub fn probe(ctx: &GpuContext, pipes: &Pipelines, mesh: &Mesh, n: u32) -> Result<Footprint> {
    let gm = GridMesh::fit(mesh, n)?;
    let stride =
        crate::texture::format::stride(crate::texture::pyramid::triangle_albedo(&gm).is_some());
    let mut prof = Profiler::new(ctx, 0);
    let vox = crate::build::voxelize::occupancy(ctx, pipes, &gm, &mut prof)?;
    let pool = vox.level.download_pool(ctx)?;
    Ok(Footprint::of(&pool, stride))
}

/// `bytes` over `limit`, expressed over `to`.
fn scaled(bytes: u64, limit: u64, to: u64) -> u64 {
    (bytes as f64 / limit.max(1) as f64 * to as f64).min(u64::MAX as f64 / 2.0) as u64
}

/// The largest resolution below `n` (which does not fit) whose pyramid fits `ctx`, found by
/// counting: the brick index's bound from the grid alone, a first guess from how the failing
/// array grows (as n², surfaces), then bisection between a resolution that fits and one that
/// does not. The failing array of `n` needed `bytes` of its `limit`. None when not even
/// resolution 8 fits.
pub fn largest_fitting(
    ctx: &GpuContext,
    pipes: &Pipelines,
    mesh: &Mesh,
    n: u32,
    bytes: u64,
    limit: u64,
) -> Result<Option<u32>> {
    // Each probe answers Ok, or by how much the failing array grew past its limit (as bytes
    // over a limit of `limit`, so one guess serves every array).
    let unit = 1u64 << 32;
    let fits = |m: u32| -> Result<std::result::Result<(), u64>> {
        match probe(ctx, pipes, mesh, m) {
            Ok(f) => Ok(f
                .over(ctx)
                .map_or(Ok(()), |(_, b, l)| Err(scaled(b, l, unit)))),
            Err(Error::DoesNotFit {
                bytes, limit: l, ..
            }) => Ok(Err(scaled(bytes, l, unit))),
            Err(e) if is_too_large(&e) => Ok(Err(u64::MAX)),
            Err(e) => Err(e),
        }
    };
    let guess = |m: u32, b: u64| -> u32 {
        let g = (m as f64 * (unit as f64 / b as f64).sqrt() * 0.99).floor() as u32;
        g.clamp(1, m.saturating_sub(1).max(1))
    };
    // The brick index depends on the grid alone: its bound needs no voxelizing.
    let (mut hi, mut lo) = (n, guess(n, scaled(bytes, limit, unit)));
    if let Some((blo, bhi)) = mesh.bbox() {
        let index_fits = |m: u32| -> Result<bool> {
            let g = crate::texture::grid::Grid::fit(blo, bhi, m)?;
            Ok(crate::texture::footprint::index_bytes(g) <= ctx.max_binding())
        };
        if !index_fits(n)? {
            let (mut a, mut b) = (1u32, n);
            if !index_fits(a)? {
                return Ok(None);
            }
            while b - a > 1 {
                let mid = a + (b - a) / 2;
                if index_fits(mid)? {
                    a = mid;
                } else {
                    b = mid;
                }
            }
            (hi, lo) = (a + 1, a);
        }
    }
    // Down until something fits.
    loop {
        if lo < 8 {
            return Ok(None);
        }
        match fits(lo)? {
            Ok(()) => break,
            Err(b) => {
                hi = lo;
                lo = if b == u64::MAX { lo / 2 } else { guess(lo, b) };
            }
        }
    }
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        match fits(mid)? {
            Ok(()) => lo = mid,
            Err(_) => hi = mid,
        }
    }
    Ok(Some(lo))
}

/// A pyramid built at a resolution that fits the device.
pub struct Fitted {
    /// The pyramid, resident on the GPU.
    pub pyramid: crate::texture::pyramid::GpuPyramid,
    /// The mesh in the grid it was built on.
    pub mesh: GridMesh,
    /// The resolution it was built at.
    pub resolution: u32,
    /// When `n` did not fit and a lower resolution was taken: why ("{n} would suit, but …").
    pub lowered: Option<String>,
}

/// Builds the pyramid of `mesh` at resolution `n` where it fits the device. Where it does not
/// (counted before any payload work), `lower` takes the largest resolution below `n` that fits
/// (what `auto` does) and otherwise fails with `Error::DoesNotFit` naming that resolution.
pub fn build_fitting(
    ctx: &GpuContext,
    pipes: &Pipelines,
    mesh: &Mesh,
    n: u32,
    lower: bool,
) -> Result<Fitted> {
    let gm = GridMesh::fit(mesh, n)?;
    let e = match crate::texture::pyramid::build(ctx, pipes, &gm) {
        Ok(pyramid) => {
            return Ok(Fitted {
                pyramid,
                mesh: gm,
                resolution: n,
                lowered: None,
            })
        }
        Err(e) => with_largest(ctx, pipes, mesh, n, e),
    };
    match e {
        Error::DoesNotFit {
            what,
            bytes,
            limit,
            largest: Some(Some(m)),
            ..
        } if lower => {
            let gm = GridMesh::fit(mesh, m)?;
            let pyramid = crate::texture::pyramid::build(ctx, pipes, &gm)?;
            Ok(Fitted {
                pyramid,
                mesh: gm,
                resolution: m,
                lowered: Some(format!(
                    "{n} would suit, but there {what} would need {}, over this device's {}; \
                     {m} is the largest resolution that fits",
                    crate::error::size(bytes, true),
                    crate::error::size(limit, false)
                )),
            })
        }
        e => Err(e),
    }
}

/// `e` as the caller of a build at resolution `n` of `mesh` should see it: a `DoesNotFit` from
/// the build gets the resolution and the largest that fits (searched here); any other error
/// passes unchanged.
pub fn with_largest(ctx: &GpuContext, pipes: &Pipelines, mesh: &Mesh, n: u32, e: Error) -> Error {
    let Error::DoesNotFit {
        what,
        bytes,
        limit,
        resolution: None,
        ..
    } = e
    else {
        return e;
    };
    match largest_fitting(ctx, pipes, mesh, n, bytes, limit) {
        Ok(largest) => Error::DoesNotFit {
            what,
            bytes,
            limit,
            resolution: Some(n),
            largest: Some(largest),
        },
        Err(e) => e,
    }
}
