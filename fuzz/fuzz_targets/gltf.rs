//! The glTF loader on arbitrary bytes (buffers looked up in an empty folder): a scene or an
//! error, never a panic; a panic the loader caught outside the glTF crates is hitex's bug.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let dir = std::env::temp_dir().join("hitex-fuzz-gltf-empty");
    let _ = std::fs::create_dir_all(&dir);
    match hitex::render::gltf::parse("fuzz.gltf", data, &dir) {
        Ok(g) => {
            for m in &g.meshes {
                assert!(m.validate().is_ok());
            }
            assert!(g.instances.iter().all(|i| (i.texture as usize) < g.meshes.len()));
        }
        Err(e) => assert!(!e.to_string().contains("hitex's glTF reader failed"), "{e}"),
    }
});
