//! The procedural default scene: a clump of bamboo like the paper's (segmented culms with nodes,
//! branches at the upper nodes, many small leaves). Deterministic for a seed: the same bytes on
//! every machine (own PRNG, fixed formatting), so `assets/bamboo.obj` can be checked against it.

use crate::gen::rng::SplitMix64;
use glam::DVec3;
use std::fmt::Write as _;

#[derive(Default)]
pub(crate) struct Builder {
    v: Vec<DVec3>,
    /// (material, triangle)
    f: Vec<(usize, [u32; 3])>,
}

const CULM: usize = 0;
pub(crate) const LEAF: usize = 1;
const MATERIALS: [(&str, [f64; 3]); 2] =
    [("culm", [0.55, 0.58, 0.26]), ("leaf", [0.22, 0.45, 0.12])];

/// Which parts of the clump to write.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Parts {
    /// Culms, branches and leaves.
    All,
    /// The leaves alone (the same leaves as `All`): foliage without the culms' surfaces.
    Leaves,
}

impl Builder {
    fn vert(&mut self, p: DVec3) -> u32 {
        self.v.push(p);
        (self.v.len() - 1) as u32
    }

    /// A tube along the polyline `path` with radii `radius`, `sides` around, open ends.
    fn tube(&mut self, path: &[DVec3], radius: &[f64], sides: u32, mat: usize) {
        let base = self.v.len() as u32;
        for (i, &p) in path.iter().enumerate() {
            let dir = if i + 1 < path.len() {
                path[i + 1] - p
            } else {
                p - path[i - 1]
            }
            .normalize();
            let side = dir.any_orthonormal_vector();
            let up = dir.cross(side);
            for s in 0..sides {
                let a = std::f64::consts::TAU * s as f64 / sides as f64;
                self.vert(p + (side * a.cos() + up * a.sin()) * radius[i]);
            }
        }
        for i in 0..path.len() as u32 - 1 {
            for s in 0..sides {
                let a = base + i * sides + s;
                let b = base + i * sides + (s + 1) % sides;
                let c = a + sides;
                let d = b + sides;
                self.f.push((mat, [a, b, d]));
                self.f.push((mat, [a, d, c]));
            }
        }
    }

    /// A lanceolate leaf from `base` along `dir`, folded slightly along its midrib: 8 triangles.
    pub(crate) fn leaf(&mut self, base: DVec3, dir: DVec3, normal: DVec3, len: f64, width: f64) {
        let dir = dir.normalize();
        let side = dir.cross(normal).normalize();
        let droop = DVec3::new(0.0, -1.0, 0.0);
        let at = |t: f64| base + dir * (len * t) + droop * (len * 0.35 * t * t);
        let rib = side.cross(dir).normalize() * (width * 0.15);
        let p0 = self.vert(base);
        let tip = self.vert(at(1.0));
        let m1 = self.vert(at(0.3) + rib);
        let m2 = self.vert(at(0.65) + rib);
        let l1 = self.vert(at(0.3) + side * width);
        let r1 = self.vert(at(0.3) - side * width);
        let l2 = self.vert(at(0.65) + side * (width * 0.7));
        let r2 = self.vert(at(0.65) - side * (width * 0.7));
        for t in [
            [p0, l1, m1],
            [p0, m1, r1],
            [m1, l1, l2],
            [m1, l2, m2],
            [m1, m2, r2],
            [m1, r2, r1],
        ] {
            self.f.push((LEAF, t));
        }
        for t in [[m2, l2, tip], [m2, tip, r2]] {
            self.f.push((LEAF, t));
        }
    }
}

/// Generates the clump; returns (OBJ text, MTL text). `mtl_name` is referenced by `mtllib`.
pub fn generate(seed: u64, mtl_name: &str) -> (String, String) {
    generate_parts(seed, mtl_name, Parts::All)
}

/// The clump's `parts`: (OBJ text, MTL text).
pub fn generate_parts(seed: u64, mtl_name: &str, parts: Parts) -> (String, String) {
    let mut rng = SplitMix64(seed ^ 0x6261_6d62_6f6f);
    let mut b = Builder::default();
    let culms = 9;
    for _ in 0..culms {
        let r0 = rng.range(0.0, 0.6);
        let a0 = rng.range(0.0, std::f64::consts::TAU);
        let foot = DVec3::new(r0 * a0.cos(), 0.0, r0 * a0.sin());
        let height = rng.range(6.0, 9.0);
        let lean = DVec3::new(foot.x, 0.0, foot.z).normalize_or_zero() * rng.range(0.05, 0.15)
            + DVec3::new(rng.range(-0.05, 0.05), 0.0, rng.range(-0.05, 0.05));
        let radius = rng.range(0.025, 0.045);
        let nodes = 18;
        let axis = |t: f64| foot + DVec3::new(0.0, height * t, 0.0) + lean * (height * t * t);
        for n in 0..nodes {
            let (t0, t1) = (n as f64 / nodes as f64, (n + 1) as f64 / nodes as f64);
            let r = radius * (1.0 - 0.6 * t0);
            // Internode, then the node ring: a short bulge where the culm is jointed.
            let path: Vec<DVec3> = (0..=3)
                .map(|i| axis(t0 + (t1 - t0) * 0.92 * i as f64 / 3.0))
                .collect();
            b.tube(&path, &[r; 4], 12, CULM);
            let ring = [
                axis(t0 + (t1 - t0) * 0.92),
                axis(t0 + (t1 - t0) * 0.96),
                axis(t1),
            ];
            b.tube(&ring, &[r * 1.0, r * 1.18, r * 1.0], 12, CULM);
            if n < nodes / 3 {
                continue;
            }
            // Two branches per node, alternating sides, each ending in a spray of leaves.
            let node = axis(t1);
            for k in 0..2 {
                let az = rng.range(0.0, 0.6) + n as f64 * 2.4 + k as f64 * std::f64::consts::PI;
                let out = DVec3::new(az.cos(), rng.range(0.6, 1.1), az.sin()).normalize();
                let blen = rng.range(0.4, 0.9) * (1.2 - t0);
                let path: Vec<DVec3> = (0..=3)
                    .map(|i| {
                        let s = i as f64 / 3.0;
                        node + out * (blen * s) + DVec3::new(0.0, -0.15 * blen * s * s, 0.0)
                    })
                    .collect();
                b.tube(&path, &[r * 0.35, r * 0.3, r * 0.22, r * 0.15], 6, CULM);
                let leaves = 20;
                for j in 0..leaves {
                    let s = 0.25 + 0.75 * j as f64 / (leaves - 1) as f64;
                    let at = node + out * (blen * s);
                    let ang = rng.range(0.0, std::f64::consts::TAU);
                    let dir = (out * 0.5 + DVec3::new(ang.cos(), rng.range(-0.3, 0.4), ang.sin()))
                        .normalize();
                    let nrm = dir.cross(DVec3::Y).normalize_or(DVec3::X);
                    b.leaf(at, dir, nrm, rng.range(0.12, 0.22), rng.range(0.012, 0.02));
                }
            }
        }
    }
    let title = match parts {
        Parts::All => format!("bamboo clump, seed {seed}"),
        Parts::Leaves => format!("bamboo clump's leaves alone, seed {seed}"),
    };
    let keep = |m: usize| parts == Parts::All || m == LEAF;
    b.obj_mtl(&title, mtl_name, keep)
}

impl Builder {
    /// The OBJ (triangles of the materials `keep` takes and the vertices they use, in
    /// order) and its MTL, with fixed formatting so the bytes are the same on every machine.
    pub(crate) fn obj_mtl(
        &self,
        title: &str,
        mtl_name: &str,
        keep: impl Fn(usize) -> bool,
    ) -> (String, String) {
        let mut used = vec![false; self.v.len()];
        for (_, t) in self.f.iter().filter(|(m, _)| keep(*m)) {
            for &i in t {
                used[i as usize] = true;
            }
        }
        let mut index = vec![0u32; self.v.len()];
        let mut n = 0;
        for (i, u) in used.iter().enumerate() {
            index[i] = n;
            n += *u as u32;
        }
        let tris = self.f.iter().filter(|(m, _)| keep(*m)).count();
        let mut obj = String::new();
        let _ = writeln!(obj, "# hitex procedural {title}; {tris} triangles");
        let _ = writeln!(obj, "mtllib {mtl_name}");
        for p in self
            .v
            .iter()
            .zip(&used)
            .filter(|(_, u)| **u)
            .map(|(p, _)| p)
        {
            let _ = writeln!(obj, "v {:.5} {:.5} {:.5}", p.x, p.y, p.z);
        }
        for (m, (name, _)) in MATERIALS.iter().enumerate().filter(|(m, _)| keep(*m)) {
            let _ = writeln!(obj, "o {name}\nusemtl {name}");
            for (_, t) in self.f.iter().filter(|(fm, _)| *fm == m) {
                let t = t.map(|i| index[i as usize] + 1);
                let _ = writeln!(obj, "f {} {} {}", t[0], t[1], t[2]);
            }
        }
        let mut mtl = String::from("# hitex procedural bamboo materials\n");
        for (name, kd) in MATERIALS {
            let _ = writeln!(
                mtl,
                "newmtl {name}\nKd {:.3} {:.3} {:.3}",
                kd[0], kd[1], kd[2]
            );
        }
        (obj, mtl)
    }
}

/// Writes the bamboo to `out` (OBJ) with its MTL beside it (same stem), the MTL first.
pub fn write(seed: u64, out: &std::path::Path) -> crate::error::Result<std::path::PathBuf> {
    write_parts(seed, Parts::All, out)
}

/// Writes the clump's `parts` to `out` (OBJ) with its MTL beside it (same stem), the MTL first.
pub fn write_parts(
    seed: u64,
    parts: Parts,
    out: &std::path::Path,
) -> crate::error::Result<std::path::PathBuf> {
    write_obj(out, |mtl_name| generate_parts(seed, mtl_name, parts))
}

/// Writes an OBJ made by `make(mtl name)` to `out` and its MTL beside it, the MTL first.
pub(crate) fn write_obj(
    out: &std::path::Path,
    make: impl FnOnce(&str) -> (String, String),
) -> crate::error::Result<std::path::PathBuf> {
    let mtl_path = out.with_extension("mtl");
    let mtl_name = mtl_path
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("bamboo.mtl");
    let (obj, mtl) = make(mtl_name);
    crate::output::write_atomic(&mtl_path, mtl.as_bytes())?;
    crate::output::write_atomic(out, obj.as_bytes())?;
    Ok(mtl_path)
}
