//! A building interior (issue "Scale"): two storeys of arcades around a court — walls pierced by
//! round arches on pillars, octagonal columns in front of the ground-floor pillars — a gallery
//! floor, thin outer walls and a pitched roof over everything, the shape of a cathedral atrium.
//! Seen from the court at eye height it is what voxel cone tracers leak through (walls 0.3 m
//! thick, a few voxels at 1024³) and what needs more than one storage binding at high
//! resolutions. Units are metres; the court is 24 × 16 m, the building 34 × 26 m, 16 m high.

use crate::texture::mesh::Mesh;
use glam::DVec3;

/// Half extents of the court (x, z): the arcade walls stand on its boundary.
pub const COURT: [f64; 2] = [12.0, 8.0];
/// Width of the aisle between the arcade and the outer walls.
pub const AISLE: f64 = 5.0;
/// Height of one storey.
pub const STOREY: f64 = 6.0;
/// Wall thickness.
pub const WALL: f64 = 0.3;
/// Bay width along an arcade (pillar centre to pillar centre).
pub const BAY: f64 = 4.0;
/// Pillar width.
pub const PILLAR: f64 = 1.0;
/// Height of the roof's ridge above the eaves.
pub const RIDGE: f64 = 4.0;

/// Segments of each arch's half circle.
const ARCH_SEGMENTS: u32 = 16;
/// Sides of each column.
const COLUMN_SIDES: u32 = 8;

/// Triangles under construction.
#[derive(Default)]
struct Builder {
    p: Vec<[f64; 3]>,
    t: Vec<[u32; 3]>,
}

impl Builder {
    fn quad(&mut self, a: DVec3, b: DVec3, c: DVec3, d: DVec3) {
        let i = self.p.len() as u32;
        self.p.extend([a, b, c, d].map(|v| v.to_array()));
        self.t.push([i, i + 1, i + 2]);
        self.t.push([i, i + 2, i + 3]);
    }

    fn tri(&mut self, a: DVec3, b: DVec3, c: DVec3) {
        let i = self.p.len() as u32;
        self.p.extend([a, b, c].map(|v| v.to_array()));
        self.t.push([i, i + 1, i + 2]);
    }

    /// An axis-aligned box, all six faces.
    fn cuboid(&mut self, lo: DVec3, hi: DVec3) {
        let c = |x: bool, y: bool, z: bool| {
            DVec3::new(
                if x { hi.x } else { lo.x },
                if y { hi.y } else { lo.y },
                if z { hi.z } else { lo.z },
            )
        };
        let (f, t) = (false, true);
        self.quad(c(f, f, f), c(f, t, f), c(t, t, f), c(t, f, f));
        self.quad(c(f, f, t), c(t, f, t), c(t, t, t), c(f, t, t));
        self.quad(c(f, f, f), c(f, f, t), c(f, t, t), c(f, t, f));
        self.quad(c(t, f, f), c(t, t, f), c(t, t, t), c(t, f, t));
        self.quad(c(f, f, f), c(t, f, f), c(t, f, t), c(f, f, t));
        self.quad(c(f, t, f), c(f, t, t), c(t, t, t), c(t, t, f));
    }

    /// A vertical octagonal column of radius `r` at (x, z) from y0 to y1, with caps.
    fn column(&mut self, x: f64, z: f64, r: f64, y0: f64, y1: f64) {
        let at = |k: u32, y: f64| {
            let a = std::f64::consts::TAU * (k as f64 + 0.5) / COLUMN_SIDES as f64;
            DVec3::new(x + r * a.cos(), y, z + r * a.sin())
        };
        for k in 0..COLUMN_SIDES {
            let j = (k + 1) % COLUMN_SIDES;
            self.quad(at(k, y0), at(j, y0), at(j, y1), at(k, y1));
            self.tri(DVec3::new(x, y1, z), at(k, y1), at(j, y1));
            self.tri(DVec3::new(x, y0, z), at(j, y0), at(k, y0));
        }
    }

    /// A wall of arched bays from `o` along `u` (unit, horizontal) for `bays` bays, its faces
    /// `WALL / 2` either side along `n` (unit, horizontal), from y0 to y1: pillars `PILLAR`
    /// wide centred on the bay boundaries, between them round arches springing at `spring`.
    /// `court`: the side of `n` the columns stand on (±1), 0 for none.
    #[allow(clippy::too_many_arguments)]
    fn arcade(
        &mut self,
        o: DVec3,
        u: DVec3,
        n: DVec3,
        bays: u32,
        y0: f64,
        y1: f64,
        spring: f64,
        court: f64,
    ) {
        let len = bays as f64 * BAY;
        let r = 0.5 * (BAY - PILLAR);
        let h = 0.5 * WALL;
        let at = |s: f64, y: f64, side: f64| o + u * s + n * (side * h) + DVec3::Y * y;
        // Pillars: front and back, full height.
        for k in 0..=bays {
            let c = k as f64 * BAY;
            let (a, b) = ((c - 0.5 * PILLAR).max(0.0), (c + 0.5 * PILLAR).min(len));
            for side in [-1.0, 1.0] {
                self.quad(
                    at(a, y0, side),
                    at(b, y0, side),
                    at(b, y1, side),
                    at(a, y1, side),
                );
            }
            // Below the spring each side of a pillar faces an opening or ends the wall; above it
            // only the wall's two ends are open.
            for s in [a, b] {
                self.quad(
                    at(s, y0, -1.0),
                    at(s, y0, 1.0),
                    at(s, spring.min(y1), 1.0),
                    at(s, spring.min(y1), -1.0),
                );
            }
            if k == 0 || k == bays {
                let s = if k == 0 { 0.0 } else { len };
                self.quad(
                    at(s, spring, -1.0),
                    at(s, spring, 1.0),
                    at(s, y1, 1.0),
                    at(s, y1, -1.0),
                );
            }
            if court != 0.0 {
                let p = o + u * c + n * (court * (h + 0.45));
                self.column(p.x, p.z, 0.35, y0, spring);
            }
        }
        // Above each opening: strips between the arch and the wall's top, front and back, and
        // the arch's soffit between them.
        for k in 0..bays {
            let c = k as f64 * BAY + 0.5 * BAY;
            let pt = |i: u32| {
                let a = std::f64::consts::PI * (1.0 - i as f64 / ARCH_SEGMENTS as f64);
                (c + r * a.cos(), spring + r * a.sin())
            };
            for i in 0..ARCH_SEGMENTS {
                let ((s0, a0), (s1, a1)) = (pt(i), pt(i + 1));
                for side in [-1.0, 1.0] {
                    self.quad(
                        at(s0, a0, side),
                        at(s1, a1, side),
                        at(s1, y1, side),
                        at(s0, y1, side),
                    );
                }
                self.quad(
                    at(s0, a0, -1.0),
                    at(s0, a0, 1.0),
                    at(s1, a1, 1.0),
                    at(s1, a1, -1.0),
                );
            }
        }
        // The wall's top.
        self.quad(
            at(0.0, y1, -1.0),
            at(len, y1, -1.0),
            at(len, y1, 1.0),
            at(0.0, y1, 1.0),
        );
    }
}

/// The arcade's triangles.
pub fn mesh() -> Mesh {
    let mut b = Builder::default();
    let [cx, cz] = COURT;
    let (ox, oz) = (cx + AISLE, cz + AISLE);
    let top = 2.0 * STOREY;
    // Ground and the gallery floor (a ring between the arcades and the outer walls).
    b.cuboid(DVec3::new(-ox, -0.3, -oz), DVec3::new(ox, 0.0, oz));
    let g = STOREY - 0.25;
    let ring = [
        (
            DVec3::new(-ox, g, -oz),
            DVec3::new(ox, STOREY, -cz - 0.5 * WALL),
        ),
        (
            DVec3::new(-ox, g, cz + 0.5 * WALL),
            DVec3::new(ox, STOREY, oz),
        ),
        (
            DVec3::new(-ox, g, -cz),
            DVec3::new(-cx - 0.5 * WALL, STOREY, cz),
        ),
        (
            DVec3::new(cx + 0.5 * WALL, g, -cz),
            DVec3::new(ox, STOREY, cz),
        ),
    ];
    for (lo, hi) in ring {
        b.cuboid(lo, hi);
    }
    // The arcades around the court, two storeys; columns on the court side of the ground floor.
    let sides = [
        (DVec3::new(-cx, 0.0, -cz), DVec3::X, DVec3::Z, 2.0 * cx, 1.0),
        (DVec3::new(-cx, 0.0, cz), DVec3::X, DVec3::Z, 2.0 * cx, -1.0),
        (DVec3::new(-cx, 0.0, -cz), DVec3::Z, DVec3::X, 2.0 * cz, 1.0),
        (DVec3::new(cx, 0.0, -cz), DVec3::Z, DVec3::X, 2.0 * cz, -1.0),
    ];
    for (o, u, n, len, court) in sides {
        let bays = (len / BAY).round() as u32;
        b.arcade(o, u, n, bays, 0.0, STOREY, 3.0, court);
        b.arcade(o, u, n, bays, STOREY, top, STOREY + 2.5, 0.0);
    }
    // Outer walls.
    let h = 0.5 * WALL;
    b.cuboid(
        DVec3::new(-ox - h, 0.0, -oz - h),
        DVec3::new(ox + h, top, -oz + h),
    );
    b.cuboid(
        DVec3::new(-ox - h, 0.0, oz - h),
        DVec3::new(ox + h, top, oz + h),
    );
    b.cuboid(
        DVec3::new(-ox - h, 0.0, -oz + h),
        DVec3::new(-ox + h, top, oz - h),
    );
    b.cuboid(
        DVec3::new(ox - h, 0.0, -oz + h),
        DVec3::new(ox + h, top, oz - h),
    );
    // The pitched roof (ridge along x), both faces of each slope, and its gables.
    let (e, rdg) = (top, top + RIDGE);
    for s in [-1.0, 1.0] {
        for dy in [0.0, WALL] {
            let (a, c) = (
                DVec3::new(-ox - h, e + dy, s * (oz + h)),
                DVec3::new(ox + h, rdg + dy, 0.0),
            );
            b.quad(a, DVec3::new(c.x, a.y, a.z), c, DVec3::new(a.x, c.y, 0.0));
        }
    }
    for x in [-ox - h, ox + h] {
        b.tri(
            DVec3::new(x, e, -oz - h),
            DVec3::new(x, e, oz + h),
            DVec3::new(x, rdg, 0.0),
        );
    }
    Mesh::from_triangles("arcade", b.p, b.t)
}

/// An eye in the court at eye height looking along its length, and its target: the view the
/// issue measures.
pub const INSIDE_EYE: [f64; 3] = [-9.0, 1.7, -4.0];
/// Where the inside view looks.
pub const INSIDE_TARGET: [f64; 3] = [12.0, 5.0, 6.0];

/// `hitex gen arcade`: writes the OBJ (fixed formatting: the same bytes on every machine);
/// returns its triangle count.
pub fn write(out: &std::path::Path) -> crate::error::Result<usize> {
    let m = mesh();
    let header = format!(
        "hitex arcade: two storeys of arches around a {}x{} m court, walls {} m, {} triangles",
        2.0 * COURT[0],
        2.0 * COURT[1],
        WALL,
        m.triangles.len()
    );
    crate::output::write_atomic(out, super::obj_text(&header, &m).as_bytes())?;
    Ok(m.triangles.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_arcade_is_closed_where_it_should_be_and_the_eye_is_inside() {
        let m = mesh();
        assert!(m.triangles.len() > 5000, "{}", m.triangles.len());
        let (lo, hi) = m.bbox().unwrap();
        let [cx, cz] = COURT;
        for (a, want) in [(0, cx + AISLE), (2, cz + AISLE)] {
            assert!(
                (hi[a] - want - 0.5 * WALL).abs() < 1e-6,
                "axis {a}: {}",
                hi[a]
            );
            assert!(
                (lo[a] + want + 0.5 * WALL).abs() < 1e-6,
                "axis {a}: {}",
                lo[a]
            );
        }
        assert!((hi[1] - (2.0 * STOREY + RIDGE + WALL)).abs() < 1e-6);
        // The eye stands in the court, clear of the columns.
        assert!(INSIDE_EYE[0].abs() < cx - 1.5 && INSIDE_EYE[2].abs() < cz - 1.5);
        // Every triangle has area (no degenerate ones from the construction).
        for t in &m.triangles {
            let p = t.map(|i| DVec3::from_array(m.positions[i as usize]));
            assert!((p[1] - p[0]).cross(p[2] - p[0]).length() > 1e-9, "{p:?}");
        }
    }
}
