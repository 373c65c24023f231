//! The viewer in a real window on a virtual X server (`xvfb-run`, which scripts/test.sh installs):
//! the screenshot shows the scene, two LOD biases give different pictures, and with no display
//! `hitex view` says so in one line and exits 2.

#[path = "common/mod.rs"]
mod common;

use std::path::PathBuf;
use std::process::Command;

/// Xvfb and the xkbcommon-x11 library winit loads at run time (scripts/test.sh installs both).
fn have_xvfb() -> bool {
    let xkb = Command::new("ldconfig")
        .arg("-p")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).contains("libxkbcommon-x11.so.0"))
        .unwrap_or(false);
    xkb && Command::new("xvfb-run").arg("--help").output().is_ok()
}

/// Screenshot of the bamboo at `bias`; the RGBA pixels and width.
fn shot(dir: &std::path::Path, bias: &str) -> (Vec<u8>, u32, u32) {
    let bamboo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/bamboo.obj");
    shot_of(dir, &bamboo, bias)
}

fn shot_of(dir: &std::path::Path, scene: &std::path::Path, bias: &str) -> (Vec<u8>, u32, u32) {
    let out = dir.join(format!("view{bias}.png"));
    let bamboo = scene;
    let o = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 1024x768x24"])
        .arg(env!("CARGO_BIN_EXE_hitex"))
        .args([
            "view",
            bamboo.to_str().unwrap(),
            "--resolution",
            "96",
            "--size",
            "480x320",
        ])
        .args([
            "--lod-bias",
            bias,
            "--frames",
            "3",
            "--screenshot",
            out.to_str().unwrap(),
        ])
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "hitex view failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let img = image::open(&out).unwrap().to_rgba8();
    (img.as_raw().clone(), img.width(), img.height())
}

#[test]
fn the_viewer_shows_the_scene_and_its_lod_slider_works() {
    if !have_xvfb() {
        common::cannot_run(
            "xvfb-run or libxkbcommon-x11 not found (scripts/test.sh installs them)",
        );
        return;
    }
    let d = std::env::temp_dir().join(format!("hitex-view-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let (a, w, h) = shot(&d, "0");
    let (b, _, _) = shot(&d, "3");
    assert_eq!((w, h), (480, 320));
    // Right of the panel: the background is one flat colour (the top-right pixel); the scene is
    // whatever differs from it.
    let px = |img: &[u8], x: u32, y: u32| {
        let i = 4 * (y * w + x) as usize;
        [img[i], img[i + 1], img[i + 2]]
    };
    let bg = px(&a, w - 1, 0);
    let (mut scene, mut total, mut differ) = (0, 0, 0);
    for y in 0..h {
        for x in w / 2..w {
            total += 1;
            let (pa, pb) = (px(&a, x, y), px(&b, x, y));
            let far = |p: [u8; 3]| (0..3).any(|c| (p[c] as i32 - bg[c] as i32).abs() > 12);
            if far(pa) {
                scene += 1;
            }
            if (0..3).any(|c| (pa[c] as i32 - pb[c] as i32).abs() > 12) {
                differ += 1;
            }
        }
    }
    let frac = scene as f64 / total as f64;
    eprintln!(
        "scene covers {:.1}% of the right half; bias 0 vs 3 differ on {differ} pixels",
        100.0 * frac
    );
    assert!(frac > 0.03, "the screenshot shows no scene ({frac})");
    assert!(
        differ > 50,
        "LOD bias 0 and 3 look the same ({differ} pixels differ)"
    );
}

/// A scene file of instances (a small grove) in the viewer: the screenshot shows it.
#[test]
fn the_viewer_takes_a_scene_file() {
    if !have_xvfb() {
        common::cannot_run(
            "xvfb-run or libxkbcommon-x11 not found (scripts/test.sh installs them)",
        );
        return;
    }
    let d = std::env::temp_dir().join(format!("hitex-view-grove-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let scene = d.join("grove.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_hitex"))
        .args([
            "gen",
            "grove",
            "--count",
            "4",
            "-o",
            scene.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (a, w, h) = shot_of(&d, &scene, "0");
    let bg = [
        a[4 * (w - 1) as usize],
        a[4 * (w - 1) as usize + 1],
        a[4 * (w - 1) as usize + 2],
    ];
    let mut scene_px = 0;
    for y in 0..h {
        for x in w / 2..w {
            let i = 4 * (y * w + x) as usize;
            if (0..3).any(|c| (a[i + c] as i32 - bg[c] as i32).abs() > 12) {
                scene_px += 1;
            }
        }
    }
    let frac = scene_px as f64 / (h * w / 2) as f64;
    eprintln!("the grove covers {:.1}% of the right half", 100.0 * frac);
    assert!(frac > 0.05, "the screenshot shows no grove ({frac})");
}

#[test]
fn no_display_is_one_clear_line() {
    let o = Command::new(env!("CARGO_BIN_EXE_hitex"))
        .args(["view", "--screenshot", "/tmp/never.png"])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(
        err.lines().filter(|l| !l.trim().is_empty()).count(),
        1,
        "{err}"
    );
    assert!(err.contains("no display"), "{err}");
}

/// Idle, the viewer sleeps: once its first frames are drawn it uses (almost) no CPU.
#[test]
fn an_idle_viewer_uses_no_cpu() {
    if !have_xvfb() || Command::new("Xvfb").arg("-help").output().is_err() {
        common::cannot_run("Xvfb or libxkbcommon-x11 not found (scripts/test.sh installs them)");
        return;
    }
    // Far from the numbers xvfb-run -a picks (99 and up, one per run).
    let n = 600 + std::process::id() % 300;
    let display = format!(":{n}");
    let mut x = Command::new("Xvfb")
        .args([
            display.as_str(),
            "-screen",
            "0",
            "800x600x24",
            "-nolisten",
            "tcp",
        ])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Xvfb is up once its socket exists (a fixed wait was too short beside the other tests on
    // a loaded machine: the viewer found no display and exited).
    let socket = PathBuf::from(format!("/tmp/.X11-unix/X{n}"));
    let up = std::time::Instant::now();
    while !socket.exists() && up.elapsed().as_secs() < 30 {
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let log = std::env::temp_dir().join(format!("hitex-idle-view-{}.log", std::process::id()));
    let bamboo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/bamboo.obj");
    let mut v = Command::new(env!("CARGO_BIN_EXE_hitex"))
        .args([
            "view",
            bamboo.to_str().unwrap(),
            "--resolution",
            "64",
            "--size",
            "320x240",
        ])
        .env("DISPLAY", &display)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let cpu = |pid: u32| -> f64 {
        let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
        let f: Vec<&str> = s
            .rsplit(')')
            .next()
            .unwrap_or("")
            .split_whitespace()
            .collect();
        let ticks: f64 = f.get(11).and_then(|u| u.parse().ok()).unwrap_or(0.0)
            + f.get(12).and_then(|u| u.parse().ok()).unwrap_or(0.0);
        ticks / 100.0
    };
    // It builds, opens the window and draws (how long that takes depends on the machine); then it
    // must go quiet: some 2-second window within 60 s in which it uses under 0.1 s of CPU.
    let start = std::time::Instant::now();
    let mut quiet = None;
    let mut last = (start, cpu(v.id()));
    let mut alive = true;
    while start.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(500));
        if v.try_wait().unwrap().is_some() {
            alive = false;
            break;
        }
        let now = (std::time::Instant::now(), cpu(v.id()));
        if now.0 - last.0 >= std::time::Duration::from_secs(2) {
            if now.1 - last.1 < 0.1 {
                quiet = Some(now.1 - last.1);
                break;
            }
            last = now;
        }
    }
    let _ = v.kill();
    let _ = v.wait();
    let _ = x.kill();
    let _ = x.wait();
    assert!(
        alive,
        "the viewer exited on its own: {}",
        std::fs::read_to_string(&log).unwrap_or_default()
    );
    let _ = std::fs::remove_file(&log);
    let q = quiet.expect("the viewer never went quiet: it keeps redrawing while idle");
    eprintln!(
        "idle viewer: {q:.2} s of CPU in 2 s (quiet after {:.1} s)",
        start.elapsed().as_secs_f64()
    );
}
