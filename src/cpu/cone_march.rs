//! Mirror of `shaders/cone_march.wgsl`: the same march, in f32 with the same operations, so a
//! test can compare every pixel (DDA ties may flip a voxel on a few).

use crate::cone_march::Settings;
use crate::cone_march::{params, RenderParams, AUTO_LEVEL};
use crate::cpu::format::{partial_fill, Voxel};
use crate::cpu::reduce::{EDGE_CLOSE, EDGE_OVERLAP};
use crate::pyramid::{LevelIndex, Pyramid};
use glam::Vec3;

const MAX_STEPS: u32 = 4096;
const T_MIN: f32 = 1.0e-3;

struct State {
    exponential: bool,
    t_base: f32,
    /// Per axis: 16 cells of that axis's cross-section.
    cells: [[f32; 16]; 3],
    sums: [[f32; 16]; 3],
    closed: [u32; 3],
    edge: [u32; 3],
    cur_level: u32,
    /// cells_mean of each axis, kept current (as the shader does).
    means: [f32; 3],
}

impl State {
    fn new(exponential: bool) -> Self {
        Self {
            exponential,
            t_base: 1.0,
            cells: [[1.0; 16]; 3],
            sums: [[0.0; 16]; 3],
            closed: [0; 3],
            edge: [0; 3],
            cur_level: 99,
            means: [1.0; 3],
        }
    }

    fn cells_mean(&self, a: usize) -> f32 {
        let mut t = 0.0f32;
        for q in 0..4 {
            let mut lane = [0f32; 4];
            for (j, l) in lane.iter_mut().enumerate() {
                let c = 4 * q + j;
                let s = self.sums[a][c];
                *l = if self.closed[a] & (1 << c) != 0 {
                    0.0
                } else if self.edge[a] & (1 << c) != 0 && s <= EDGE_OVERLAP as f32 {
                    if s >= EDGE_CLOSE as f32 {
                        0.0
                    } else {
                        1.0 - s
                    }
                } else {
                    self.cells[a][c]
                };
            }
            t += lane[0] + lane[1] + lane[2] + lane[3];
        }
        t / 16.0
    }

    fn transmittance(&self) -> f32 {
        if self.exponential {
            self.t_base
        } else {
            self.t_base * self.means[0] * self.means[1] * self.means[2]
        }
    }

    fn composite(&mut self, rho: f32, mask: u32, axis: u32, level: u32) {
        if self.exponential {
            self.t_base *= 1.0 - rho;
            return;
        }
        if level != self.cur_level {
            let t = self.transmittance();
            *self = Self {
                t_base: t,
                cur_level: level,
                ..Self::new(false)
            };
        }
        if rho <= 0.0 {
            return;
        }
        let a = axis as usize;
        let full = mask >> 16;
        let partial = (mask & 0xffff) & !full;
        let p = partial_fill(rho as f64, mask) as f32;
        self.closed[a] |= full;
        if full != 0 {
            self.edge[a] |= partial;
        }
        for c in 0..16 {
            if partial & (1 << c) != 0 {
                self.cells[a][c] *= 1.0 - p;
                self.sums[a][c] += p;
            }
        }
        self.means[a] = self.cells_mean(a);
    }
}

/// Exit of the ray from the box [lo, hi]: (t, axis).
fn box_exit(o: Vec3, d: Vec3, lo: Vec3, hi: Vec3) -> (f32, u32) {
    let t = [0, 1, 2].map(|a| {
        if d[a] == 0.0 {
            1.0e30
        } else if d[a] > 0.0 {
            (hi[a] - o[a]) * (1.0 / d[a])
        } else {
            (lo[a] - o[a]) * (1.0 / d[a])
        }
    });
    if t[0] <= t[1] && t[0] <= t[2] {
        (t[0], 0)
    } else if t[1] <= t[2] {
        (t[1], 1)
    } else {
        (t[2], 2)
    }
}

struct March {
    sun: Vec3,
    amb: Vec3,
    t: f32,
    hit_t: f32,
    hit_level: u32,
    hit_n: Vec3,
}

struct Ctx<'a> {
    p: &'a Pyramid,
    rp: RenderParams,
    idx: Vec<LevelIndex<'a>>,
}

impl Ctx<'_> {
    fn level_for(&self, t: f32) -> u32 {
        if self.rp.size[3] != AUTO_LEVEL {
            return self.rp.size[3];
        }
        let w = (t * self.rp.eye[3]).max(1.0e-6);
        let k = (w.log2() + self.rp.fwd[3]).floor();
        k.clamp(0.0, (self.rp.size[2] - 1) as f32) as u32
    }

    // The shader's `march` signature, argument for argument.
    #[allow(clippy::too_many_arguments)]
    fn march(
        &self,
        o: Vec3,
        d: Vec3,
        t0: f32,
        t1: f32,
        axis0: u32,
        fixed: u32,
        shade: bool,
    ) -> March {
        let mut m = March {
            sun: Vec3::ZERO,
            amb: Vec3::ZERO,
            t: 1.0,
            hit_t: -1.0,
            hit_level: 0,
            hit_n: Vec3::ZERO,
        };
        let mut st = State::new(self.rp.flags[0] == 1);
        let (mut t, mut axis) = (t0, axis0);
        let l = Vec3::new(self.rp.sun[0], self.rp.sun[1], self.rp.sun[2]);
        for _ in 0..MAX_STEPS {
            if t >= t1 {
                break;
            }
            let k = if fixed == AUTO_LEVEL {
                self.level_for(t)
            } else {
                fixed
            };
            let s = (1u32 << k) as f32;
            let lv = &self.p.levels[k as usize];
            let dims = lv.grid().dims.map(|x| x as i32);
            let nudge = (1.0e-4 * s).max(t * 4.0e-6);
            let pt = o + d * (t + nudge);
            let v = [0, 1, 2].map(|a| ((pt[a] / s).floor() as i32).clamp(0, dims[a] - 1));
            let vv = Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32);
            let (mut lo, mut hi) = (vv * s, vv * s + Vec3::splat(s));
            let x = v.map(|c| c as i64);
            let allocated = brick_allocated(lv, x);
            if !allocated {
                let mut bs = s * 8.0;
                let mut b = Vec3::new((v[0] / 8) as f32, (v[1] / 8) as f32, (v[2] / 8) as f32) * bs;
                // The largest empty brick above (see the shader).
                for k2 in k + 1..self.rp.size[2] {
                    let s2 = (1u32 << k2) as f32;
                    let l2 = &self.p.levels[k2 as usize];
                    let d2 = l2.grid().dims.map(|x| x as i32);
                    let v2 = [0, 1, 2].map(|a| ((pt[a] / s2).floor() as i32).clamp(0, d2[a] - 1));
                    if brick_allocated(l2, v2.map(|c| c as i64)) {
                        break;
                    }
                    bs = s2 * 8.0;
                    b = Vec3::new((v2[0] / 8) as f32, (v2[1] / 8) as f32, (v2[2] / 8) as f32) * bs;
                }
                lo = b;
                hi = b + Vec3::splat(bs);
            } else if !lv.occupied(x) {
                // An empty voxel in an occupied brick: skip the empty voxel one or two levels
                // up where that one is empty too (see the shader).
                for up in 1..=2u32 {
                    let kj = k + up;
                    if kj >= self.rp.size[2] {
                        break;
                    }
                    let sj = (1u32 << kj) as f32;
                    let lj = &self.p.levels[kj as usize];
                    let dj = lj.grid().dims.map(|x| x as i32);
                    let vj = [0, 1, 2].map(|a| ((pt[a] / sj).floor() as i32).clamp(0, dj[a] - 1));
                    if lj.occupied(vj.map(|c| c as i64)) {
                        break;
                    }
                    lo = Vec3::new(vj[0] as f32, vj[1] as f32, vj[2] as f32) * sj;
                    hi = lo + Vec3::splat(sj);
                }
            }
            let (te, ae) = box_exit(o, d, lo, hi);
            if let Some(vx) = allocated.then(|| self.idx[k as usize].voxel(x)).flatten() {
                // A turning step takes the denser of its entry and exit axes (see the shader).
                let a = if vx.rho[ae as usize] > vx.rho[axis as usize] {
                    ae
                } else {
                    axis
                };
                let (mut rho, mut mask) = (vx.rho[a as usize] as f32, vx.mask[a as usize]);
                if self.rp.flags[1] == 1 {
                    rho = vx.iso as f32;
                    mask = 0xffff;
                }
                let before = st.transmittance();
                st.composite(rho, mask, a, k);
                let after = st.transmittance();
                if shade {
                    let n = self.shade(&mut m, &vx, a, d, l, before - after);
                    if m.hit_t < 0.0 && after <= 0.5 {
                        m.hit_t = t;
                        m.hit_level = k;
                        m.hit_n = n;
                    }
                }
                if after < T_MIN {
                    m.t = 0.0;
                    return m;
                }
            }
            t = te.max(t + 0.1 * nudge);
            axis = ae;
        }
        m.t = st.transmittance();
        m
    }

    /// Adds the voxel's light; returns its visible normal.
    fn shade(&self, m: &mut March, vx: &Voxel, axis: u32, d: Vec3, l: Vec3, alpha: f32) -> Vec3 {
        let n = vx.normal[axis as usize];
        let mut n = Vec3::new(n[0] as f32, n[1] as f32, n[2] as f32);
        if d[axis as usize] > 0.0 {
            n = -n;
        }
        let alb = match vx.albedo {
            Some(a) => Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32),
            None => Vec3::new(self.rp.albedo[0], self.rp.albedo[1], self.rp.albedo[2]),
        };
        m.sun += alpha * alb * self.rp.sun[3] * n.dot(l).max(0.0);
        m.amb += alpha * alb * self.rp.albedo[3];
        n
    }

    fn grid_span(&self, o: Vec3, d: Vec3) -> (f32, f32, u32) {
        let g = self.p.levels[0].grid().dims;
        let hi = Vec3::new(g[0] as f32, g[1] as f32, g[2] as f32);
        let (mut tn, mut tf) = ([0f32; 3], [0f32; 3]);
        let mut outside = false;
        for a in 0..3 {
            let inv = 1.0 / d[a];
            let (ta, tb) = if d[a] == 0.0 {
                (-1.0e30, 1.0e30)
            } else {
                (-o[a] * inv, (hi[a] - o[a]) * inv)
            };
            tn[a] = ta.min(tb);
            tf[a] = ta.max(tb);
            outside |= d[a] == 0.0 && (o[a] < 0.0 || o[a] > hi[a]);
        }
        let mut t0 = tn[0].max(tn[1]).max(tn[2]);
        let mut axis = if tn[1] >= tn[0] && tn[1] >= tn[2] {
            1
        } else if tn[2] >= tn[0] && tn[2] >= tn[1] {
            2
        } else {
            0
        };
        if t0 < 0.0 {
            t0 = 0.0;
            let ad = d.abs();
            axis = if ad.x >= ad.y && ad.x >= ad.z {
                0
            } else if ad.y >= ad.z {
                1
            } else {
                2
            };
        }
        let mut t1 = tf[0].min(tf[1]).min(tf[2]);
        if outside {
            t1 = -1.0;
        }
        (t0, t1, axis)
    }

    fn ray_dir(&self, px: f32, py: f32) -> Vec3 {
        let r = &self.rp;
        let x = (2.0 * px / r.size[0] as f32 - 1.0) * r.right[3];
        let y = (1.0 - 2.0 * py / r.size[1] as f32) * r.up[3];
        let v = |a: [f32; 4]| Vec3::new(a[0], a[1], a[2]);
        (v(r.fwd) + v(r.right) * x + v(r.up) * y).normalize()
    }

    fn pixel(&self, px: f32, py: f32) -> [f32; 4] {
        let o = Vec3::new(self.rp.eye[0], self.rp.eye[1], self.rp.eye[2]);
        let d = self.ray_dir(px, py);
        let (t0, t1, axis) = self.grid_span(o, d);
        if t0 >= t1 {
            return [0.0; 4];
        }
        let m = self.march(o, d, t0, t1, axis, AUTO_LEVEL, true);
        let mut v = 1.0;
        let l0 = Vec3::new(self.rp.sun[0], self.rp.sun[1], self.rp.sun[2]);
        if self.rp.flags[2] == 1 && m.hit_t >= 0.0 && m.hit_n.dot(l0) <= 0.0 {
            v = 0.0;
        } else if self.rp.flags[2] == 1 && m.hit_t >= 0.0 {
            let s = (1u32 << m.hit_level) as f32;
            let l = Vec3::new(self.rp.sun[0], self.rp.sun[1], self.rp.sun[2]);
            let start = o + d * m.hit_t + l * (1.5 * s);
            let (s0, s1, sa) = self.grid_span(start, l);
            if s0 < s1 {
                v = self.march(start, l, s0, s1, sa, m.hit_level, false).t;
            }
        }
        let c = m.sun * v + m.amb;
        [c.x, c.y, c.z, 1.0 - m.t]
    }
}

fn brick_allocated(l: &crate::pyramid::Level, x: [i64; 3]) -> bool {
    let bd = l.grid().brick_dims();
    let b = (x[0] / 8) as usize
        + bd[0] as usize * ((x[1] / 8) as usize + bd[1] as usize * (x[2] / 8) as usize);
    l.pool.index[b] != crate::brick_pool::EMPTY
}

/// Renders the image on the CPU: linear premultiplied RGBA, row 0 at the top.
pub fn render(p: &Pyramid, s: &Settings) -> Vec<[f32; 4]> {
    use rayon::prelude::*;
    let ctx = Ctx {
        p,
        rp: params(p, s),
        idx: p.levels.iter().map(LevelIndex::new).collect(),
    };
    let (w, h) = (s.camera.width, s.camera.height);
    (0..w * h)
        .into_par_iter()
        .map(|i| ctx.pixel((i % w) as f32 + 0.5, (i / w) as f32 + 0.5))
        .collect()
}
