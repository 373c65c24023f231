//! The examples in examples/ run and do what they say: `cargo test --release` builds them into
//! target/release/examples/, and each is run here and its output checked.

use std::path::{Path, PathBuf};
use std::process::Command;

fn example(name: &str) -> PathBuf {
    // tests run from target/release/deps/; the examples sit beside it.
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().unwrap().parent().unwrap().join("examples");
    let p = dir.join(name);
    assert!(
        p.exists(),
        "{} missing: cargo test builds the examples",
        p.display()
    );
    p
}

fn run(name: &str, args: &[&str]) -> String {
    let out = Command::new(example(name))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    assert!(out.status.success(), "{name}: {stdout}\n{stderr}");
    stdout
}

fn tmp(name: &str) -> String {
    let d = std::env::temp_dir().join(format!("hitex-examples-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name).to_str().unwrap().to_string()
}

/// Pixels of a PNG whose alpha is over one half.
fn covered(path: &str) -> (usize, u32, u32) {
    let img = image::open(Path::new(path)).unwrap().to_rgba8();
    let n = img.pixels().filter(|p| p[3] > 127).count();
    (n, img.width(), img.height())
}

#[test]
fn render_to_texture_draws_into_the_callers_target() {
    let out = tmp("rtt.png");
    let text = run("render_to_texture", &["assets/bamboo.obj", &out]);
    assert!(text.contains("Rgba8UnormSrgb"), "{text}");
    let (n, w, h) = covered(&out);
    assert_eq!((w, h), (256, 256));
    // The bamboo covers a few percent of the frame from the default camera.
    assert!((1000..30_000).contains(&n), "{n} pixels covered");
}

#[test]
fn build_and_save_writes_a_pyramid_that_loads() {
    let out = tmp("b.htex");
    let text = run("build_and_save", &["assets/bamboo.obj", "64", &out]);
    assert!(text.contains("built assets/bamboo.obj at 64"), "{text}");
    let p = hitex::texture::htex::load(Path::new(&out)).unwrap();
    // 64 voxels along the longest side, plus the half-voxel margins, in whole 8³ bricks.
    assert_eq!(p.levels[0].grid().dims.iter().max(), Some(&72));
    assert!(p.levels[0].voxels() > 1000);
    assert!(!p.culled);
}

#[test]
fn instances_from_code_renders_the_ring() {
    let out = tmp("ring.png");
    let text = run("instances_from_code", &[&out]);
    assert!(text.contains("12 instances of one texture"), "{text}");
    let (n, w, h) = covered(&out);
    assert_eq!((w, h), (256, 256));
    assert!(n > 3000, "{n} pixels covered");
}
