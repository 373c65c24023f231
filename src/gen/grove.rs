//! `hitex gen grove`: a scene file of bamboo clumps on a hillside, with the meshes it names.

use crate::error::Result;
use crate::gen::rng::SplitMix64;
use std::fmt::Write as _;
use std::path::Path;

/// The ground under the grove: height at (x, z) of a hillside `width` across, rising toward −z
/// with two soft bumps.
pub fn grove_height(x: f64, z: f64, width: f64) -> f64 {
    let u = x / width;
    let v = z / width;
    width * (-0.18 * v + 0.03 * (6.0 * u).sin() * (5.0 * v).cos() + 0.02 * (9.0 * u + 3.0).cos())
}

/// `hitex gen grove`: the scene text, the ground mesh (OBJ) and its MTL for `count` bamboo
/// clumps, on a stratified jittered grid (about 2 units apart) over a hillside, each turned about
/// the vertical, tilted up to 4°, scaled 0.8–1.25 and tinted. `stem` names the files the scene
/// refers to (`{stem}.bamboo.obj`, `{stem}.ground.obj`).
pub fn grove(count: u32, seed: u64, stem: &str) -> (String, String, String) {
    let mut rng = SplitMix64(seed ^ 0x0067_726f_7665);
    let side = (count as f64).sqrt().ceil().max(1.0) as u32;
    let spacing = 2.0;
    let width = side as f64 * spacing;
    let mut scene = String::new();
    let _ = writeln!(
        scene,
        "# hitex grove: {count} bamboo clumps on a hillside, seed {seed}\n"
    );
    // No resolutions: each texture's is chosen from the camera (`--resolution auto`).
    let _ = writeln!(
        scene,
        "[[texture]]\nname = \"bamboo\"\nmesh = \"{stem}.bamboo.obj\"\n"
    );
    let _ = writeln!(
        scene,
        "[[texture]]\nname = \"ground\"\nmesh = \"{stem}.ground.obj\"\n"
    );
    let _ = writeln!(scene, "[[instance]]\ntexture = \"ground\"\n");
    // Cells in a random order, the first `count` planted: the grove thins out evenly when count
    // is not a square.
    let mut cells: Vec<u32> = (0..side * side).collect();
    for i in (1..cells.len()).rev() {
        let j = rng.below(i as u64 + 1) as usize;
        cells.swap(i, j);
    }
    let mut planted: Vec<u32> = cells[..count as usize].to_vec();
    planted.sort_unstable();
    for c in planted {
        let (cx, cz) = ((c % side) as f64, (c / side) as f64);
        let x = (cx + rng.range(0.2, 0.8)) * spacing - width / 2.0;
        let z = (cz + rng.range(0.2, 0.8)) * spacing - width / 2.0;
        let y = grove_height(x, z, width) - 0.05;
        let rot = [
            rng.range(-4.0, 4.0),
            rng.range(0.0, 360.0),
            rng.range(-4.0, 4.0),
        ];
        let scale = rng.range(0.8, 1.25);
        let g = rng.range(0.75, 1.0);
        let tint = [rng.range(0.7, 1.0) * g, g, rng.range(0.7, 1.0) * g];
        let _ = writeln!(
            scene,
            "[[instance]]\ntexture = \"bamboo\"\ntranslate = [{x:.4}, {y:.4}, {z:.4}]\nrotate = [{:.2}, {:.2}, {:.2}]\nscale = {scale:.4}\ntint = [{:.3}, {:.3}, {:.3}]\n",
            rot[0], rot[1], rot[2], tint[0], tint[1], tint[2]
        );
    }
    // The ground: a heightfield one cell per unit, a little wider than the grove.
    let half = width / 2.0 + 2.0;
    let n = (2.0 * half).ceil() as u32;
    let mut obj =
        format!("# hitex grove ground, {n}x{n} cells\nmtllib {stem}.ground.mtl\nusemtl ground\n");
    for j in 0..=n {
        for i in 0..=n {
            let x = -half + 2.0 * half * i as f64 / n as f64;
            let z = -half + 2.0 * half * j as f64 / n as f64;
            let _ = writeln!(obj, "v {x:.4} {:.4} {z:.4}", grove_height(x, z, width));
        }
    }
    for j in 0..n {
        for i in 0..n {
            let a = j * (n + 1) + i + 1;
            let (b, c, d) = (a + 1, a + n + 1, a + n + 2);
            let _ = writeln!(obj, "f {a} {c} {d}\nf {a} {d} {b}");
        }
    }
    let mtl = "# hitex grove ground\nnewmtl ground\nKd 0.42 0.36 0.27\n".to_string();
    (scene, obj, mtl)
}

/// Writes the grove's scene file `out` (`.toml`) and the meshes it names beside it; the scene
/// file last, so it appears whole only when everything it names exists.
pub fn write(count: u32, seed: u64, out: &Path) -> Result<()> {
    if count == 0 || count > 1 << 20 {
        crate::bail_input!("count {count}: use 1..=1048576 instances");
    }
    if !crate::render::scene::is_scene_file(out) {
        crate::bail_input!("{}: a scene file ends in .toml", out.display());
    }
    let stem = out
        .file_stem()
        .and_then(|n| n.to_str())
        .filter(|n| !n.is_empty())
        .ok_or_else(|| anyhow::anyhow!("{}: not a usable file name", out.display()))?;
    let dir = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let (scene, ground, ground_mtl) = grove(count, seed, stem);
    let bamboo_mtl = format!("{stem}.bamboo.mtl");
    let (bamboo, bmtl) = crate::gen::bamboo::generate(seed, &bamboo_mtl);
    let w = crate::output::write_atomic;
    w(&dir.join(&bamboo_mtl), bmtl.as_bytes())?;
    w(&dir.join(format!("{stem}.bamboo.obj")), bamboo.as_bytes())?;
    w(
        &dir.join(format!("{stem}.ground.mtl")),
        ground_mtl.as_bytes(),
    )?;
    w(&dir.join(format!("{stem}.ground.obj")), ground.as_bytes())?;
    w(out, scene.as_bytes())
}
