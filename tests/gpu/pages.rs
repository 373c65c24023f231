//! The payload split over pages (`GpuContext::set_page_bytes`) is the same payload: one pyramid
//! built with one page and with several gives equal pools and payload, byte-identical `.htex`
//! files and images, through the build (payload, reduction), the scene (GPU-resident and
//! uploaded) and the cone march. The arcade (`hitex gen arcade`) is built across at least three
//! pages and seen from inside its court; the bamboo from outside, with and without shadows.

use crate::gpu;
use glam::DVec3;
use hitex::render::camera::Camera;
use hitex::render::cone_march::Renderer;
use hitex::render::march_layout::Settings;
use hitex::render::scene::Instance;
use hitex::texture::fit::probe;
use hitex::texture::grid::GridMesh;
use hitex::texture::mesh::Mesh;
use std::path::Path;

/// Restores the shared device's page size when a test ends, also by panic.
struct Pages<'a>(&'a mut hitex::gpu::context::GpuContext);
impl Drop for Pages<'_> {
    fn drop(&mut self) {
        self.0.set_page_bytes(None).unwrap();
    }
}

/// Builds `mesh` at `n` with one page and with pages of a `1 / split` of its payload (rounded
/// up to a power of two: `split` − 1 to `split` pages), renders both from `cam`, and checks
/// that the pyramids, their files and images are the same.
fn same_with_pages(mesh: &Mesh, n: u32, split: u64, cam: Camera) {
    let r = Renderer::new(&gpu().ctx).unwrap();
    let mut g = gpu();
    let gm = GridMesh::fit(mesh, n).unwrap();
    let payload = probe(&g.ctx, &g.pipes, mesh, n).unwrap().arrays()[4].1;
    let g = &mut *g;
    let pipes = &g.pipes;
    let mut results = Vec::new();
    for page in [None, Some((payload / split).next_power_of_two())] {
        let guard = Pages(&mut g.ctx);
        guard.0.set_page_bytes(page).unwrap();
        let ctx = &*guard.0;
        let built = hitex::texture::pyramid::build(ctx, pipes, &gm).unwrap();
        let pages = ctx.pages_for(payload / 4) as usize;
        match page {
            None => assert_eq!(pages, 1),
            Some(_) => assert!(
                pages as u64 >= split - 1 && pages as u64 <= split,
                "{pages} pages"
            ),
        }
        assert_eq!(
            built.levels[0].payload.pages.len(),
            ctx.pages_for(built.levels[0].payload.words) as usize
        );
        let cpu = built.download(ctx).unwrap();
        let resident = r
            .upload_built(ctx, &[&built], vec![Instance::identity(0)])
            .unwrap();
        let uploaded = r.upload(ctx, &cpu).unwrap();
        assert_eq!(resident.payload_pages(), pages);
        assert_eq!(uploaded.payload_pages(), pages);
        let mut images = Vec::new();
        for shadows in [false, true] {
            let mut st = Settings::new(cam);
            st.light.shadows = shadows;
            let a = r.render(ctx, &resident, &st, 1).unwrap().0;
            let b = r.render(ctx, &uploaded, &st, 1).unwrap().0;
            assert!(a == b, "{page:?}: resident and uploaded scenes differ");
            assert!(a.iter().filter(|p| p[3] > 0.5).count() > a.len() / 50);
            images.push(a);
        }
        results.push((hitex::texture::htex::encode(&cpu), cpu, images));
    }
    let (one, many) = (&results[0], &results[1]);
    assert!(one.1 == many.1, "the pyramids differ");
    assert!(one.0 == many.0, "the .htex files differ");
    assert!(one.2 == many.2, "the images differ");
}

#[test]
fn the_bamboo_in_one_page_and_in_several() {
    let mesh = Mesh::load_obj(Path::new("assets/bamboo.obj")).unwrap();
    let (lo, hi) = mesh.bbox().unwrap();
    let cam = Camera::default_for(lo.map(f64::from), hi.map(f64::from), false, 40.0, 64, 64);
    same_with_pages(&mesh, 120, 3, cam);
}

#[test]
fn the_arcade_across_pages_seen_from_inside() {
    let mesh = hitex::gen::arcade::mesh();
    let cam = Camera {
        eye: DVec3::from(hitex::gen::arcade::INSIDE_EYE),
        target: DVec3::from(hitex::gen::arcade::INSIDE_TARGET),
        up: DVec3::Y,
        fov_y: 60.0,
        width: 64,
        height: 64,
    };
    same_with_pages(&mesh, 96, 4, cam);
}

#[test]
fn a_page_size_below_a_page_or_not_a_power_of_two_is_refused() {
    let mut g = gpu();
    for bad in [0, 1, 1024, 4095, 5000, 3 << 20] {
        let e = g.ctx.set_page_bytes(Some(bad)).unwrap_err().to_string();
        assert!(e.contains("power of two of at least 4096"), "{bad}: {e}");
    }
    for bad in [0, 12, 4097] {
        assert!(g.ctx.set_binding_cap(Some(bad)).is_err(), "{bad}");
    }
    // Nothing was changed by the refused calls.
    let m = g.ctx.max_binding();
    assert_eq!(g.ctx.page_size(), 1u64 << m.ilog2());
}
