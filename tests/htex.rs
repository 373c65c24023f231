//! Saved pyramids: round trip and refusal of damaged or foreign files (no device needed: the
//! pyramid comes from the CPU mirrors).

use hitex::texture::grid::GridMesh;
use hitex::texture::pyramid::Pyramid;

fn mirror_pyramid() -> Pyramid {
    let bamboo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/bamboo.obj");
    let m = GridMesh::fit(&hitex::texture::mesh::Mesh::load_obj(&bamboo).unwrap(), 48).unwrap();
    let l0 = hitex::cpu::payload::level0(&m, &hitex::cpu::voxelize::voxelize(&m));
    Pyramid {
        levels: hitex::cpu::reduce::pyramid_levels(l0),
        albedo: [0.8; 3],
        culled: false,
    }
}

#[test]
fn round_trip_is_identical() {
    let p = mirror_pyramid();
    assert!(p.has_albedo() && p.levels.len() > 2);
    let bytes = hitex::texture::htex::encode(&p);
    let q = hitex::texture::htex::decode("t.htex", &bytes).unwrap();
    assert_eq!(p, q);
    assert_eq!(bytes, hitex::texture::htex::encode(&q));
}

fn refused(bytes: &[u8], needle: &str) {
    let e = format!(
        "{:#}",
        hitex::texture::htex::decode("t.htex", bytes).unwrap_err()
    );
    assert!(e.starts_with("t.htex: ") && e.contains(needle), "{e}");
    assert!(!e.contains('\n'), "one line: {e}");
}

#[test]
fn damaged_and_foreign_files_are_refused() {
    let bytes = hitex::texture::htex::encode(&mirror_pyramid());
    for cut in [0, 5, 11, 12, 40, bytes.len() / 2, bytes.len() - 1] {
        refused(&bytes[..cut], if cut < 12 { "not a .htex" } else { "" });
    }
    // Every single-bit flip in a sample of positions is caught.
    for pos in (0..bytes.len()).step_by(bytes.len() / 97 + 1) {
        let mut b = bytes.clone();
        b[pos] ^= 1 << (pos % 8);
        assert!(
            hitex::texture::htex::decode("t.htex", &b).is_err(),
            "flip at {pos} accepted"
        );
    }
    let mut other = bytes.clone();
    let next = hitex::texture::htex::VERSION + 1;
    other[8..12].copy_from_slice(&next.to_le_bytes());
    refused(&other, &format!("version {next}"));
    refused(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "not a .htex");
    refused(&[0u8; 64], "not a .htex");
}
