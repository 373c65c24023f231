//! The OBJ loader, validation and grid fit on arbitrary bytes: a mesh or an error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(m) = hitex::texture::mesh::Mesh::parse_obj("fuzz.obj", data, None) {
        if m.validate().is_ok() {
            if let Ok(g) = hitex::texture::grid::GridMesh::fit(&m, 64) {
                assert!(g.grid.h.is_finite() && g.grid.h > 0.0);
            }
        }
    }
});
