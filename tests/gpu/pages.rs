//! The payload split over pages (`GpuContext::page_bytes`) is the same payload: one pyramid
//! built with one page and with several gives equal pools and payload, byte-identical `.htex`
//! files and images, through the build (payload, reduction), the scene (GPU-resident and
//! uploaded) and the cone march.

use crate::gpu;
use hitex::render::camera::Camera;
use hitex::render::cone_march::Renderer;
use hitex::render::march_layout::Settings;
use hitex::render::scene::Instance;
use hitex::texture::fit::probe;
use hitex::texture::grid::GridMesh;
use std::path::Path;

/// Restores the shared device's page size when a test ends, also by panic.
struct Pages<'a>(&'a mut hitex::gpu::context::GpuContext);
impl Drop for Pages<'_> {
    fn drop(&mut self) {
        self.0.page_bytes = None;
    }
}

#[test]
fn one_page_and_several_give_the_same_pyramid_file_and_images() {
    let r = Renderer::new(&gpu().ctx).unwrap();
    let mut g = gpu();
    let mesh = hitex::texture::mesh::Mesh::load_obj(Path::new("assets/bamboo.obj")).unwrap();
    let n = 120;
    let gm = GridMesh::fit(&mesh, n).unwrap();
    let payload = probe(&g.ctx, &g.pipes, &mesh, n).unwrap().arrays()[4].1;
    let g = &mut *g;
    let pipes = &g.pipes;
    let (lo, hi) = mesh.bbox().unwrap();
    let (lo, hi) = (lo.map(f64::from), hi.map(f64::from));
    let cam = Camera::default_for(lo, hi, false, 40.0, 64, 64);
    let mut results = Vec::new();
    for page in [None, Some((payload / 3).next_power_of_two())] {
        let guard = Pages(&mut g.ctx);
        guard.0.page_bytes = page;
        let ctx = &*guard.0;
        let built = hitex::texture::pyramid::build(ctx, pipes, &gm).unwrap();
        let pages = built.levels[0].payload.pages.len();
        match page {
            None => assert_eq!(pages, 1),
            Some(_) => assert!((2..=3).contains(&pages), "{pages} pages"),
        }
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
            assert!(a.iter().any(|p| p[3] > 0.5));
            images.push(a);
        }
        results.push((hitex::texture::htex::encode(&cpu), cpu, images));
    }
    let (one, many) = (&results[0], &results[1]);
    assert!(one.1 == many.1, "the pyramids differ");
    assert!(one.0 == many.0, "the .htex files differ");
    assert!(one.2 == many.2, "the images differ");
}
