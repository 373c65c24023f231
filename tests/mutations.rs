//! Deterministic fuzzing in CI (the cargo-fuzz targets in `fuzz/` run the same entry points for
//! longer): the small shared meshes and a saved pyramid, mutated — truncations, byte flips,
//! inserted junk, huge numbers, NaN/Inf tokens, out-of-range indices — and fed to the OBJ loader,
//! validation and grid fit, and to the `.htex` reader. Every case must give a valid result or an
//! error, never a panic; valid results must be usable (finite grid, indices in range).

#[path = "common/mod.rs"]
mod common;

use hitex::gen::rng::SplitMix64;
use hitex::texture::grid::{Grid, GridMesh};
use hitex::texture::mesh::Mesh;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

fn shared(name: &str) -> Option<Vec<u8>> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/meshes")
        .join(name);
    match std::fs::read(&p) {
        Ok(b) => Some(b),
        Err(_) => {
            common::cannot_run(&format!("{} not found", p.display()));
            None
        }
    }
}

const TOKENS: &[&[u8]] = &[
    b"nan",
    b"-nan",
    b"inf",
    b"-inf",
    b"1e308",
    b"-1e308",
    b"1e-320",
    b"4294967295",
    b"-4294967296",
    b"99999999999999999999",
    b"0",
    b"-1",
    b"f",
    b"v",
    b"vn",
    b"vt",
    b"/",
    b"//",
    b"\n",
    b" ",
    b"\0",
    b"#",
    b"mtllib x.mtl",
    b"usemtl y",
    b"f 1 2 3",
    b"f -1 -2 -3",
    b"f 1000000 1 2",
    b"v 1e300 -1e300 0",
];

/// One mutation of `src`, chosen by `rng`.
pub fn mutate(src: &[u8], rng: &mut SplitMix64) -> Vec<u8> {
    let mut b = src.to_vec();
    let n = 1 + rng.below(4) as usize;
    for _ in 0..n {
        let at = if b.is_empty() {
            0
        } else {
            rng.below(b.len() as u64) as usize
        };
        match rng.below(6) {
            0 => b.truncate(at),
            1 => {
                if !b.is_empty() {
                    b[at] ^= 1 << rng.below(8);
                }
            }
            2 => {
                let t = TOKENS[rng.below(TOKENS.len() as u64) as usize];
                b.splice(at..at, t.iter().copied());
            }
            3 => {
                // Replace the number-like run at `at` with a token.
                let end = (at..b.len())
                    .find(|&i| {
                        !(b[i].is_ascii_digit() || b[i] == b'.' || b[i] == b'-' || b[i] == b'e')
                    })
                    .unwrap_or(b.len());
                let t = TOKENS[rng.below(9) as usize];
                b.splice(at..end, t.iter().copied());
            }
            4 => {
                let len = rng.below(16) as usize;
                let end = (at + len).min(b.len());
                b.drain(at..end);
            }
            _ => {
                let junk: Vec<u8> = (0..1 + rng.below(8))
                    .map(|_| rng.below(256) as u8)
                    .collect();
                b.splice(at..at, junk);
            }
        }
    }
    b
}

/// Loader + validation + grid fit: Ok(mesh that is usable) or Err; never a panic.
fn check_obj(bytes: &[u8]) -> Result<(), String> {
    let m = Mesh::parse_obj("case.obj", bytes, None).map_err(|e| e.to_string())?;
    m.validate().map_err(|e| e.to_string())?;
    for t in &m.triangles {
        for &i in t {
            assert!(
                (i as usize) < m.positions.len(),
                "index {i} out of range after validation"
            );
        }
    }
    assert_eq!(m.face_albedo.len(), m.triangles.len());
    let gm = GridMesh::fit(&m, 32).map_err(|e| e.to_string())?;
    assert!(gm.grid.h.is_finite() && gm.grid.h > 0.0);
    assert!(gm.grid.origin.iter().all(|c| c.is_finite()));
    Ok(())
}

fn run_cases(what: &str, seeds: &[&[u8]], cases: u64, check: impl Fn(&[u8]) -> Result<(), String>) {
    let mut rng = SplitMix64(0x5eed_0000 + cases);
    let (mut ok, mut err) = (0u64, 0u64);
    for case in 0..cases {
        let src = seeds[(case % seeds.len() as u64) as usize];
        let bytes = mutate(src, &mut rng);
        match catch_unwind(AssertUnwindSafe(|| check(&bytes))) {
            Ok(Ok(())) => ok += 1,
            Ok(Err(e)) => {
                assert!(!e.trim().is_empty(), "{what} case {case}: empty error");
                err += 1;
            }
            Err(_) => {
                let path = std::env::temp_dir().join(format!("hitex-{what}-panic-{case}.bin"));
                let _ = std::fs::write(&path, &bytes);
                panic!(
                    "{what} case {case} panicked; input saved to {}",
                    path.display()
                );
            }
        }
    }
    eprintln!("{what}: {cases} mutated cases, {ok} valid, {err} clear errors, no panic");
}

#[test]
fn mutated_meshes_load_or_fail_cleanly() {
    let mut seeds: Vec<Vec<u8>> = Vec::new();
    for name in [
        "teapot_newell_npm.obj",
        "bunny_npm_lowres.obj",
        "manifold_openscad_nonmanifold.obj",
    ] {
        let Some(b) = shared(name) else { return };
        // Whole small files and a short head of each (fast cases that reach the face lines).
        seeds.push(b[..b.len().min(6000)].to_vec());
        seeds.push(b);
    }
    seeds.push(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".to_vec());
    let refs: Vec<&[u8]> = seeds.iter().map(|s| s.as_slice()).collect();
    run_cases("obj", &refs, 12_000, check_obj);
}

/// A small pyramid built by the CPU mirrors (no device needed), saved as `.htex` bytes.
fn saved_pyramid() -> Vec<u8> {
    let mesh = Mesh::parse_obj(
        "tet.obj",
        b"v 0.1 0.2 0.3\nv 9.7 0.4 1\nv 2 8.9 0.5\nv 3 2 9.1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n",
        None,
    )
    .unwrap();
    let m = GridMesh::new(&mesh, Grid::explicit([0.0; 3], 0.5, [24; 3]).unwrap()).unwrap();
    let pool = hitex::cpu::voxelize::voxelize(&m);
    let level0 = hitex::cpu::payload::level0(&m, &pool);
    let p = hitex::texture::pyramid::Pyramid {
        levels: hitex::cpu::reduce::pyramid_levels(level0),
        albedo: [0.8; 3],
        culled: false,
    };
    hitex::texture::htex::encode(&p)
}

#[test]
fn mutated_pyramids_load_or_fail_cleanly() {
    let good = saved_pyramid();
    assert!(hitex::texture::htex::decode("good.htex", &good).is_ok());
    let mut rng = SplitMix64(7);
    let (mut ok, mut err) = (0u64, 0u64);
    for case in 0..12_000u64 {
        let mut b = good.clone();
        let n = 1 + rng.below(3);
        for _ in 0..n {
            let at = rng.below(b.len() as u64) as usize;
            match rng.below(4) {
                0 => b.truncate(at),
                1 => b[at] ^= 1 << rng.below(8),
                2 => {
                    // A huge or odd number where a size, dim or float may sit.
                    let v: [u8; 4] = match rng.below(4) {
                        0 => u32::MAX.to_le_bytes(),
                        1 => 0x7fc0_0000u32.to_le_bytes(), // NaN
                        2 => 0x7f80_0000u32.to_le_bytes(), // +inf
                        _ => (rng.below(1 << 20) as u32).to_le_bytes(),
                    };
                    let end = (at + 4).min(b.len());
                    b.splice(at..end, v);
                }
                _ => {
                    let len = rng.below(64) as usize;
                    let end = (at + len).min(b.len());
                    b.drain(at..end);
                }
            }
        }
        // Half the cases carry a fixed-up checksum, so the parser behind it is exercised too.
        if case % 2 == 0 && b.len() >= 20 {
            let body = b.len() - 8;
            let sum = hitex::texture::htex::fnv1a(&b[..body]);
            b[body..].copy_from_slice(&sum.to_le_bytes());
        }
        match catch_unwind(AssertUnwindSafe(|| {
            hitex::texture::htex::decode("case.htex", &b)
        })) {
            Ok(Ok(p)) => {
                // A pyramid that loads must be self-consistent enough to index.
                for l in &p.levels {
                    let _ = l.voxels();
                    let _ = l.payload_coords();
                }
                ok += 1
            }
            Ok(Err(e)) => {
                assert!(e.to_string().contains("case.htex"), "{e}");
                err += 1
            }
            Err(_) => {
                let path = std::env::temp_dir().join(format!("hitex-htex-panic-{case}.bin"));
                let _ = std::fs::write(&path, &b);
                panic!(
                    "htex case {case} panicked; input saved to {}",
                    path.display()
                );
            }
        }
    }
    eprintln!("htex: 12000 mutated cases, {ok} valid, {err} clear errors, no panic");
}

/// A small glTF of two nodes placing one quad (u16 indices, COLOR_0, a material with a base
/// colour map as a PNG data URI, mirrored and clamped, under a texture transform): as JSON with
/// a data-URI buffer, and as GLB with the buffer in the binary chunk.
fn gltf_seeds() -> (Vec<u8>, Vec<u8>) {
    let pos: [[f32; 3]; 4] = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.2],
    ];
    let col: [[f32; 3]; 4] = [
        [1.0, 0.5, 0.2],
        [0.2, 1.0, 0.5],
        [0.5, 0.2, 1.0],
        [1.0, 1.0, 1.0],
    ];
    let idx: [u16; 6] = [0, 1, 2, 0, 2, 3];
    let uv: [[f32; 2]; 4] = [[0.0, 0.0], [2.0, 0.0], [2.0, 1.5], [-0.5, 1.0]];
    let mut bin: Vec<u8> = bytemuck::cast_slice(&pos).to_vec();
    bin.extend_from_slice(bytemuck::cast_slice(&col));
    bin.extend_from_slice(bytemuck::cast_slice(&idx));
    bin.extend_from_slice(&[0; 4]);
    bin.extend_from_slice(bytemuck::cast_slice(&uv));
    // A 3×2 base colour map with transparent texels, as a data URI.
    let png = common::png(3, 2, |x, y| {
        [40 * x as u8, 200, 90 * y as u8, 120 * x as u8]
    });
    let png_uri = format!(
        "data:image/png;base64,{}",
        hitex::render::gltf::base64_encode(&png)
    );
    let doc = |uri: Option<String>| {
        let mut buffer = serde_json::json!({ "byteLength": bin.len() });
        if let Some(u) = uri {
            buffer["uri"] = u.into();
        }
        serde_json::json!({
            "asset": { "version": "2.0" },
            "scene": 0,
            "scenes": [{ "nodes": [0, 1] }],
            "nodes": [
                { "mesh": 0, "rotation": [0.0, 0.5, 0.0, 0.8660254], "scale": [2.0, 2.0, 2.0] },
                { "translation": [3.0, 0.0, 0.0], "children": [2] },
                { "mesh": 0, "matrix": [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0] }
            ],
            "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0, "COLOR_0": 1, "TEXCOORD_0": 3 }, "indices": 2, "material": 0 }] }],
            "materials": [{ "pbrMetallicRoughness": { "baseColorFactor": [0.9, 0.8, 0.7, 1.0],
                "baseColorTexture": { "index": 0, "extensions": { "KHR_texture_transform": { "offset": [0.25, 0.0], "rotation": 0.5, "scale": [2.0, 1.0] } } } },
                "doubleSided": true }],
            "extensionsUsed": ["KHR_texture_transform"],
            "textures": [{ "source": 0, "sampler": 0 }],
            "samplers": [{ "wrapS": 33648, "wrapT": 33071 }],
            "images": [{ "uri": png_uri }],
            "buffers": [buffer],
            "bufferViews": [
                { "buffer": 0, "byteOffset": 0, "byteLength": 48 },
                { "buffer": 0, "byteOffset": 48, "byteLength": 48 },
                { "buffer": 0, "byteOffset": 96, "byteLength": 12 },
                { "buffer": 0, "byteOffset": 112, "byteLength": 32 }
            ],
            "accessors": [
                { "bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.2] },
                { "bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3" },
                { "bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR" },
                { "bufferView": 3, "componentType": 5126, "count": 4, "type": "VEC2" }
            ]
        })
        .to_string()
    };
    let gltf = doc(Some(format!(
        "data:application/octet-stream;base64,{}",
        hitex::render::gltf::base64_encode(&bin)
    )))
    .into_bytes();
    let glb = common::glb(&doc(None), &bin);
    (gltf, glb)
}

/// The glTF loader on arbitrary bytes (buffers looked up in an empty folder): a scene whose
/// meshes validate and whose instances name them and place them finitely, or an error.
fn check_gltf(bytes: &[u8], dir: &std::path::Path) -> Result<(), String> {
    let g = hitex::render::gltf::parse("case.gltf", bytes, dir).map_err(|e| {
        let e = e.to_string();
        assert!(!e.contains("hitex's glTF reader failed"), "{e}");
        e
    })?;
    for m in &g.meshes {
        m.validate().map_err(|e| e.to_string())?;
        assert!(m.bbox().is_some(), "a mesh without triangles loaded");
    }
    for i in &g.instances {
        assert!((i.texture as usize) < g.meshes.len());
        assert!(i.scale.is_finite() && i.scale > 0.0 && i.translation.is_finite());
        assert!(i.rotation.is_finite());
    }
    Ok(())
}

/// Mutated glTF documents and GLB containers load or fail with one clear error, never a panic
/// (`HITEX_GLTF_CASES` runs more; the cargo-fuzz target `gltf` runs the same entry point).
#[test]
fn mutated_gltf_loads_or_fails_cleanly() {
    let (gltf, glb) = gltf_seeds();
    let dir = std::env::temp_dir().join(format!("hitex-gltf-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    assert!(check_gltf(&gltf, &dir).is_ok(), "the JSON seed must load");
    assert!(check_gltf(&glb, &dir).is_ok(), "the GLB seed must load");
    let cases = std::env::var("HITEX_GLTF_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(12_000u64);
    run_cases("gltf", &[&gltf, &glb], cases, |b| check_gltf(b, &dir));
}
