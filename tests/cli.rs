//! The binary's contract for bad input: one line on stderr, exit code 2, no output file, no panic.

use std::path::{Path, PathBuf};
use std::process::Command;

#[path = "common/mod.rs"]
mod common;
use common::{glb, png};

fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hitex-cli-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn hitex(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_hitex"))
        .args(args)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Runs, expects exit 2, exactly one stderr line containing `needle`, and the output file (after
/// `-o` / `--out`) neither created nor changed.
fn expect_error(args: &[&str], needle: &str) {
    let out_path = args
        .iter()
        .position(|a| *a == "-o" || *a == "--out")
        .and_then(|i| args.get(i + 1))
        .map(PathBuf::from);
    let before = out_path.as_ref().map(|p| std::fs::read(p).ok());
    let (code, _out, err) = hitex(args);
    if let Some(p) = &out_path {
        let after = std::fs::read(p).ok();
        assert_eq!(
            before.as_ref().unwrap(),
            &after,
            "{args:?}: the output {} was written by a failing run",
            p.display()
        );
    }
    assert_eq!(code, 2, "{args:?}: exit code {code}, stderr: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(
        lines.len(),
        1,
        "{args:?}: expected one stderr line, got:\n{err}"
    );
    assert!(
        lines[0].contains(needle),
        "{args:?}: '{}' lacks '{needle}'",
        lines[0]
    );
    assert!(!err.contains("panicked"), "{args:?} panicked");
}

fn write(dir: &Path, name: &str, body: &[u8]) -> String {
    let p = dir.join(name);
    std::fs::write(&p, body).unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn bad_input_is_one_line_and_exit_2() {
    let d = tmpdir("bad");
    expect_error(&["stats", "/no/such/mesh.obj"], "no such file");
    let junk = write(&d, "junk.obj", &[0xff, 0xfe, 0x00, 0x13, 0x37, 0x80, 0x81]);
    expect_error(&["stats", &junk], "not an OBJ");
    let empty = write(&d, "empty.obj", b"# nothing here\n");
    expect_error(&["stats", &empty], "no triangles");
    let nan = write(&d, "nan.obj", b"v 0 0 0\nv 1 0 0\nv 0 nan 0\nf 1 2 3\n");
    expect_error(&["stats", &nan], "vertex 3 (line 3)");
    let inf = write(&d, "inf.obj", b"v 0 0 0\nv 1 0 inf\nv 0 1 0\nf 1 2 3\n");
    expect_error(&["stats", &inf], "non-finite");
    let oob = write(&d, "oob.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
    expect_error(&["stats", &oob], "line 4");
    let ok = write(&d, "ok.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    expect_error(&["stats", &ok, "--resolution", "0"], "--resolution 0");
    expect_error(
        &["stats", &ok, "--resolution", "1000000"],
        "--resolution 1000000",
    );
    expect_error(&["stats", &ok, "--resolution", "abc"], "invalid value");
    let png = d.join("t.png");
    let png = png.to_str().unwrap();
    expect_error(
        &["render", &ok, "--size", "8x8", "--trace", "8,0", "-o", png],
        "--trace 8,0: outside the 8x8 image",
    );
    expect_error(
        &["render", &ok, "--trace", "3x4", "-o", png],
        "expected X,Y",
    );
    expect_error(
        &[
            "render", &ok, "--method", "raster", "--trace", "1,1", "-o", png,
        ],
        "needs --method cone",
    );
    let fake = write(&d, "fake.htex", b"HITEX3D\0\x01\0\0\0garbage");
    expect_error(&["stats", &fake], "not a usable hitex pyramid");
    expect_error(
        &[
            "build",
            &ok,
            "--resolution",
            "0",
            "-o",
            d.join("x.htex").to_str().unwrap(),
        ],
        "--resolution 0",
    );
    assert!(!d.join("x.htex").exists());
    let htex = d.join("ok.htex");
    let (code, _, err) = hitex(&[
        "build",
        &ok,
        "--resolution",
        "16",
        "--cull-hidden",
        "on",
        "-o",
        htex.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("culled"), "{err}");
    expect_error(
        &["stats", htex.to_str().unwrap(), "--beams"],
        "--beams needs the mesh",
    );
    let (code, out, _) = hitex(&["stats", htex.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0);
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["culled"], true);
    assert!(j["levels"][0]["culled"].is_u64());
    expect_error(
        &["build", &ok, "--cull-hidden", "maybe", "-o", "x.htex"],
        "invalid value",
    );
    let png = d.join("r.png");
    let out = png.to_str().unwrap();
    for (args, needle) in [
        (vec!["--size", "0x0"], "--size 0x0"),
        (vec!["--fov-y", "0"], "--fov-y 0"),
        (vec!["--fov-y", "180"], "--fov-y 180"),
        (vec!["--level", "99", "--resolution", "16"], "--level 99"),
        (vec!["--eye", "0,0,0", "--target", "0,0,0"], "coincide"),
        (vec!["--resolution", "0"], "--resolution 0"),
    ] {
        let mut a = vec!["render", ok.as_str(), "-o", out];
        a.extend(args);
        expect_error(&a, needle);
        assert!(!png.exists(), "{a:?} left an output file");
    }
    expect_error(
        &["render", &ok, "-o", d.join("r.bmp").to_str().unwrap()],
        ".png or .exr",
    );
    let (code, _, err) = hitex(&[
        "render",
        &ok,
        "--resolution",
        "16",
        "--size",
        "32x24",
        "-o",
        out,
    ]);
    assert_eq!(code, 0, "{err}");
    let img = image::open(&png).unwrap();
    assert_eq!((img.width(), img.height()), (32, 24));
    expect_error(
        &[
            "render",
            htex.to_str().unwrap(),
            "--method",
            "reference",
            "-o",
            out,
        ],
        "give it the mesh",
    );
    expect_error(
        &[
            "render",
            &ok,
            "--method",
            "reference",
            "--samples",
            "0",
            "-o",
            out,
        ],
        "--samples 0",
    );
    let (code, _, err) = hitex(&[
        "render",
        &ok,
        "--method",
        "reference",
        "--size",
        "16x16",
        "-o",
        out,
    ]);
    assert_eq!(code, 0, "{err}");
    // A culled pyramid refuses a camera inside its grid.
    expect_error(
        &[
            "render",
            htex.to_str().unwrap(),
            "--eye",
            "0.2,0.2,0",
            "-o",
            out,
        ],
        "culled",
    );
    // Only degenerate triangles: a valid, empty pyramid and a warning, not an error.
    let deg = write(&d, "deg.obj", b"v 0 0 0\nv 1 1 1\nv 2 2 2\nf 1 2 3\n");
    let (code, out_json, err) = hitex(&["stats", &deg, "--resolution", "16", "--json"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("warning") && err.contains("degenerate"),
        "{err}"
    );
    let j: serde_json::Value = serde_json::from_str(&out_json).unwrap();
    assert_eq!(j["voxels"], 0);
    assert_eq!(j["degenerate_triangles"], 1);
    let txt = write(&d, "mesh.txt", b"hello");
    expect_error(&["stats", &txt], "unknown scene type");
}

#[test]
fn raster_and_compare() {
    let d = tmpdir("compare");
    let ok = write(
        &d,
        "tri.obj",
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n",
    );
    let (a, b, c) = (d.join("a.png"), d.join("b.exr"), d.join("c.png"));
    let (a, b, c) = (
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        c.to_str().unwrap(),
    );
    for (args, out) in [
        (
            vec!["--method", "raster", "--samples", "16", "--size", "32x32"],
            a,
        ),
        (
            vec!["--method", "reference", "--samples", "4", "--size", "32x32"],
            b,
        ),
        (vec!["--method", "raster", "--size", "16x16"], c),
    ] {
        let mut all = vec!["render", ok.as_str()];
        all.extend(args);
        all.extend(["-o", out]);
        let (code, _, err) = hitex(&all);
        assert_eq!(code, 0, "{all:?}: {err}");
    }
    let (code, out, err) = hitex(&["compare", b, a, "--json"]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    for (k, max) in [
        ("rmse", 0.05),
        ("alpha_mae", 0.01),
        ("alpha_max", 0.5),
        ("flip", 0.05),
    ] {
        let v = j[k].as_f64().unwrap();
        assert!((0.0..max).contains(&v), "{k} = {v}");
    }
    expect_error(&["compare", a, c], "different sizes");
    expect_error(&["compare", a, "/no/such.png"], "no such file");
    let junk = write(&d, "junk.png", b"not a png");
    expect_error(&["compare", a, &junk], "junk.png");
    let bad = d.join("bad.png");
    let bad = bad.to_str().unwrap();
    expect_error(
        &[
            "render",
            &ok,
            "--method",
            "raster",
            "--samples",
            "8",
            "-o",
            bad,
        ],
        "--samples 8",
    );
    assert!(!Path::new(bad).exists());
}

#[test]
fn no_adapter_is_one_clear_line() {
    let d = tmpdir("noadapter");
    let ok = write(&d, "ok.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    let out = Command::new(env!("CARGO_BIN_EXE_hitex"))
        .args(["stats", &ok, "--resolution", "8"])
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .env("WGPU_BACKEND", "vulkan")
        .env("VK_ICD_FILENAMES", "/nonexistent/icd.json")
        .env("VK_DRIVER_FILES", "/nonexistent/icd.json")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("no Vulkan adapter: install mesa-vulkan-drivers"),
        "{err}"
    );
}

#[test]
fn gen_to_an_unwritable_place_leaves_nothing() {
    expect_error(
        &["gen", "bamboo", "-o", "/no/such/dir/b.obj"],
        "cannot write",
    );
    assert!(!Path::new("/no/such/dir/b.obj").exists());
}

#[test]
fn committed_bamboo_is_what_gen_makes() {
    let d = tmpdir("gen");
    let out = d.join("bamboo.obj");
    let (code, _, err) = hitex(&["gen", "bamboo", "-o", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
    assert!(
        std::fs::read(&out).unwrap() == std::fs::read(root.join("bamboo.obj")).unwrap(),
        "assets/bamboo.obj differs from `hitex gen bamboo` (seed 1): regenerate it"
    );
    assert_eq!(
        std::fs::read(d.join("bamboo.mtl")).unwrap(),
        std::fs::read(root.join("bamboo.mtl")).unwrap()
    );
    let mesh = hitex::texture::mesh::Mesh::load_obj(&out).unwrap();
    assert!(
        mesh.triangles.len() >= 40_000,
        "{} triangles",
        mesh.triangles.len()
    );
    assert!(
        !mesh.uniform_albedo(),
        "culms and leaves carry their own Kd"
    );
}

/// The quick speed–error report as a smoke test: its outputs exist and parse (no timing
/// assertions). A damaged reference cache is recomputed, not trusted.
#[test]
fn quick_bench_writes_a_report() {
    let d = tmpdir("bench");
    let out = d.join("report");
    let o = out.to_str().unwrap();
    let (code, stdout, err) = hitex(&["bench", "--quick", "--out", o]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("cone (bias 0"), "{stdout}");
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "scene,camera,method,variant,gpu_ms,levels,flip,rmse,alpha_mae"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert!(rows.len() >= 5, "{csv}");
    // The bunny comes from ../shared/meshes: the bench skips it when absent, CI must not.
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/meshes/stanford_bunny.obj");
    if shared.exists() || std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "false") {
        assert!(rows.iter().any(|r| r[0] == "bunny"), "no bunny rows: {csv}");
    }
    for r in &rows {
        assert_eq!(r.len(), 9, "{r:?}");
        for v in &r[6..] {
            let x: f64 = v.parse().unwrap();
            assert!(x.is_finite() && x >= 0.0, "{r:?}");
        }
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("## Headline") && md.contains("| scene |"),
        "{md}"
    );
    assert!(md.contains("built at 256 in"), "build times missing: {md}");
    let png = image::open(out.join("speed_error.png")).unwrap();
    assert!(png.width() >= 500 && png.height() >= 300);
    // Damage every cached reference: the next run recomputes them and says so.
    for e in std::fs::read_dir(out.join("cache")).unwrap() {
        let p = e.unwrap().path();
        if p.file_name().unwrap().to_str().unwrap().starts_with("ref-") {
            let b = std::fs::read(&p).unwrap();
            std::fs::write(&p, &b[..b.len() / 2]).unwrap();
        }
    }
    let (code, _, err) = hitex(&["bench", "--quick", "--scenes", "bamboo", "--out", o]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("recomputing"), "{err}");
    // A cached pyramid still reports its build time.
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("bamboo: 61776 triangles, built at 256 in"),
        "{md}"
    );
    // The quick run's grove: the cone and the raster on the same instances.
    assert!(
        rows.iter().any(|r| r[0] == "grove16" && r[2] == "cone")
            && rows.iter().any(|r| r[0] == "grove16" && r[2] == "raster"),
        "{csv}"
    );
    // A scene file of the user's.
    let scene = out_path(&d, "two.toml");
    let (code, _, err) = hitex(&["gen", "grove", "--count", "2", "-o", &scene]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = hitex(&["bench", "--quick", "--scenes", &scene, "--out", o]);
    assert_eq!(code, 0, "{err}");
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert!(csv.contains("two,default,cone"), "{csv}");
    expect_error(
        &["bench", "--quick", "--scenes", "teapot", "--out", o],
        "unknown scene 'teapot'",
    );
    expect_error(
        &["bench", "--quick", "--scenes", "nope.toml", "--out", o],
        "no such scene file",
    );
    expect_error(
        &["bench", "--quick", "--out", "/proc/hitex-bench"],
        "--out /proc/hitex-bench",
    );
}

/// The same input gives byte-identical PNG, EXR and saved pyramids across three runs.
#[test]
fn three_runs_are_byte_identical() {
    let d = tmpdir("determinism");
    let mesh = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/bamboo.obj");
    let mesh = mesh.to_str().unwrap();
    let mut outs: Vec<Vec<Vec<u8>>> = vec![Vec::new(); 4];
    for run in 0..3 {
        let files = [
            d.join(format!("c{run}.png")),
            d.join(format!("c{run}.exr")),
            d.join(format!("p{run}.htex")),
            d.join(format!("r{run}.exr")),
        ];
        let f: Vec<&str> = files.iter().map(|p| p.to_str().unwrap()).collect();
        for args in [
            vec![
                "render",
                mesh,
                "--resolution",
                "96",
                "--size",
                "48x40",
                "--shadows",
                "-o",
                f[0],
            ],
            vec![
                "render",
                mesh,
                "--resolution",
                "96",
                "--size",
                "48x40",
                "--shadows",
                "-o",
                f[1],
            ],
            vec![
                "build",
                mesh,
                "--resolution",
                "96",
                "--cull-hidden",
                "on",
                "-o",
                f[2],
            ],
            vec![
                "render",
                mesh,
                "--method",
                "raster",
                "--size",
                "48x40",
                "--shadows",
                "-o",
                f[3],
            ],
        ] {
            let (code, _, err) = hitex(&args);
            assert_eq!(code, 0, "{args:?}: {err}");
        }
        for (i, p) in files.iter().enumerate() {
            outs[i].push(std::fs::read(p).unwrap());
        }
    }
    for (name, runs) in ["cone PNG", "cone EXR", "pyramid", "raster EXR"]
        .iter()
        .zip(&outs)
    {
        assert!(!runs[0].is_empty());
        assert!(
            runs.iter().all(|r| r == &runs[0]),
            "{name} differs between runs"
        );
    }
}

/// A scene file of one instance with the identity transform renders byte-identically to the
/// plain mesh, by every method (cone with and without shadows and culling, raster, reference),
/// and `stats` takes it; a moved instance does not render the same (the test can tell).
#[test]
fn one_identity_instance_is_the_plain_mesh() {
    let d = tmpdir("identity");
    let bamboo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/bamboo.obj");
    // One instance of the bamboo: as it is, or with `placement` added to the instance.
    let one = |file: &str, placement: &str| {
        write(
            &d,
            file,
            format!(
                "[[texture]]\nname = \"b\"\nmesh = \"{}\"\nresolution = 80\n\n[[instance]]\ntexture = \"b\"\n{placement}",
                bamboo.display()
            )
            .as_bytes(),
        )
    };
    let scene = one("one.toml", "");
    let moved = one("moved.toml", "translate = [0.05, 0, 0]\n");
    let mesh = bamboo.to_str().unwrap();
    let out = |n: &str| d.join(n).to_str().unwrap().to_string();
    let cases: [&[&str]; 5] = [
        &["--resolution", "80"],
        &["--resolution", "80", "--shadows"],
        &["--resolution", "80", "--cull-hidden", "off"],
        &["--method", "raster", "--shadows"],
        &["--method", "reference", "--samples", "2"],
    ];
    for (i, extra) in cases.iter().enumerate() {
        let mut imgs = Vec::new();
        for (tag, input) in [
            ("mesh", mesh),
            ("scene", scene.as_str()),
            ("moved", moved.as_str()),
        ] {
            let o = out(&format!("{tag}{i}.png"));
            // A fixed camera: the default one frames the scene, so it would follow the move.
            let mut args = vec![
                "render", input, "--size", "40x32", "--eye", "4,5,14", "--target", "0,4,0", "-o",
                &o,
            ];
            args.extend_from_slice(extra);
            let (code, _, err) = hitex(&args);
            assert_eq!(code, 0, "{args:?}: {err}");
            imgs.push(std::fs::read(&o).unwrap());
        }
        assert!(
            imgs[0] == imgs[1],
            "{extra:?}: the scene's image differs from the mesh's"
        );
        assert!(
            imgs[0] != imgs[2],
            "{extra:?}: a moved instance rendered the same"
        );
    }
    let (code, text, err) = hitex(&["stats", &scene]);
    assert_eq!(code, 0, "{err}");
    assert!(text.contains("1 instances"), "{text}");
    let (code, json, err) = hitex(&["stats", &scene, "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["instances"], 1);
    assert!(v["triangles"].as_u64().unwrap() >= 40_000);
}

/// `gen grove` writes a scene the renderers take, standing for ≥ 4·10⁷ triangles at 1024; bad
/// scene files are one line naming the file and line.
/// `gen grating` writes the strips and says their exact coverage; bad parameters are one line and
/// exit code 2, and no file.
#[test]
fn gen_grating_and_its_errors() {
    let d = tmpdir("grating");
    let g = out_path(&d, "g.obj");
    let (code, _, err) = hitex(&[
        "gen", "grating", "--plates", "4", "--width", "0.7", "-o", &g,
    ]);
    assert_eq!(code, 0, "{err}");
    let cover: f64 = err
        .rsplit("head-on coverage ")
        .next()
        .and_then(|t| t.trim().trim_end_matches(')').parse().ok())
        .unwrap_or_else(|| panic!("no coverage in {err}"));
    assert!((cover - 0.5).abs() < 0.01, "{err}");
    let obj = std::fs::read_to_string(&g).unwrap();
    let strips = obj.lines().filter(|l| l.starts_with("f ")).count() / 2;
    // 128 / (2 · 0.7) strips a plate, the first and last clipped.
    assert!((4 * 91..=4 * 93).contains(&strips), "{strips} strips");
    let bad = out_path(&d, "bad.obj");
    for args in [
        &["--plates", "0"][..],
        &["--width", "nan"],
        &["--width", "100"],
        &["--turn", "90"],
        &["--shift", "inf"],
    ] {
        let mut a = vec!["gen", "grating"];
        a.extend_from_slice(args);
        a.extend_from_slice(&["-o", &bad]);
        let (code, _, err) = hitex(&a);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(!Path::new(&bad).exists(), "{args:?}");
    }
}

#[test]
fn grove_and_scene_file_errors() {
    let d = tmpdir("grove");
    let g = out_path(&d, "grove.toml");
    let (code, _, err) = hitex(&["gen", "grove", "--count", "1024", "-o", &g]);
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(&g).unwrap();
    assert_eq!(text.matches("[[instance]]").count(), 1025);
    let bamboo_tris = std::fs::read_to_string(d.join("grove.bamboo.obj"))
        .unwrap()
        .lines()
        .filter(|l| l.starts_with("f "))
        .count();
    assert!(
        1024 * bamboo_tris >= 40_000_000,
        "{bamboo_tris} triangles a clump"
    );
    let small = out_path(&d, "small.toml");
    let (code, _, err) = hitex(&["gen", "grove", "--count", "4", "-o", &small]);
    assert_eq!(code, 0, "{err}");
    let png = out_path(&d, "small.png");
    for method in ["cone", "raster"] {
        let (code, _, err) = hitex(&[
            "render",
            &small,
            "--method",
            method,
            "--resolution",
            "48",
            "--size",
            "32x32",
            "-o",
            &png,
        ]);
        assert_eq!(code, 0, "{method}: {err}");
    }
    // A texture from a saved pyramid: the cone renders it; the raster needs the mesh.
    let bamboo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/bamboo.obj");
    let htex = out_path(&d, "b.htex");
    let (code, _, err) = hitex(&[
        "build",
        bamboo.to_str().unwrap(),
        "--resolution",
        "48",
        "-o",
        &htex,
    ]);
    assert_eq!(code, 0, "{err}");
    let saved = write(
        &d,
        "saved.toml",
        b"[[texture]]\nname = \"b\"\nhtex = \"b.htex\"\n\n[[instance]]\ntexture = \"b\"\nscale = 2\n",
    );
    let (code, _, err) = hitex(&["render", &saved, "--size", "32x32", "-o", &png]);
    assert_eq!(code, 0, "{err}");
    let rpng = out_path(&d, "r.png");
    expect_error(
        &[
            "render", &saved, "--method", "raster", "--size", "32x32", "-o", &rpng,
        ],
        "is a .htex; --method raster needs every texture's mesh",
    );
    let bad = write(
        &d,
        "bad.toml",
        b"[[texture]]\nname = \"a\"\nmesh = \"a.obj\"\n\n[[instance]]\ntexture = \"b\"\n",
    );
    let o = out_path(&d, "bad.png");
    expect_error(
        &["render", &bad, "-o", &o],
        "bad.toml:5: instance 0: no texture named \"b\"",
    );
    let missing = write(
        &d,
        "missing.toml",
        b"[[texture]]\nname = \"a\"\nmesh = \"nope.obj\"\n\n[[instance]]\ntexture = \"a\"\n",
    );
    expect_error(&["render", &missing, "-o", &o], "no such file");
    let junk = write(&d, "junk.toml", b"[[texture]\nname = 1\n");
    expect_error(&["stats", &junk], "junk.toml:1:");
    expect_error(&["gen", "grove", "--count", "0", "-o", &g], "--count 0");
    expect_error(&["gen", "grove", "--count", "3", "-o", &o], "ends in .toml");
}

fn out_path(d: &Path, name: &str) -> String {
    d.join(name).to_str().unwrap().to_string()
}

/// FNV-1a over a file's bytes (the .htex checksum's hash), for the golden outputs.
fn file_hash(path: &str) -> String {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let h = bytes.iter().fold(0xcbf29ce484222325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x100000001b3)
    });
    format!("{h:016x}")
}

/// The outputs of the commands a user runs, as hashes recorded before the library refactor
/// (issue "hitex as a library": behaviour unchanged). A change in any stage's arithmetic, in the
/// .htex layout or in the image writers shows up here; a deliberate change re-records them.
#[test]
fn outputs_match_the_recorded_hashes() {
    let d = tmpdir("golden");
    let htex = out_path(&d, "b.htex");
    let run = |args: &[&str]| {
        let (code, _, err) = hitex(args);
        assert_eq!(code, 0, "{args:?}: {err}");
    };
    run(&[
        "build",
        "assets/bamboo.obj",
        "--resolution",
        "64",
        "-o",
        &htex,
    ]);
    let mut got = vec![("build 64".to_string(), file_hash(&htex))];
    let mut files: Vec<String> = Vec::new();
    let size = ["--size", "64x64"];
    let cases: &[(&str, &[&str])] = &[
        ("cone auto", &["assets/bamboo.obj", "--resolution", "64"]),
        (
            "cone level 1 shadows",
            &[
                "assets/bamboo.obj",
                "--resolution",
                "64",
                "--level",
                "1",
                "--shadows",
            ],
        ),
        (
            "cone exponential isotropic",
            &[
                "assets/bamboo.obj",
                "--resolution",
                "64",
                "--transmittance",
                "exponential",
                "--density",
                "isotropic",
            ],
        ),
        ("cone htex", &[&htex]),
        (
            "raster",
            &["assets/bamboo.obj", "--method", "raster", "--shadows"],
        ),
        (
            "reference",
            &[
                "assets/bamboo.obj",
                "--method",
                "reference",
                "--samples",
                "2",
            ],
        ),
    ];
    for (name, args) in cases {
        for ext in ["png", "exr"] {
            let out = out_path(&d, &format!("{}.{ext}", name.replace(' ', "_")));
            let mut a = vec!["render"];
            a.extend_from_slice(args);
            a.extend_from_slice(&size);
            a.extend_from_slice(&["-o", &out]);
            run(&a);
            got.push((format!("{name} {ext}"), file_hash(&out)));
            files.push(out);
        }
    }
    let grove = out_path(&d, "grove.toml");
    run(&["gen", "grove", "--count", "4", "-o", &grove]);
    let out = out_path(&d, "grove.exr");
    run(&["render", &grove, "--size", "64x64", "-o", &out]);
    got.push(("grove exr".to_string(), file_hash(&out)));
    files.push(out);
    let text: String = got.iter().map(|(n, h)| format!("{n}: {h}\n")).collect();
    eprintln!("{text}");
    let want = include_str!("golden_hashes.txt");
    if text == want {
        return;
    }
    // Another CPU may let llvmpipe round a few floats differently: then every image must still
    // match its recorded 8-bit picture (tests/golden/, the same outputs) on all but a few pixels,
    // and the pyramid must have the recorded voxels per level. A behaviour change fails both.
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    let want_lines: Vec<&str> = want.lines().collect();
    for (i, ((name, hash), line)) in got.iter().zip(&want_lines).enumerate() {
        if line.ends_with(hash.as_str()) {
            continue;
        }
        eprintln!("warning: {name}: hash differs from the recorded one; comparing with tolerance");
        if i == 0 {
            let p = hitex::texture::htex::load(Path::new(&htex)).unwrap();
            let voxels: Vec<String> = p.levels.iter().map(|l| l.voxels().to_string()).collect();
            let rec = std::fs::read_to_string(golden.join("build_64_voxels.txt")).unwrap();
            assert_eq!(
                voxels.join(" "),
                rec.trim(),
                "{name}: voxels per level differ"
            );
            continue;
        }
        let path = &files[i - 1];
        let png = if path.ends_with(".exr") {
            let (img, w, h) = hitex::render::image::load(Path::new(path)).unwrap();
            let p = format!("{path}.png");
            hitex::render::image::save(Path::new(&p), &img, w, h).unwrap();
            p
        } else {
            path.clone()
        };
        let stem = name
            .trim_end_matches(" exr")
            .trim_end_matches(" png")
            .replace(' ', "_");
        let a = image::open(&png).unwrap().to_rgba8();
        let b = image::open(golden.join(format!("{stem}.png")))
            .unwrap()
            .to_rgba8();
        assert_eq!(a.dimensions(), b.dimensions(), "{name}");
        let off = a
            .pixels()
            .zip(b.pixels())
            .filter(|(p, q)| (0..4).any(|c| (p[c] as i32 - q[c] as i32).abs() > 2))
            .count();
        assert!(
            off * 200 <= (a.width() * a.height()) as usize,
            "{name}: {off} pixels differ from tests/golden/{stem}.png by more than 2/255"
        );
    }
}

/// Every flag of every command has a help line, and `render --help` names every scene kind.
#[test]
fn every_flag_has_a_help_line() {
    let commands: &[&[&str]] = &[
        &["render"],
        &["view"],
        &["stats"],
        &["build"],
        &["compare"],
        &["bench"],
        &["gen", "bamboo"],
        &["gen", "grating"],
        &["gen", "leaves"],
        &["gen", "stand"],
        &["gen", "grove"],
    ];
    for cmd in commands {
        let mut args = cmd.to_vec();
        args.push("--help");
        let (code, text, err) = hitex(&args);
        assert_eq!(code, 0, "{args:?}: {err}");
        let lines: Vec<&str> = text.lines().collect();
        let mut options = 0;
        for (i, l) in lines.iter().enumerate() {
            let t = l.trim_start();
            if !(t.starts_with("--") || (t.starts_with('-') && t.len() > 1 && l.starts_with("  -")))
            {
                continue;
            }
            options += 1;
            // Help on the same line (after two spaces) or on the next, indented further.
            // (a line of only "[default: …]" is no help).
            let same = t.find("  ").map_or("", |j| t[j..].trim());
            let spec_end = if same.starts_with('[') { 0 } else { same.len() };
            let next = lines.get(i + 1).map_or("", |n| n.trim());
            let next_is_help = lines
                .get(i + 1)
                .is_some_and(|n| n.starts_with("          ") && !next.starts_with(['-', '[']));
            assert!(spec_end > 0 || next_is_help, "{args:?}: no help for `{t}`");
        }
        assert!(options >= 2, "{args:?}: parsed no options from\n{text}");
    }
    let (_, text, _) = hitex(&["render", "--help"]);
    for kind in [".obj", ".htex", ".toml"] {
        assert!(text.contains(kind), "render --help lacks {kind}");
    }
}

/// Small pages (`HITEX_PAGE_BYTES`) stand in for a device too small for the grid: its payload
/// may span at most `pages::MAX_PAGES` of them. An explicit resolution that does not fit is one
/// line naming the largest that does, before any payload work and with no file; `auto` lowers
/// itself to it and says so; a bad page size or binding cap is one line.
#[test]
fn what_does_not_fit_is_counted_before_the_payload() {
    let d = tmpdir("fit");
    let out = d.join("fit.png");
    let _ = std::fs::remove_file(&out);
    let run = |page: &str, args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_hitex"))
            .args(args)
            .env("XDG_RUNTIME_DIR", std::env::temp_dir())
            .env("HITEX_PAGE_BYTES", page)
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let o = out.to_str().unwrap();
    let render = ["render", "assets/bamboo.obj", "--size", "96x96", "-o", o];
    let explicit = [&render[..], &["--resolution", "384"]].concat();
    let (code, err) = run("262144", &explicit);
    assert_eq!(code, Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    let m: u32 = err
        .split("the largest resolution that fits is ")
        .nth(1)
        .unwrap_or_else(|| panic!("no largest resolution in: {err}"))
        .trim()
        .parse()
        .unwrap();
    assert!((192..384).contains(&m), "{err}");
    assert!(err.contains("at resolution 384, the pyramid's"), "{err}");
    assert!(!out.exists(), "a refused build wrote {o}");
    // That resolution builds and renders under the same cap.
    let ms = m.to_string();
    let at_m = [&render[..], &["--resolution", &ms]].concat();
    let (code, err) = run("262144", &at_m);
    assert_eq!(code, Some(0), "{err}");
    // Auto at a camera that asks for more lowers itself to m.
    let auto = [
        &render[..],
        &["--resolution", "auto", "--max-resolution", "384"],
    ]
    .concat();
    let auto: Vec<&str> = auto
        .iter()
        .map(|s| if *s == "96x96" { "512x512" } else { s })
        .collect();
    let (code, err) = run("262144", &auto);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains(&format!("--resolution auto chose {m} ")) && err.contains("384 would suit"),
        "{err}"
    );
    for bad in ["12", "5000", "lots"] {
        let (code, err) = run(bad, &explicit);
        assert_eq!(code, Some(2), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains("HITEX_PAGE_BYTES"), "{err}");
    }
    for bad in ["12", "4097", "lots"] {
        let o = Command::new(env!("CARGO_BIN_EXE_hitex"))
            .args(&explicit)
            .env("XDG_RUNTIME_DIR", std::env::temp_dir())
            .env("HITEX_MAX_BINDING", bad)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains("HITEX_MAX_BINDING"), "{err}");
    }
}

/// `render --trace X,Y` prints what the mirror's cone composited at that pixel: as a table, or in
/// `--json` beside the render's keys, with the shader's pixel to compare.
#[test]
fn trace_prints_the_pixels_march() {
    let d = tmpdir("trace");
    let ok = write(
        &d,
        "tet.obj",
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n",
    );
    let png = d.join("t.png");
    let base = [
        "render",
        ok.as_str(),
        "--resolution",
        "32",
        "--size",
        "16x16",
        "--trace",
        "8,8",
        "--trace",
        "0,0",
        "-o",
        png.to_str().unwrap(),
    ];
    let (code, out, err) = hitex(&base);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("pixel 8,8: mirror rgba") && out.contains("pixel 0,0:"),
        "{out}"
    );
    let mut json = base.to_vec();
    json.push("--json");
    let (code, out, err) = hitex(&json);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    let t = j["traces"].as_array().unwrap();
    assert_eq!(t.len(), 2);
    let centre = &t[0];
    let c = centre["composites"].as_array().unwrap();
    assert!(!c.is_empty(), "the tetrahedron covers the centre: {centre}");
    let alpha: f64 = c.iter().map(|c| c["alpha"].as_f64().unwrap()).sum();
    let (m, s) = (&centre["mirror_rgba"], &centre["shader_rgba"]);
    assert!((alpha - m[3].as_f64().unwrap()).abs() < 2e-3, "{centre}");
    for i in 0..4 {
        let (a, b) = (m[i].as_f64().unwrap(), s[i].as_f64().unwrap());
        assert!((a - b).abs() < 1e-3, "mirror {m} against shader {s}");
    }
    assert!(
        t[1]["composites"].as_array().unwrap().is_empty(),
        "the corner is empty"
    );
}

/// A small glTF 2.0 document (JSON) of one mesh — a few random leaves, positions as glTF's f32
/// — placed by `nodes` (glTF node objects), its buffer a data URI or, for a GLB, the binary
/// chunk. Returns (JSON, buffer bytes, the same mesh as OBJ text with the f32 positions exact).
fn gltf_doc(nodes: serde_json::Value, roots: &[usize], glb: bool) -> (String, Vec<u8>, String) {
    let (obj, _) = hitex::gen::clump::generate(40, 3, "none.mtl");
    let m = hitex::texture::mesh::Mesh::parse_obj("clump", obj.as_bytes(), None).unwrap();
    let pos: Vec<[f32; 3]> = m.positions.iter().map(|p| p.map(|c| c as f32)).collect();
    let mut bin: Vec<u8> = bytemuck::cast_slice(&pos).to_vec();
    let idx: Vec<u32> = m.triangles.iter().flatten().copied().collect();
    bin.extend_from_slice(bytemuck::cast_slice(&idx));
    let (lo, hi) = pos
        .iter()
        .fold(([f32::MAX; 3], [f32::MIN; 3]), |(l, h), p| {
            (
                [0, 1, 2].map(|i| l[i].min(p[i])),
                [0, 1, 2].map(|i| h[i].max(p[i])),
            )
        });
    let mut buffer = serde_json::json!({ "byteLength": bin.len() });
    if !glb {
        buffer["uri"] = format!(
            "data:application/octet-stream;base64,{}",
            hitex::render::gltf::base64_encode(&bin)
        )
        .into();
    }
    let doc = serde_json::json!({
        "asset": { "version": "2.0" },
        "scene": 0,
        "scenes": [{ "nodes": roots }],
        "nodes": nodes,
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0 }, "indices": 1, "material": 0 }] }],
        "materials": [{ "pbrMetallicRoughness": { "baseColorFactor": [0.8, 0.8, 0.8, 1.0] }, "doubleSided": true }],
        "buffers": [buffer],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": pos.len() * 12 },
            { "buffer": 0, "byteOffset": pos.len() * 12, "byteLength": idx.len() * 4 }
        ],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": pos.len(), "type": "VEC3", "min": lo, "max": hi },
            { "bufferView": 1, "componentType": 5125, "count": idx.len(), "type": "SCALAR" }
        ]
    });
    let mut text = String::new();
    for p in &pos {
        text += &format!("v {:?} {:?} {:?}\n", p[0] as f64, p[1] as f64, p[2] as f64);
    }
    for t in &m.triangles {
        text += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    (doc.to_string(), bin, text)
}

/// Three placements of one glTF mesh — a TRS node, and a matrix node under a translated parent —
/// render byte-identically (PNG and EXR) to the scene file that names the same mesh as OBJ and
/// places it by the same world matrices, from `.gltf` (data URI) and `.glb` alike; the mesh is
/// one texture with three instances.
#[test]
fn a_multi_node_gltf_renders_as_its_scene_file() {
    let d = tmpdir("gltf");
    let nodes = serde_json::json!([
        { "mesh": 0 },
        { "mesh": 0, "translation": [1.25, 0.0, 0.0], "scale": [0.5, 0.5, 0.5] },
        { "translation": [0.0, 0.25, 0.0], "children": [3] },
        { "mesh": 0, "matrix": [0.0, 0.0, -2.0, 0.0, 0.0, 2.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.5, 1.0] }
    ]);
    let (json, bin, obj) = gltf_doc(nodes.clone(), &[0, 1, 2], false);
    let gltf = write(&d, "leaves.gltf", json.as_bytes());
    let (json_b, bin_b, _) = gltf_doc(nodes, &[0, 1, 2], true);
    let glb_path = write(&d, "leaves.glb", &glb(&json_b, &bin_b));
    assert_eq!(bin, bin_b);
    write(&d, "leaves.obj", obj.as_bytes());
    let toml = write(
        &d,
        "leaves.toml",
        br#"[[texture]]
name = "leaves"
mesh = "leaves.obj"
[[instance]]
texture = "leaves"
[[instance]]
texture = "leaves"
matrix = [0.5, 0, 0, 0, 0, 0.5, 0, 0, 0, 0, 0.5, 0, 1.25, 0, 0, 1]
[[instance]]
texture = "leaves"
matrix = [0, 0, -2, 0, 0, 2, 0, 0, 2, 0, 0, 0, -1, 0.25, 0.5, 1]
"#,
    );
    let mut images = Vec::new();
    for (tag, scene) in [("toml", &toml), ("gltf", &gltf), ("glb", &glb_path)] {
        for ext in ["png", "exr"] {
            let out = d.join(format!("{tag}.{ext}"));
            let (code, _, err) = hitex(&[
                "render",
                scene,
                "--resolution",
                "64",
                "--size",
                "64x64",
                "--out",
                out.to_str().unwrap(),
            ]);
            assert_eq!(code, 0, "{tag}: {err}");
            assert!(!err.contains("warning"), "{tag}: {err}");
            images.push((tag, ext, std::fs::read(&out).unwrap()));
        }
        let (code, _, err) = hitex(&["stats", scene, "--resolution", "64"]);
        assert_eq!(code, 0, "{tag}: {err}");
        let s = hitex::render::textures::Textures::load(Path::new(scene)).unwrap();
        assert_eq!((s.textures.len(), s.instances.len()), (1, 3), "{tag}");
    }
    for (tag, ext, bytes) in &images[2..] {
        let base = &images
            .iter()
            .find(|i| i.0 == "toml" && i.1 == *ext)
            .unwrap()
            .2;
        assert!(
            bytes == base,
            "{tag}.{ext} differs from the scene file's image"
        );
    }
    // As a scene file's mesh, the glTF is its placements merged: one texture whose triangles
    // fill the three instances' world box.
    let merged = write(
        &d,
        "merged.toml",
        b"[[texture]]\nname = \"all\"\nmesh = \"leaves.glb\"\n[[instance]]\ntexture = \"all\"\n",
    );
    let m = hitex::render::textures::Textures::load(Path::new(&merged)).unwrap();
    let three = hitex::render::textures::Textures::load(Path::new(&toml)).unwrap();
    let mesh = m.textures[0].mesh.as_ref().unwrap();
    let one = three.textures[0].mesh.as_ref().unwrap();
    assert_eq!(mesh.triangles.len(), 3 * one.triangles.len());
    let (lo, hi) = mesh.bbox().unwrap();
    let (wlo, whi) = three.world_box();
    for a in 0..3 {
        assert!((lo[a] - wlo[a]).abs() < 1e-6 && (hi[a] - whi[a]).abs() < 1e-6);
    }
    // `build` writes one .htex per mesh and a scene file placing them; rendered from the same
    // camera (a .htex has no triangles to fit a default camera to) it is the glTF's image.
    let built = d.join("built.toml");
    let (code, _, err) = hitex(&[
        "build",
        &glb_path,
        "--resolution",
        "64",
        "-o",
        built.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(d.join("built.0.htex").exists());
    let mut same = Vec::new();
    for scene in [built.to_str().unwrap(), &glb_path] {
        let out = d.join("same.png");
        let view = ["--eye", "3,2,4", "--target", "0,0.5,0", "--size", "48x48"];
        let (code, _, err) = hitex(
            &[
                &[
                    "render",
                    scene,
                    "--resolution",
                    "64",
                    "--out",
                    out.to_str().unwrap(),
                ][..],
                &view,
            ]
            .concat(),
        );
        assert_eq!(code, 0, "{err}");
        same.push(std::fs::read(&out).unwrap());
    }
    assert!(
        same[0] == same[1],
        "the built scene renders differently from the glTF"
    );
    expect_error(
        &[
            "build",
            &glb_path,
            "-o",
            d.join("one.htex").to_str().unwrap(),
        ],
        "give -o OUT.toml",
    );
    let out = d.join("merged.png");
    let (code, _, err) = hitex(&[
        "render",
        &merged,
        "--size",
        "32x32",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
}

/// Bad glTF input: one line, exit 2 — URIs leaving the folder or absolute, a missing buffer,
/// lines, a GLB whose chunk length lies, a non-uniform scale, an index past the vertices; and
/// what the renderer ignores is one warning line each, the render going on.
#[test]
fn bad_gltf_input_is_one_line() {
    let d = tmpdir("gltf-bad");
    let nodes = serde_json::json!([{ "mesh": 0 }]);
    let (json, bin, _) = gltf_doc(nodes, &[0], false);
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
        f(&mut v);
        v.to_string()
    };
    std::fs::write(d.join("data.bin"), &bin).unwrap();
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "up.gltf",
            edit(&|v| v["buffers"][0]["uri"] = "../data.bin".into()),
            "leaves the asset's folder",
        ),
        (
            "abs.gltf",
            edit(&|v| v["buffers"][0]["uri"] = "/etc/passwd".into()),
            "leaves the asset's folder",
        ),
        (
            "scheme.gltf",
            edit(&|v| v["buffers"][0]["uri"] = "file:///etc/passwd".into()),
            "leaves the asset's folder",
        ),
        (
            "missing.gltf",
            edit(&|v| v["buffers"][0]["uri"] = "nothing.bin".into()),
            "no such file",
        ),
        (
            "lines.gltf",
            edit(&|v| v["meshes"][0]["primitives"][0]["mode"] = 1.into()),
            "triangles only",
        ),
        (
            "points.gltf",
            edit(&|v| v["meshes"][0]["primitives"][0]["mode"] = 0.into()),
            "triangles only",
        ),
        (
            "stretch.gltf",
            edit(&|v| v["nodes"][0]["scale"] = serde_json::json!([1.0, 2.0, 1.0])),
            "non-uniform scale",
        ),
        (
            "short.gltf",
            edit(&|v| v["buffers"][0]["byteLength"] = 1_000_000.into()),
            "holds",
        ),
        (
            "sparse.gltf",
            edit(&|v| {
                // A billion positions from a sparse accessor without a buffer view.
                v["accessors"][0] = serde_json::json!({
                    "componentType": 5126, "count": 1_000_000_000u64, "type": "VEC3",
                    "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 1.0],
                    "sparse": { "count": 1, "indices": { "bufferView": 1, "componentType": 5125 },
                                "values": { "bufferView": 0 } }
                });
            }),
            "more than the file's",
        ),
        (
            "nomesh.gltf",
            edit(&|v| v["nodes"][0] = serde_json::json!({})),
            "no node of the scene places a mesh",
        ),
        (
            "notjson.gltf",
            "{ \"asset\": ".into(),
            "not a valid glTF 2.0 file",
        ),
    ];
    for (file, body, needle) in &cases {
        let p = write(&d, file, body.as_bytes());
        let out = d.join("x.png");
        expect_error(
            &[
                "render",
                &p,
                "--size",
                "32x32",
                "--out",
                out.to_str().unwrap(),
            ],
            needle,
        );
    }
    // A node hierarchy that is no forest: a node its own child twice over (a cycle that
    // doubles each level), and a node with two parents.
    for (file, nodes, roots) in [
        (
            "cycle.gltf",
            serde_json::json!([{ "mesh": 0, "children": [1, 1] }, { "children": [0] }]),
            vec![0],
        ),
        (
            "twice.gltf",
            serde_json::json!([{ "children": [2] }, { "children": [2] }, { "mesh": 0 }]),
            vec![0, 1],
        ),
    ] {
        let body = edit(&|v| {
            v["nodes"] = nodes.clone();
            v["scenes"][0]["nodes"] = roots.clone().into();
        });
        let p = write(&d, file, body.as_bytes());
        expect_error(&["stats", &p], "is reached twice");
    }
    // More meshes than the cone march's texture table holds: said before building.
    let many = edit(&|v| {
        let m = v["meshes"][0].clone();
        v["meshes"] = serde_json::Value::Array(vec![m; 17]);
        v["nodes"] = (0..17).map(|i| serde_json::json!({ "mesh": i })).collect();
        v["scenes"][0]["nodes"] = (0..17).collect();
    });
    let p = write(&d, "many.gltf", many.as_bytes());
    let out = d.join("m.png");
    expect_error(
        &[
            "render",
            &p,
            "--size",
            "32x32",
            "--out",
            out.to_str().unwrap(),
        ],
        "the cone march takes at most 16",
    );
    // An index past the vertices: the last index made huge.
    let mut b2 = bin.clone();
    let n = b2.len();
    b2[n - 4..].copy_from_slice(&u32::MAX.to_le_bytes());
    std::fs::write(d.join("bad_index.bin"), &b2).unwrap();
    let p = write(
        &d,
        "bad_index.gltf",
        edit(&|v| v["buffers"][0]["uri"] = "bad_index.bin".into()).as_bytes(),
    );
    expect_error(&["stats", &p], "names a vertex past");
    // A GLB whose JSON chunk claims more bytes than the file has.
    let mut g = glb(&json, &bin);
    g[12..16].copy_from_slice(&(1u32 << 30).to_le_bytes());
    let p = write(&d, "lying.glb", &g);
    expect_error(&["stats", &p], "not a valid glTF 2.0 file");
    // Ignored features warn, once each, and the render goes on.
    let p = write(
        &d,
        "textured.gltf",
        edit(&|v| {
            v["materials"][0]["emissiveFactor"] = serde_json::json!([1.0, 0.5, 0.0]);
            // The positions stand in for normals: what matters is that NORMAL is there.
            v["meshes"][0]["primitives"][0]["attributes"]["NORMAL"] = 0.into();
            v["materials"][0]["alphaMode"] = "MASK".into();
            v["materials"][0]["doubleSided"] = false.into();
        })
        .as_bytes(),
    );
    let warnings = render_warnings(&d, &p);
    assert_eq!(warnings.len(), 3, "{warnings:?}");
    assert!(warnings[2].contains("1 primitives' NORMAL"), "{warnings:?}");
    assert!(
        warnings[0].contains("alphaMode MASK, emission ignored"),
        "{warnings:?}"
    );
    assert!(warnings[1].contains("render two-sided"), "{warnings:?}");
}

/// Renders `scene` (16×16 into `dir`), which must succeed, and returns its warning lines.
fn render_warnings(dir: &Path, scene: &str) -> Vec<String> {
    let out = dir.join("warned.png");
    let (code, _, err) = hitex(&[
        "render",
        scene,
        "--size",
        "16x16",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    err.lines()
        .filter(|l| l.contains("warning"))
        .map(str::to_string)
        .collect()
}

/// An OBJ whose material has texture maps or transparency renders (with Kd) and says, in one
/// warning line, what it ignored; a material no face uses says nothing.
#[test]
fn obj_texture_maps_are_named_as_ignored() {
    let d = tmpdir("objmaps");
    write(
        &d,
        "m.mtl",
        b"newmtl leaf\nKd 0.2 0.6 0.1\nmap_Kd leaf.png\nmap_d leaf_alpha.png\nd 0.5\nnewmtl unused\nmap_Kd x.png\n",
    );
    let obj = write(
        &d,
        "m.obj",
        b"mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl leaf\nf 1 2 3\n",
    );
    let w = render_warnings(&d, &obj);
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].contains(
            "material 'leaf': map_Kd (the faces have no vt), map_d leaf_alpha.png, d < 1 (transparency) ignored"
        ),
        "{w:?}"
    );
}

/// A unit quad in the xy plane cut into 8×8 cells (128 triangles), UVs = xy, its material's
/// baseColorTexture the image at `image` (a glTF image object) with `sampler` and, when given,
/// a KHR_texture_transform.
fn textured_quad(
    image: serde_json::Value,
    sampler: serde_json::Value,
    transform: Option<serde_json::Value>,
) -> String {
    let mut pos = Vec::new();
    let mut uv = Vec::new();
    for j in 0..9 {
        for i in 0..9 {
            let (x, y) = (i as f32 / 8.0, j as f32 / 8.0);
            pos.push([x, y, 0.0f32]);
            uv.push([x, y]);
        }
    }
    let mut idx: Vec<u32> = Vec::new();
    for j in 0..8u32 {
        for i in 0..8u32 {
            let a = j * 9 + i;
            idx.extend([a, a + 1, a + 10, a, a + 10, a + 9]);
        }
    }
    let mut bin: Vec<u8> = bytemuck::cast_slice(&pos).to_vec();
    bin.extend_from_slice(bytemuck::cast_slice(&uv));
    bin.extend_from_slice(bytemuck::cast_slice(&idx));
    let mut info = serde_json::json!({ "index": 0 });
    if let Some(t) = &transform {
        info["extensions"] = serde_json::json!({ "KHR_texture_transform": t });
    }
    let mut doc = serde_json::json!({
        "asset": { "version": "2.0" },
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0 }],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0, "TEXCOORD_0": 1 }, "indices": 2, "material": 0 }] }],
        "materials": [{ "pbrMetallicRoughness": { "baseColorTexture": info }, "doubleSided": true }],
        "textures": [{ "source": 0, "sampler": 0 }],
        "samplers": [sampler],
        "images": [image],
        "buffers": [{ "byteLength": bin.len(), "uri": format!("data:application/octet-stream;base64,{}", hitex::render::gltf::base64_encode(&bin)) }],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": 81 * 12 },
            { "buffer": 0, "byteOffset": 81 * 12, "byteLength": 81 * 8 },
            { "buffer": 0, "byteOffset": 81 * 20, "byteLength": idx.len() * 4 }
        ],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": 81, "type": "VEC3", "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0] },
            { "bufferView": 1, "componentType": 5126, "count": 81, "type": "VEC2" },
            { "bufferView": 2, "componentType": 5125, "count": idx.len(), "type": "SCALAR" }
        ]
    });
    if transform.is_some() {
        doc["extensionsUsed"] = serde_json::json!(["KHR_texture_transform"]);
    }
    doc.to_string()
}

/// A base colour map gives each triangle the alpha-weighted mean of the texels it covers
/// (sRGB decoded): a 2×1 map, red | green, on the 8×8-cell quad makes the left half's triangles
/// red and the right half's green; KHR_texture_transform's offset by half a map under Repeat
/// swaps them, and ClampToEdge keeps UVs past the edge on the edge texel; transparent texels
/// do not count. Bad maps are one line: missing, corrupt, over 16384 a side by header.
#[test]
fn base_colour_maps_colour_the_triangles() {
    let d = tmpdir("gltf-maps");
    write(
        &d,
        "rg.png",
        &png(2, 1, |x, _| {
            if x == 0 {
                [255, 0, 0, 255]
            } else {
                [0, 255, 0, 255]
            }
        }),
    );
    let albedo = |json: &str, file: &str| {
        let p = write(&d, file, json.as_bytes());
        let s = hitex::render::textures::Textures::load(Path::new(&p)).unwrap();
        assert!(
            s.warnings.iter().all(|w| !w.contains("extension")),
            "{:?}",
            s.warnings
        );
        let m = s.textures[0].mesh.clone().unwrap();
        (0..m.triangles.len())
            .map(|f| {
                let cx: f64 = m.triangles[f]
                    .iter()
                    .map(|&v| m.positions[v as usize][0])
                    .sum::<f64>()
                    / 3.0;
                (cx, m.face_albedo[f])
            })
            .collect::<Vec<_>>()
    };
    let repeat = serde_json::json!({ "wrapS": 10497, "wrapT": 10497 });
    let img = serde_json::json!({ "uri": "rg.png" });
    for (cx, a) in albedo(
        &textured_quad(img.clone(), repeat.clone(), None),
        "plain.gltf",
    ) {
        let want = if cx < 0.5 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        assert!(
            a.iter().zip(want).all(|(a, w)| (a - w).abs() < 1e-6),
            "x {cx}: {a:?}"
        );
    }
    let shift = Some(serde_json::json!({ "offset": [0.5, 0.0] }));
    for (cx, a) in albedo(
        &textured_quad(img.clone(), repeat, shift.clone()),
        "shift.gltf",
    ) {
        let want = if cx < 0.5 {
            [0.0, 1.0, 0.0]
        } else {
            [1.0, 0.0, 0.0]
        };
        assert!(
            a.iter().zip(want).all(|(a, w)| (a - w).abs() < 1e-6),
            "x {cx}: {a:?}"
        );
    }
    let clamp = serde_json::json!({ "wrapS": 33071, "wrapT": 33071 });
    for (cx, a) in albedo(&textured_quad(img, clamp, shift), "clamp.gltf") {
        // Shifted by half a map, u runs over [0.5, 1.5]: past 1 it stays on the edge texel,
        // green, so the whole quad is green.
        let want = [0.0, 1.0, 0.0];
        assert!(
            a.iter().zip(want).all(|(a, w)| (a - w).abs() < 1e-6),
            "x {cx}: {a:?}"
        );
    }
    // Grey 128 is sRGB: linear 0.2158; a transparent half does not dilute the colour.
    write(
        &d,
        "grey.png",
        &png(2, 1, |x, _| {
            if x == 0 {
                [128, 128, 128, 255]
            } else {
                [255, 255, 255, 0]
            }
        }),
    );
    let sampler = serde_json::json!({});
    for (_, a) in albedo(
        &textured_quad(
            serde_json::json!({ "uri": "grey.png" }),
            sampler.clone(),
            None,
        ),
        "grey.gltf",
    ) {
        assert!((a[0] - 0.2158).abs() < 1e-3, "{a:?}");
    }
    // JPEG too (solid sRGB 200, 100, 50: lossy, so within a few levels).
    let jpg = image::RgbImage::from_pixel(8, 8, image::Rgb([200, 100, 50]));
    let mut bytes = std::io::Cursor::new(Vec::new());
    jpg.write_to(&mut bytes, image::ImageFormat::Jpeg).unwrap();
    write(&d, "solid.jpg", bytes.get_ref());
    let want = [200u8, 100, 50].map(hitex::texture::albedo_map::srgb_to_linear);
    for (_, a) in albedo(
        &textured_quad(
            serde_json::json!({ "uri": "solid.jpg" }),
            sampler.clone(),
            None,
        ),
        "jpeg.gltf",
    ) {
        assert!(
            a.iter().zip(want).all(|(a, w)| (a - w).abs() < 0.02),
            "{a:?} {want:?}"
        );
    }
    // Bad maps.
    write(&d, "corrupt.png", &png(4, 4, |_, _| [1, 2, 3, 4])[..40]);
    let mut huge = png(1, 1, |_, _| [0, 0, 0, 255]);
    huge[16..20].copy_from_slice(&100_000u32.to_be_bytes());
    huge[20..24].copy_from_slice(&100_000u32.to_be_bytes());
    // The IHDR chunk's CRC (over its type and data), so the header itself is valid.
    let crc = huge[12..29].iter().fold(!0u32, |mut c, &b| {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                (c >> 1) ^ 0xedb8_8320
            } else {
                c >> 1
            };
        }
        c
    });
    huge[29..33].copy_from_slice(&(!crc).to_be_bytes());
    write(&d, "huge.png", &huge);
    for (uri, needle) in [
        ("none.png", "no such file"),
        ("corrupt.png", "corrupt image"),
        ("huge.png", "at most 16384 texels a side"),
        ("../rg.png", "leaves the asset's folder"),
    ] {
        let p = write(
            &d,
            "bad.gltf",
            textured_quad(serde_json::json!({ "uri": uri }), sampler.clone(), None).as_bytes(),
        );
        expect_error(&["stats", &p], needle);
    }
}

/// OBJ `map_Kd`, relative to the OBJ's folder: each face takes the map's mean over its `vt`
/// (v up the image), times Kd; a map or an `mtllib` outside the folder is one line.
#[test]
fn obj_map_kd_colours_the_faces() {
    let d = tmpdir("objkd");
    // Top row red, bottom row green: OBJ's v = 1 is the image's first row.
    write(
        &d,
        "tb.png",
        &png(1, 2, |_, y| {
            if y == 0 {
                [255, 0, 0, 255]
            } else {
                [0, 255, 0, 255]
            }
        }),
    );
    write(&d, "m.mtl", b"newmtl t\nKd 1 1 0.5\nmap_Kd tb.png\n");
    let mut obj = String::from("mtllib m.mtl\nusemtl t\n");
    for j in 0..5 {
        for i in 0..5 {
            obj += &format!(
                "v {} {} 0\nvt {} {}\n",
                i as f64 / 4.0,
                j as f64 / 4.0,
                i as f64 / 4.0,
                j as f64 / 4.0
            );
        }
    }
    for j in 0..4 {
        for i in 0..4 {
            let a = j * 5 + i + 1;
            obj += &format!(
                "f {a}/{a} {}/{} {}/{}\nf {a}/{a} {}/{} {}/{}\n",
                a + 1,
                a + 1,
                a + 6,
                a + 6,
                a + 6,
                a + 6,
                a + 5,
                a + 5
            );
        }
    }
    let p = write(&d, "m.obj", obj.as_bytes());
    let m = hitex::texture::mesh::Mesh::load_obj(Path::new(&p)).unwrap();
    for (f, t) in m.triangles.iter().enumerate() {
        let cy: f64 = t.iter().map(|&v| m.positions[v as usize][1]).sum::<f64>() / 3.0;
        let want = if cy > 0.5 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        assert_eq!(m.face_albedo[f], want, "face {f} at y {cy}");
    }
    let w = m.warnings.join("\n");
    assert!(
        w.contains("map_Kd's variation inside a face (each takes its mean) ignored"),
        "{w}"
    );
    write(&d, "out.mtl", b"newmtl t\nKd 1 1 1\nmap_Kd ../tb.png\n");
    let p = write(&d, "out.obj", obj.replace("m.mtl", "out.mtl").as_bytes());
    expect_error(&["stats", &p], "leaves the asset's folder");
    let p = write(&d, "up.obj", obj.replace("m.mtl", "../m.mtl").as_bytes());
    expect_error(&["stats", &p], "leaves the asset's folder");
}
