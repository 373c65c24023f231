//! What fits the device is counted, not guessed: the footprint from level 0's occupancy equals
//! what the built pyramid holds; `auto` lowers a resolution that does not fit to the largest that
//! does and that pyramid renders; an explicit one fails before any payload work, naming it.
//! The device's binding limit is capped (`GpuContext::set_binding_cap`) and its storage buffers per
//! stage lowered to what one page of payload needs, so small grids exercise it.

use crate::gpu;
use hitex::auto::AutoOr;
use hitex::error::Error;
use hitex::render::camera::Camera;
use hitex::render::cone_march::Renderer;
use hitex::render::march_layout::Settings;
use hitex::render::textures::{BuildOptions, Texture, Textures};
use hitex::texture::fit::{build_fitting, probe};
use hitex::texture::footprint::Footprint;
use std::path::Path;

fn bamboo() -> hitex::texture::mesh::Mesh {
    hitex::texture::mesh::Mesh::load_obj(Path::new("assets/bamboo.obj")).unwrap()
}

/// Restores the shared device's cap and limits when a test ends, also by panic.
struct Cap<'a>(&'a mut hitex::gpu::context::GpuContext, wgpu::Limits);
impl Drop for Cap<'_> {
    fn drop(&mut self) {
        self.0.set_binding_cap(None).unwrap();
        self.0.limits = self.1.clone();
    }
}

fn largest_array(f: &Footprint) -> u64 {
    f.arrays().iter().map(|a| a.1).max().unwrap()
}

#[test]
fn the_footprint_counts_what_the_build_holds() {
    let g = gpu();
    let mesh = bamboo();
    for n in [40, 97] {
        let f = probe(&g.ctx, &g.pipes, &mesh, n).unwrap();
        let gm = hitex::texture::grid::GridMesh::fit(&mesh, n).unwrap();
        let p = hitex::texture::pyramid::build(&g.ctx, &g.pipes, &gm).unwrap();
        assert_eq!(f.levels.len(), p.levels.len(), "n {n}: level count");
        for (k, (c, l)) in f.levels.iter().zip(&p.levels).enumerate() {
            assert_eq!(c.grid, l.grid, "n {n} level {k}: grid");
            assert_eq!(c.bricks, l.bricks as u64, "n {n} level {k}: bricks");
            assert_eq!(c.voxels, l.voxels as u64, "n {n} level {k}: voxels");
            assert_eq!(f.stride, l.stride, "n {n} level {k}: stride");
        }
        let sum = |b: fn(&hitex::build::pool::GpuLevel) -> u64| p.levels.iter().map(b).sum::<u64>();
        let a = f.arrays();
        assert_eq!(a[0].1, sum(|l| l.index_bytes()));
        assert_eq!(a[1].1, sum(|l| l.mask_bytes()));
        assert_eq!(a[4].1, sum(|l| l.payload_bytes()));
    }
}

#[test]
fn auto_lowers_to_the_largest_resolution_that_fits_and_renders_it() {
    let r = Renderer::new(&gpu().ctx).unwrap();
    let mut g = gpu();
    let mesh = bamboo();
    let n = 384;
    let need = largest_array(&probe(&g.ctx, &g.pipes, &mesh, n).unwrap());
    let cap = (need * 6 / 10) & !3;
    let g = &mut *g;
    let pipes = &g.pipes;
    let limits = g.ctx.limits.clone();
    let guard = Cap(&mut g.ctx, limits);
    guard.0.set_binding_cap(Some(cap)).unwrap();
    guard.0.limits.max_storage_buffers_per_shader_stage =
        hitex::gpu::context::STORAGE_BUFFERS_NEEDED;
    assert_eq!(guard.0.max_pages(), 1);
    let ctx = &*guard.0;
    // Explicit: refused before the payload (the footprint's error, not a stage's), naming m.
    let gm = hitex::texture::grid::GridMesh::fit(&mesh, n).unwrap();
    match hitex::texture::pyramid::build(ctx, pipes, &gm) {
        Err(Error::DoesNotFit { what, .. }) => assert!(what.starts_with("the pyramid's"), "{what}"),
        Err(e) => panic!("wrong error: {e}"),
        Ok(_) => panic!("built over the cap"),
    }
    let m = match build_fitting(ctx, pipes, &mesh, n, false) {
        Err(e @ Error::DoesNotFit { .. }) => {
            let Error::DoesNotFit {
                resolution,
                largest,
                ..
            } = &e
            else {
                unreachable!()
            };
            assert_eq!(*resolution, Some(n));
            let msg = e.to_string();
            assert!(msg.contains("the largest resolution that fits is"), "{msg}");
            largest.expect("searched").expect("something fits")
        }
        Err(e) => panic!("wrong error: {e}"),
        Ok(_) => panic!("built over the cap"),
    };
    assert!((n / 2..n).contains(&m), "largest {m}");
    // Exact: m fits, m + 1 does not.
    let fits = |k: u32| match probe(ctx, pipes, &mesh, k) {
        Ok(f) => f.over(ctx).is_none(),
        Err(Error::DoesNotFit { .. }) => false,
        Err(e) => panic!("probe {k}: {e}"),
    };
    assert!(fits(m) && !fits(m + 1), "{m} is not the boundary");
    // Auto: lowered to m, said why, and the scene renders on the capped device.
    let mut s = Textures::single(Texture::from_mesh("bamboo", bamboo()));
    let (lo, hi) = s.world_box();
    // At 512² the camera asks for about 500 voxels, capped at n.
    let cam = Camera::default_for(lo, hi, false, 40.0, 512, 512);
    let opts = BuildOptions {
        resolution: AutoOr::Auto,
        max_resolution: n,
        camera: Some(&cam),
        ..Default::default()
    };
    let reports = s.build(ctx, pipes, &opts).unwrap();
    assert_eq!(reports[0].resolution, Some(m));
    let why = reports[0]
        .lowered
        .as_deref()
        .expect("the lowering is reported");
    assert!(why.contains(&format!("{m} is the largest")), "{why}");
    let scene = s.upload(ctx, &r).unwrap();
    let small = Camera::default_for(lo, hi, false, 40.0, 64, 64);
    let img = r.render(ctx, &scene, &Settings::new(small), 1).unwrap().0;
    assert!(img.iter().any(|p| p[3] > 0.5), "nothing rendered");
}
