//! Meshes the tests build, shared by every test binary (each uses a subset).
#![allow(dead_code)]

use hitex::texture::grid::{Grid, GridMesh};
use hitex::texture::mesh::Mesh;

/// A closed axis-aligned box mesh [lo, hi].
pub fn box_mesh(lo: [f64; 3], hi: [f64; 3]) -> Mesh {
    let p: Vec<[f64; 3]> = (0..8)
        .map(|i| [0, 1, 2].map(|a| if i >> a & 1 == 1 { hi[a] } else { lo[a] }))
        .collect();
    let quads = [
        [0, 1, 3, 2],
        [4, 6, 7, 5],
        [0, 4, 5, 1],
        [2, 3, 7, 6],
        [0, 2, 6, 4],
        [1, 5, 7, 3],
    ];
    let t = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    Mesh::from_triangles("box", p, t)
}

/// Two triangles spanning the quadrilateral a b c d.
pub fn quad(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) -> Mesh {
    Mesh::from_triangles("quad", vec![a, b, c, d], vec![[0, 1, 2], [0, 2, 3]])
}

/// A latitude–longitude sphere: `nu` segments around, `nv` from pole to pole.
pub fn sphere(c: [f64; 3], r: f64, nu: u32, nv: u32) -> Mesh {
    let mut p = vec![[c[0], c[1], c[2] + r], [c[0], c[1], c[2] - r]];
    for j in 1..nv {
        let th = std::f64::consts::PI * j as f64 / nv as f64;
        for i in 0..nu {
            let ph = std::f64::consts::TAU * i as f64 / nu as f64;
            p.push([
                c[0] + r * th.sin() * ph.cos(),
                c[1] + r * th.sin() * ph.sin(),
                c[2] + r * th.cos(),
            ]);
        }
    }
    let at = |j: u32, i: u32| 2 + (j - 1) * nu + i % nu;
    let mut t = Vec::new();
    for i in 0..nu {
        t.push([0, at(1, i), at(1, i + 1)]);
        t.push([1, at(nv - 1, i + 1), at(nv - 1, i)]);
        for j in 1..nv - 1 {
            t.push([at(j, i), at(j + 1, i), at(j + 1, i + 1)]);
            t.push([at(j, i), at(j + 1, i + 1), at(j, i + 1)]);
        }
    }
    Mesh::from_triangles("sphere", p, t)
}

/// One mesh from several.
pub fn merge(parts: &[Mesh]) -> Mesh {
    let mut m = Mesh::from_triangles("scene", Vec::new(), Vec::new());
    for part in parts {
        let base = m.positions.len() as u32;
        m.positions.extend(&part.positions);
        m.triangles
            .extend(part.triangles.iter().map(|t| t.map(|i| i + base)));
        m.face_albedo.extend(&part.face_albedo);
    }
    m
}

/// The slab of the one-voxel-wall tests: z ∈ [20.25, 21.25] (one level-0 voxel thick, off the grid
/// planes), x, y ∈ [4.3, 59.7], on a 64³ unit grid. Returns the mesh and the slab's bounds.
pub fn wall_slab() -> (GridMesh, [f64; 3], [f64; 3]) {
    let (lo, hi) = ([4.3, 4.3, 20.25], [59.7, 59.7, 21.25]);
    let m = GridMesh::new(
        &box_mesh(lo, hi),
        Grid::explicit([0.0; 3], 1.0, [64; 3]).unwrap(),
    )
    .unwrap();
    (m, lo, hi)
}

/// A test that cannot run here (a missing tool or test data): under CI (`CI` set, as on the CI
/// machine) that is a failure, since a test that skips in CI proves nothing; locally it skips,
/// saying why. Returns so the caller can `return`.
pub fn cannot_run(why: &str) {
    let ci = std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "false" && v != "0");
    if ci {
        panic!("CI: {why}");
    }
    eprintln!("skipping: {why}");
}

/// A fog: `count` equilateral specks of edge `edge`, random orientations, centred uniformly in
/// [0.3, n − 0.3)³ (specks far smaller than a voxel, scattered independently).
pub fn fog(n: f64, count: usize, edge: f64, rng: &mut hitex::gen::rng::SplitMix64) -> Mesh {
    let mut p = Vec::new();
    let mut t = Vec::new();
    let r = edge / 3f64.sqrt();
    for i in 0..count as u32 {
        let c = [0; 3].map(|_| 0.3 + (n - 0.6) * rng.unit());
        // A random orthonormal pair (u, v) from a random direction.
        let (z, phi) = (2.0 * rng.unit() - 1.0, std::f64::consts::TAU * rng.unit());
        let w = [
            (1.0 - z * z).sqrt() * phi.cos(),
            (1.0 - z * z).sqrt() * phi.sin(),
            z,
        ];
        let a = if w[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let u = hitex::texture::format::normalize(hitex::texture::grid::cross(w, a));
        let v = hitex::texture::grid::cross(w, u);
        let th = std::f64::consts::TAU * rng.unit();
        for k in 0..3 {
            let ang = th + k as f64 * std::f64::consts::TAU / 3.0;
            p.push([0, 1, 2].map(|q| c[q] + r * (ang.cos() * u[q] + ang.sin() * v[q])));
        }
        t.push([3 * i, 3 * i + 1, 3 * i + 2]);
    }
    Mesh::from_triangles("fog", p, t)
}

/// The gratings' view (`hitex gen grating`, side 128): along z from 10⁵ units away, centred on
/// the plates, `view` units of x across `w` × `h` pixels — parallax under 1 % of a strip. Returns
/// the camera, the pixel size and the view's lower-left corner (x, y).
pub fn grating_camera(view: f64, w: u32, h: u32) -> (hitex::render::camera::Camera, f64, [f64; 2]) {
    let d = 1.0e5;
    let vh = view * h as f64 / w as f64;
    let cam = hitex::render::camera::Camera {
        eye: glam::DVec3::new(64.0, 64.0, d),
        target: glam::DVec3::new(64.0, 64.0, 0.0),
        up: glam::DVec3::Y,
        fov_y: 2.0 * (vh / 2.0 / d).atan().to_degrees(),
        width: w,
        height: h,
    };
    (cam, view / w as f64, [64.0 - view / 2.0, 64.0 - vh / 2.0])
}

/// What a grating image (`grating_camera`'s view, `w` pixels wide) shows over the plates' common
/// projection inset by `inset`: the mean alpha over the pixel columns whose footprint lies inside
/// it, over image rows `rows`, and the exact coverage over those columns.
pub fn grating_window(
    g: &hitex::gen::grating::Grating,
    img: &[[f32; 4]],
    (w, px, x0): (u32, f64, f64),
    inset: f64,
    rows: std::ops::Range<u32>,
) -> (f64, f64) {
    let (mean, [a, b]) = window_alpha(img, (w, px, x0), g.window(inset), rows);
    (mean, g.coverage_over(a, b))
}

/// The mean alpha over the whole pixel columns of image rows `rows` whose footprint lies in x ∈
/// [lo, hi] (`w` pixels wide, `px` a pixel, `x0` the view's left edge), and those columns' x span.
fn window_alpha(
    img: &[[f32; 4]],
    (w, px, x0): (u32, f64, f64),
    [lo, hi]: [f64; 2],
    rows: std::ops::Range<u32>,
) -> (f64, [f64; 2]) {
    let (c0, c1) = (
        ((lo - x0) / px).ceil() as u32,
        ((hi - x0) / px).floor() as u32,
    );
    let n = (rows.len() as u32 * (c1 - c0)) as f64;
    let sum: f64 = rows
        .flat_map(|r| (c0..c1).map(move |c| (r * w + c) as usize))
        .map(|i| img[i][3] as f64)
        .sum();
    (sum / n, [x0 + c0 as f64 * px, x0 + c1 as f64 * px])
}

/// What a stand image (`hitex gen stand`; `grating_camera`'s view, `w` × `h` pixels, `px` a
/// pixel, `x0` the view's left edge, `top` its top edge) shows over the stand's projection (x in
/// its footprint, y between the culms' feet and tops) inset by `inset`: the mean alpha over the
/// whole pixels inside it, and the exact coverage over those columns.
pub fn stand_window(
    s: &hitex::gen::stand::Stand,
    img: &[[f32; 4]],
    (w, h, px, x0, top): (u32, u32, f64, f64, f64),
    inset: f64,
) -> (f64, f64) {
    use hitex::gen::stand::{FOOTPRINT, HEIGHT};
    // Image rows run down from `top`.
    let rows = ((top - (HEIGHT[1] - inset)) / px).ceil().max(0.0) as u32
        ..(((top - (HEIGHT[0] + inset)) / px).floor() as u32).min(h);
    let window = [FOOTPRINT[0] + inset, FOOTPRINT[1] - inset];
    let (mean, [a, b]) = window_alpha(img, (w, px, x0), window, rows);
    (mean, s.coverage_over(a, b))
}

/// A GLB container: header, JSON chunk (space-padded), BIN chunk (zero-padded).
pub fn glb(json: &str, bin: &[u8]) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    j.resize(j.len().div_ceil(4) * 4, b' ');
    let mut b = bin.to_vec();
    b.resize(b.len().div_ceil(4) * 4, 0);
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(&(b.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&b);
    out
}

/// A PNG of `w`×`h` RGBA texels from `f`.
pub fn png(w: u32, h: u32, f: impl Fn(u32, u32) -> [u8; 4]) -> Vec<u8> {
    let img = image::RgbaImage::from_fn(w, h, |x, y| image::Rgba(f(x, y)));
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}
