//! Mirror of `shaders/cone_march.wgsl`: the same march, in f32 with the same operations, so a
//! test can compare every pixel (DDA ties may flip a voxel on a few).

use crate::render::march_layout::Settings;
use crate::render::march_layout::{
    params, records, texture_table, top_grid, InstanceGpu, Instanced, RenderParams,
};
use crate::texture::format::Voxel;
use crate::texture::pyramid::{LevelIndex, Pyramid};
use glam::Vec3;

use crate::model::march::{
    is_sheet, AUTO_LEVEL, BEAM_HALF, CROSS_MARGIN, LAYER_SLAB_FACING, MAX_STEPS, MAX_STRETCH, T_MIN,
};

struct State {
    /// The exponential or the isotropic ablation: T from ρ alone (see `composite`).
    ablation: bool,
    t_base: f32,
    /// Per axis: the beam's 32 samples across that axis's cross-section, closed so far.
    closed: [u32; 3],
    cur_key: u32,
}

impl State {
    fn new(ablation: bool) -> Self {
        Self {
            ablation,
            t_base: 1.0,
            closed: [0; 3],
            cur_key: 99,
        }
    }

    fn transmittance(&self) -> f32 {
        if self.ablation {
            self.t_base
        } else {
            let open = |a: usize| (32 - self.closed[a].count_ones()) as f32 / 32.0;
            self.t_base * open(0) * open(1) * open(2)
        }
    }

    /// Composites one voxel along `axis`: the beam's samples it covers, or, in the ablations,
    /// its density `rho` over a path of `depth` voxels.
    fn composite(&mut self, rho: f32, bits: u32, axis: u32, key: u32, depth: f32) {
        if self.ablation {
            self.t_base *= 1.0 - thinned(rho, depth);
            return;
        }
        if key != self.cur_key {
            self.t_base = self.transmittance();
            self.closed = [0; 3];
            self.cur_key = key;
        }
        self.closed[axis as usize] |= bits;
    }
}

/// The shader's `layer_path`: how much more of a thicker voxel's layer the ray along `d` meets
/// than the projection along `dom` shows, in [1, 8]: the isotropic path |(d ∘ ρ)| / (|d_dom| ρ_dom)
/// mixed with a sheet's |n̂·d| / (|d_dom| |n̂_dom|) by the share 3R − 2 of the mean normal `nm`
/// (resultant length R).
fn layer_path(d: Vec3, rho: Vec3, nm: Vec3, dom: usize) -> f32 {
    if d[dom].abs() * rho[dom] <= 0.0 {
        return 1.0;
    }
    let r = nm.length();
    let nh = if r > 0.0 { nm / r } else { Vec3::ZERO };
    let p = (3.0 * r - 2.0).clamp(0.0, 1.0);
    let iso = 0.5 * (d.abs() * rho).length() / rho[dom];
    let num = p * nh.dot(d).abs() + (1.0 - p) * iso;
    let den = d[dom].abs() * (p * nh[dom].abs() + (1.0 - p) * 0.5);
    (num / den).clamp(1.0, 8.0)
}

/// The shader's `diffuse`: the mean of max(0, n·l) over normals of mean direction `n` and
/// resultant length `spread`, all turned toward the viewer at `v`.
fn diffuse(n: Vec3, spread: f32, v: Vec3, l: Vec3) -> f32 {
    let p = (2.0 * spread - 1.0).clamp(0.0, 1.0);
    p * n.dot(l).max(0.0) + (1.0 - p) * 0.25 * (1.0 + l.dot(v))
}

/// The shader's `facing`: a surface normal (either side) turned toward a viewer looking along
/// `d`, the side of the sheet the ray comes from.
fn facing(n: Vec3, d: Vec3) -> Vec3 {
    if n.dot(d) > 0.0 {
        -n
    } else {
        n
    }
}

/// The shader's `mix32`: an integer hash with full avalanche, so neighbours along a diagonal
/// differ.
fn mix32(x: u32) -> u32 {
    crate::cpu::reduce::hash_u32(x.wrapping_mul(0x9e37_79b1))
}

/// The shader's `thickened`: a thicker voxel's samples as met over a path of `l` layers, its
/// coverage x (of its own samples) grown to 1 − (1 − x)^l by closing open samples of the beam at
/// spread thresholds.
fn thickened(bits: u32, x: f32, l: f32, v: [i32; 3], k: u32) -> u32 {
    if l <= 1.0001 || x <= 0.0 || x >= 1.0 {
        return bits;
    }
    let p = (1.0 - (1.0 - x).powf(l) - x) / (1.0 - x);
    let key = (mix32(v[0] as u32 ^ mix32(v[1] as u32 ^ mix32(v[2] as u32 ^ mix32(k)))) >> 8) as f32
        / 16_777_216.0;
    let mut out = bits;
    for i in 0..32u32 {
        if (key + i as f32 * 0.618034).fract() < p {
            out |= 1 << i;
        }
    }
    out
}

/// The shader's beam footprint on a thicker layer's plane across axis `a`, as widths along
/// (a + 1, a + 2): the cone's width `w` stretched by 1 / |d_a| along the ray's lateral travel, at
/// most `MAX_STRETCH` (the shader says why).
fn footprint(d: Vec3, a: usize, w: f32) -> [f32; 2] {
    let (du, dv) = (d[(a + 1) % 3], d[(a + 2) % 3]);
    let lat = du * du + dv * dv;
    if lat <= 1.0e-8 {
        return [w; 2];
    }
    let st = 1.0 / d[a].abs() - 1.0;
    [du, dv].map(|c| (w * (1.0 + st * (c * c) / lat)).min(MAX_STRETCH))
}

/// The coverage met over a path of `depth` voxels in a voxel of coverage x (measured over one):
/// 1 − (1 − x)^depth, full coverage staying full (mirror of the shader's `thinned`, which says why).
fn thinned(x: f32, depth: f32) -> f32 {
    if x >= 1.0 || depth == 1.0 {
        x
    } else {
        1.0 - (1.0 - x).max(1.0e-30).powf(depth)
    }
}

/// The shader's `plane_crossing`: where the ray o + t·d crosses the plane n·(p − centre) = `mid`
/// (voxel-local units) of the voxel at `lo`, side `s`; nd = n·d, not 0.
fn plane_crossing(o: Vec3, lo: Vec3, s: f32, n: Vec3, nd: f32, mid: f32) -> f32 {
    let p0 = (o - lo) / s - Vec3::splat(0.5);
    (mid - n.dot(p0)) / (nd / s)
}

/// The shader's `near_voxel`: whether the ray at t is inside the voxel at `lo`, side `s`, or at
/// most `CROSS_MARGIN` voxels outside (see there).
fn near_voxel(o: Vec3, d: Vec3, lo: Vec3, s: f32, t: f32) -> bool {
    let q = (o + d * t - lo) / s;
    (0..3).all(|i| q[i] >= -CROSS_MARGIN && q[i] <= 1.0 + CROSS_MARGIN)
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
    hit_size: f32,
    hit_n: Vec3,
    /// What the shadow beam's skipped first 1.5 voxels transmit (the shader's `hit_skip`).
    hit_skip: f32,
    /// Every voxel composited, when the march is traced (`trace_pixel`); empty otherwise.
    log: Vec<Composite>,
}

/// How a traced voxel was met (the shader's cases in `run_step`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Met {
    /// One sheet, along its normal axis where the ray crosses its plane.
    Sheet,
    /// A thicker voxel's layer along the ray's dominant axis, once per layer.
    Layer,
    /// A thicker neighbour's layer, read from the empty voxel beside it (`beam_neighbour`).
    Neighbour,
    /// A wall entered from its far side, along the axis it closes.
    Wall,
}

impl Met {
    /// The case's name as the trace prints it.
    pub fn name(self) -> &'static str {
        match self {
            Met::Sheet => "sheet",
            Met::Layer => "layer",
            Met::Neighbour => "neighbour",
            Met::Wall => "wall",
        }
    }
}

/// One voxel the traced march composited: what a developer needs to tell why a pixel came out
/// as it did (which voxel, which case, how much of the beam it closed, how it was shaded).
#[derive(Clone, Debug)]
pub struct Composite {
    /// The instance read.
    pub instance: u32,
    /// Level of the voxel.
    pub level: u32,
    /// The voxel in that level's grid (the neighbour's where one stood in).
    pub voxel: [i32; 3],
    /// Distance along the ray (world units) where the step began.
    pub t: f32,
    /// The case that composited it.
    pub met: Met,
    /// The axis composited along.
    pub axis: u32,
    /// Beam samples (of 32) the read closed, thickening included; None in the ablations.
    pub closed: Option<u32>,
    /// Opacity this voxel added to the pixel.
    pub alpha: f32,
    /// Transmittance left after it.
    pub transmittance: f32,
    /// The visible normal it was shaded with (world).
    pub normal: Vec3,
    /// Resultant length of the normals behind `normal` (1: one orientation).
    pub spread: f32,
    /// n·l of that normal with the sun.
    pub n_dot_l: f32,
    /// The prefiltered max(0, n·l) the sun term used.
    pub diffuse: f32,
}

/// A pixel as the mirror renders it, with its march (`trace_pixel`).
#[derive(Clone, Debug)]
pub struct PixelTrace {
    /// The voxels composited along the view ray, front to back.
    pub composites: Vec<Composite>,
    /// The sun's visibility at the pixel's hit (1 without shadows).
    pub visibility: f32,
    /// The pixel: linear premultiplied RGBA, as `render` gives it.
    pub rgba: [f32; 4],
}

const ACTIVE: usize = crate::model::march::ACTIVE as usize;

/// What one step of a run did.
enum Step {
    Go,
    /// Stopped before a voxel to composite past the run's limit.
    Wait,
    Opaque,
}

/// One instance being marched along the ray (the shader's a_* arrays).
#[derive(Clone, Copy)]
struct Active {
    inst: u32,
    t: f32,
    end: f32,
    axis: u32,
    level: u32,
}

struct Texture<'a> {
    p: &'a Pyramid,
    idx: Vec<LevelIndex<'a>>,
}

struct Ctx<'a> {
    tex: Vec<Texture<'a>>,
    inst: Vec<InstanceGpu>,
    rp: RenderParams,
    cells: Vec<u32>,
    /// Log every composited voxel of the view ray (`trace_pixel`).
    trace: bool,
}

/// The per-ray state: the march's accumulators and its active instances.
struct Ray {
    m: March,
    st: State,
    steps: u32,
    active: Vec<Active>,
    /// The ray (eye-relative world): each instance's grid-space ray is made from it per run.
    o: Vec3,
    d: Vec3,
    /// The beam has met a voxel's surface slab (see the shader).
    engaged: bool,
    /// The layer along the dominant axis whose thicker content was composited last: (key,
    /// index).
    layer_done: Option<(u32, i32)>,
}

fn f3(n: [f64; 3]) -> Vec3 {
    Vec3::new(n[0] as f32, n[1] as f32, n[2] as f32)
}

/// The axis the ray travels along most (the first on a tie), as the shader picks it.
fn dominant_axis(d: Vec3) -> u32 {
    let ad = d.abs();
    if ad.x >= ad.y && ad.x >= ad.z {
        0
    } else if ad.y >= ad.z {
        1
    } else {
        2
    }
}

fn v3(a: [f32; 4]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

/// The shader's grid_point / grid_dir: eye-relative world into the instance's grid space.
fn grid_point(ins: &InstanceGpu, p: Vec3) -> Vec3 {
    grid_dir(ins, p) / ins.rot0[3] + v3(ins.eye)
}

fn grid_dir(ins: &InstanceGpu, d: Vec3) -> Vec3 {
    Vec3::new(
        v3(ins.rot0).dot(d),
        v3(ins.rot1).dot(d),
        v3(ins.rot2).dot(d),
    )
}

fn voxel_of(p: Vec3, s: f32, dims: [i32; 3]) -> [i32; 3] {
    [0, 1, 2].map(|a| ((p[a] / s).floor() as i32).clamp(0, dims[a] - 1))
}

/// The shader's box_span: (t_enter, t_exit, entry axis) of the ray in [0, hi].
fn box_span(o: Vec3, d: Vec3, hi: Vec3) -> (f32, f32, u32) {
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
        axis = dominant_axis(d);
    }
    let mut t1 = tf[0].min(tf[1]).min(tf[2]);
    if outside {
        t1 = -1.0;
    }
    (t0, t1, axis)
}

impl Ctx<'_> {
    fn level_for(&self, t: f32, levels: u32) -> u32 {
        if self.rp.size[3] != AUTO_LEVEL {
            return self.rp.size[3].min(levels - 1);
        }
        let w = (t * self.rp.eye[3]).max(1.0e-6);
        let k = (w.log2() + self.rp.fwd[3]).floor();
        k.clamp(0.0, (levels - 1) as f32) as u32
    }

    /// The shader's `gather`: the beam's 4×4 cells across axis `a`, `bw` voxels wide (the
    /// cone, at most a voxel), centred on `pm` (voxel-local) in voxel `x` of level `k`: cell
    /// (cu, cv) reads both samples of the mask cell under ⌊4·pm_u + bw·(cu − 1.5)⌋,
    /// ⌊4·pm_v + bw·(cv − 1.5)⌋, in the voxel or the neighbour across a side. Returns the
    /// beam's samples covered and, when it read any covered, the sum of the mean normals
    /// (normal × spread) of what was read, weighted by coverage, and that weight. Each cell
    /// reads the voxel along `a` that holds the plane through `pm` with depth slope `slope` (a
    /// sheet continues into the voxels above and below; 0 for a thick voxel), skipping voxels
    /// of one sheet when `thick_only`.
    #[allow(clippy::too_many_arguments)]
    fn gather(
        &self,
        tx: &Texture,
        k: u32,
        x: [i64; 3],
        a: u32,
        pm: Vec3,
        bw: [f32; 2],
        slope: [f32; 2],
        dims: [i32; 3],
        thick_only: bool,
    ) -> (u32, Option<(Vec3, f32)>) {
        let (u, w) = (((a + 1) % 3) as usize, ((a + 2) % 3) as usize);
        let mut bits = 0u32;
        let mut n = Vec3::ZERO;
        let mut wn = 0.0f32;
        let lane = |c: u32, b: f32| (c as f32 - 1.5) * b;
        for cv in 0..4u32 {
            let gw = (4.0 * pm[w] + lane(cv, bw[1])).floor() as i32;
            let dw = slope[1] * 0.25 * lane(cv, bw[1]);
            for cu in 0..4u32 {
                let gu = (4.0 * pm[u] + lane(cu, bw[0])).floor() as i32;
                let da = pm[a as usize] + slope[0] * 0.25 * lane(cu, bw[0]);
                let mut x2 = x;
                x2[u] += gu.div_euclid(4) as i64;
                x2[w] += gw.div_euclid(4) as i64;
                x2[a as usize] += ((da + dw).floor() as i32).clamp(-1, 1) as i64;
                if (0..3).any(|i| x2[i] < 0 || x2[i] >= dims[i] as i64) {
                    continue;
                }
                let Some(sv) = tx.idx[k as usize].voxel(x2) else {
                    continue;
                };
                if thick_only && is_sheet(&sv) {
                    continue;
                }
                let m = sv.mask[a as usize];
                let c = gu.rem_euclid(4) as u32 + 4 * gw.rem_euclid(4) as u32;
                let to = cu + 4 * cv;
                let (b0, b1) = ((m >> c) & 1, (m >> (16 + c)) & 1);
                bits |= (b0 << to) | (b1 << (16 + to));
                n += (b0 + b1) as f32 * sv.spread[a as usize] as f32 * f3(sv.normal[a as usize]);
                wn += (b0 + b1) as f32;
            }
        }
        (bits, (wn > 0.0).then_some((n, wn)))
    }

    /// The shader's `beam_neighbour`: a thicker voxel beside the empty voxel `v` (level k,
    /// side s) whose layer the beam meets where the ray crosses v's layer's mid plane inside v.
    #[allow(clippy::too_many_arguments)]
    fn beam_neighbour(
        &self,
        tx: &Texture,
        k: u32,
        v: [i32; 3],
        s: f32,
        o: Vec3,
        d: Vec3,
        dims: [i32; 3],
        fixed: u32,
    ) -> Option<([i32; 3], Voxel)> {
        let dn = dominant_axis(d) as usize;
        let tm = ((v[dn] as f32 + 0.5) * s - o[dn]) / d[dn];
        let vf = Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32);
        let pm = (o + d * tm) / s - vf;
        if (0..3).any(|i| pm[i] < 0.0 || pm[i] > 1.0) {
            return None;
        }
        let wb = if fixed == AUTO_LEVEL {
            tm * self.rp.eye[3] / s
        } else {
            1.0
        };
        let h = 0.5 * wb.min(1.0);
        let su: [i32; 3] = [0, 1, 2].map(|i| {
            if i == dn {
                0
            } else if pm[i] - h < 0.0 {
                -1
            } else if pm[i] + h > 1.0 {
                1
            } else {
                0
            }
        });
        // The side the beam reaches farthest past (the shader's one candidate).
        let (u, q) = ((dn + 1) % 3, (dn + 2) % 3);
        let over = |i: usize| (h - pm[i]).max(pm[i] + h - 1.0);
        let mut off = [0i32; 3];
        if over(q) > over(u) {
            off[q] = su[q];
        } else {
            off[u] = su[u];
        }
        let vn = [0, 1, 2].map(|i| v[i] + off[i]);
        if off == [0; 3] || (0..3).any(|i| vn[i] < 0 || vn[i] >= dims[i]) {
            return None;
        }
        if let Some(nv) = tx.idx[k as usize].voxel(vn.map(|c| c as i64)) {
            if !is_sheet(&nv) {
                return Some((vn, nv));
            }
        }
        None
    }

    /// The shader's `layer_repeat`: how far the thicker voxel `x`'s mask `m` along `dom` repeats
    /// in a layer beside it (see there).
    fn layer_repeat(
        &self,
        tx: &Texture,
        k: u32,
        x: [i64; 3],
        dom: usize,
        m: u32,
        dims: [i32; 3],
    ) -> f32 {
        let a1 = m.count_ones() as f32;
        let mut rep = 0.0f32;
        for side in [-1i64, 1] {
            let mut x2 = x;
            x2[dom] += side;
            if x2[dom] < 0 || x2[dom] >= dims[dom] as i64 {
                continue;
            }
            let Some(nv) = tx.idx[k as usize].voxel(x2) else {
                continue;
            };
            let mn = nv.mask[dom];
            let a2 = mn.count_ones() as f32;
            let e = a1 * a2 / 32.0;
            let lo = a1.min(a2);
            if lo - e > 0.5 {
                rep = rep.max((((m & mn).count_ones() as f32 - e) / (lo - e)).clamp(0.0, 1.0));
            }
        }
        rep
    }

    fn sh(&self, inst: u32) -> f32 {
        self.inst[inst as usize].rot0[3]
    }

    /// One step of active instance j (the body of the shader's `run` loop).
    fn step(&self, r: &mut Ray, j: usize, limit: f32, first: bool, shade: bool) -> Step {
        let a_j = r.active[j];
        let ins = &self.inst[a_j.inst as usize];
        let tx = &self.tex[ins.eye[3].to_bits() as usize];
        let levels = tx.p.levels.len() as u32;
        let sh = ins.rot0[3];
        let (o, d) = (grid_point(ins, r.o), grid_dir(ins, r.d));
        let t = a_j.t;
        let k = if a_j.level == AUTO_LEVEL {
            self.level_for(t, levels)
        } else {
            a_j.level
        };
        let s = (1u32 << k) as f32;
        let lv = &tx.p.levels[k as usize];
        let dims = lv.grid().dims.map(|x| x as i32);
        let nudge = (1.0e-4 * s).max(t * 4.0e-6);
        let pt = o + d * (t + nudge);
        let v = voxel_of(pt, s, dims);
        let vv = Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32);
        let (mut lo, mut hi) = (vv * s, vv * s + Vec3::splat(s));
        let x = v.map(|c| c as i64);
        let allocated = brick_allocated(lv, x);
        let mut nb: Option<([i32; 3], Voxel)> = None;
        if !allocated {
            let mut bs = s * 8.0;
            let mut b = Vec3::new((v[0] / 8) as f32, (v[1] / 8) as f32, (v[2] / 8) as f32) * bs;
            // The largest empty brick above (see the shader).
            for k2 in k + 1..levels {
                let s2 = (1u32 << k2) as f32;
                let l2 = &tx.p.levels[k2 as usize];
                let v2 = voxel_of(pt, s2, l2.grid().dims.map(|x| x as i32));
                if brick_allocated(l2, v2.map(|c| c as i64)) {
                    break;
                }
                bs = s2 * 8.0;
                b = Vec3::new((v2[0] / 8) as f32, (v2[1] / 8) as f32, (v2[2] / 8) as f32) * bs;
            }
            lo = b;
            hi = b + Vec3::splat(bs);
        } else if !lv.occupied(x) {
            // An empty voxel in an occupied brick: skip the empty voxel one or two levels up
            // where that one is empty too (see the shader) — unless the beam meets a
            // neighbour's layer here.
            if self.rp.flags[0] | self.rp.flags[1] == 0 {
                nb = self.beam_neighbour(tx, k, v, s, o, d, dims, a_j.level);
            }
            for up in 1..=2u32 {
                let kj = k + up;
                if kj >= levels || nb.is_some() {
                    break;
                }
                let sj = (1u32 << kj) as f32;
                let lj = &tx.p.levels[kj as usize];
                let vj = voxel_of(pt, sj, lj.grid().dims.map(|x| x as i32));
                if lj.occupied(vj.map(|c| c as i64)) {
                    break;
                }
                lo = Vec3::new(vj[0] as f32, vj[1] as f32, vj[2] as f32) * sj;
                hi = lo + Vec3::splat(sj);
            }
        }
        let mut vx = allocated.then(|| tx.idx[k as usize].voxel(x)).flatten();
        // The neighbour whose layer the beam meets here stands in for the empty voxel.
        let (v, vv, x) = match nb {
            Some((n, nv)) => {
                vx = Some(nv);
                (
                    n,
                    Vec3::new(n[0] as f32, n[1] as f32, n[2] as f32),
                    n.map(|c| c as i64),
                )
            }
            None => (v, vv, x),
        };
        // A voxel to composite at or past `limit` waits for its turn, but never on a run's
        // first step (see the shader).
        if vx.is_some() && !first && t * sh >= limit {
            return Step::Wait;
        }
        let (te, ae) = box_exit(o, d, lo, hi);
        r.active[j].t = te.max(t + 0.1 * nudge);
        r.active[j].axis = ae;
        let Some(vx) = vx else {
            return Step::Go;
        };
        let te = r.active[j].t;
        let lo_v = vv * s;
        // The axis to composite (see the shader): the ray's dominant axis; in a voxel holding
        // one sheet, the sheet's normal axis where the beam meets its slab, nothing beside it.
        let sb = vx.slab_axis();
        let n_s = f3(vx.normal[sb]);
        let ca = (o + d * t - lo_v) / s - Vec3::splat(0.5);
        let cb = (o + d * te - lo_v) / s - Vec3::splat(0.5);
        let (da, db) = (n_s.dot(ca), n_s.dot(cb));
        let w = if a_j.level == AUTO_LEVEL {
            t * self.rp.eye[3] / s
        } else {
            1.0
        };
        let nd = n_s.dot(d);
        let rb = BEAM_HALF * w * (1.0 - nd * nd).max(0.0).sqrt();
        let (slo, shi) = (vx.slab[0] as f32, vx.slab[1] as f32);
        let band = da.max(db) + rb >= slo - 1.0e-3 && da.min(db) - rb <= shi + 1.0e-3;
        let sheet = is_sheet(&vx);
        let rho3 = vx.rho.map(|x| x as f32);
        let dom = dominant_axis(d);
        let mut a = dom;
        // Where the ray crosses the mid plane of the voxel's layer along `dom`, and that of the
        // voxel's slab (where it does not run along the slab).
        let t_mid = ((v[dom as usize] as f32 + 0.5) * s - o[dom as usize]) / d[dom as usize];
        let slab_crossed = nd.abs() > 1.0e-6;
        let crossed = sheet && slab_crossed;
        let t_cross = if slab_crossed {
            plane_crossing(o, lo_v, s, n_s, nd, 0.5 * (slo + shi))
        } else {
            t_mid
        };
        let ablation = self.rp.flags[0] | self.rp.flags[1] != 0;
        // Beside a sheet nothing is met, nor in its slab where the ray crosses its plane in
        // another voxel — unless the beam has met a slab before and leaves by a face the sheet
        // closes (see the shader). Being in a slab engages the beam either way.
        let mut beside_wall = false;
        let was_engaged = r.engaged;
        r.engaged |= band;
        if sheet {
            let meets = band && crossed && near_voxel(o, d, lo_v, s, t_cross);
            if !meets {
                if !(was_engaged && rho3[ae as usize] >= 1.0) {
                    return Step::Go;
                }
                beside_wall = true;
                a = ae;
            } else {
                a = dominant_axis(n_s);
            }
        }
        let key = a_j.inst * 16 + k;
        if !sheet && !ablation {
            // A thicker voxel's layer is met once (see the shader).
            let here = (key, v[dom as usize]);
            if r.layer_done == Some(here) {
                return Step::Go;
            }
            r.layer_done = Some(here);
        }
        // The ablations' path length through the voxel (see `thinned`); a sheet is met once.
        let depth = if sheet {
            1.0
        } else {
            ((te - t) / s).min(1.732_050_8)
        };
        let before = r.st.transmittance();
        let mut gathered: Option<(Vec3, f32)> = None;
        let mut closed = None;
        let exponential = self.rp.flags[0] == 1;
        if beside_wall && (exponential || self.rp.flags[1] == 1) {
            r.st.composite(rho3[a as usize], u32::MAX, a, key, depth);
        } else if self.rp.flags[1] == 1 {
            r.st.composite(vx.iso as f32, 0, a, key, depth);
        } else if !exponential {
            // The beam's samples read where the beam is (see the shader's `gather`).
            // A sheet is read where the ray crosses its mid plane (within this voxel's segment),
            // a thicker layer where the ray reaches its content (see the shader).
            let mut tc = t_mid;
            let di = dom as usize;
            if sheet {
                tc = t_cross.clamp(t.min(te), t.max(te));
            } else if slab_crossed && n_s[di].abs() > LAYER_SLAB_FACING {
                // At the slab's mid plane, within the layer (see LAYER_SLAB_FACING).
                let ta = (v[di] as f32 * s - o[di]) / d[di];
                let tb = ta + s / d[di];
                tc = t_cross.clamp(ta.min(tb), ta.max(tb));
            }
            if beside_wall {
                // Into the wall from its far side: read where the ray is (see the shader).
                tc = 0.5 * (t + te);
            }
            let pm = (o + d * tc - lo_v) / s;
            // A sheet's plane across the beam (its depth along a per lateral unit).
            let mut slope = [0.0f32; 2];
            let ai = a as usize;
            if sheet && !beside_wall && n_s[ai].abs() > 1.0e-3 {
                let (ua, wa) = ((ai + 1) % 3, (ai + 2) % 3);
                slope = [ua, wa].map(|c| (-n_s[c] / n_s[ai]).clamp(-2.0, 2.0));
            }
            let bw = if sheet || beside_wall {
                [w.min(1.0); 2]
            } else {
                footprint(d, a as usize, w.min(1.0))
            };
            let (mut bits, n) = self.gather(tx, k, x, a, pm, bw, slope, dims, !sheet);
            // A neighbour read from beside it is not thickened (see the shader).
            if !sheet && nb.is_none() {
                let own = vx.mask[a as usize].count_ones() as f32 / 32.0;
                let path = layer_path(
                    d,
                    Vec3::from(rho3),
                    vx.spread[dom as usize] as f32 * f3(vx.normal[dom as usize]),
                    dom as usize,
                );
                let rep = self.layer_repeat(tx, k, x, dom as usize, vx.mask[a as usize], dims);
                bits = thickened(bits, own, 1.0 + (path - 1.0) * (1.0 - rep), v, k);
            }
            gathered = n;
            closed = Some(bits.count_ones());
            r.st.composite(rho3[a as usize], bits, a, key, depth);
        } else {
            // The exponential ablation: ρ alone.
            r.st.composite(rho3[a as usize], 0, a, key, depth);
        }
        let after = r.st.transmittance();
        if shade {
            // Shade by what the viewer sees: the visible normals of the three axes, each turned
            // toward the viewer and weighted by its projected share |d_a|·ρ_a (the gathered
            // normal where the beam read its neighbours).
            // A stored normal faces +ax: turned toward the viewer.
            let toward = |n: Vec3, ax: usize| if d[ax] > 0.0 { -n } else { n };
            let mean = |ax: usize| vx.spread[ax] as f32 * f3(vx.normal[ax]);
            let (mut n, wn) = match gathered {
                Some((g, wn)) => (facing(g, d), wn),
                None if sheet => (facing(mean(a as usize), d), 1.0),
                None => (
                    (0..3)
                        .map(|ax| d[ax].abs() * rho3[ax] * toward(mean(ax), ax))
                        .sum(),
                    (0..3).map(|ax| d[ax].abs() * rho3[ax]).sum(),
                ),
            };
            // How far the normals behind n agree (1: one orientation).
            let spread;
            if n.length() > 0.0 && wn > 0.0 {
                spread = (n.length() / wn).min(1.0);
                n = n.normalize();
            } else {
                n = toward(f3(vx.normal[a as usize]), a as usize);
                spread = vx.spread[a as usize] as f32;
            }
            n = v3(ins.rot0) * n.x + v3(ins.rot1) * n.y + v3(ins.rot2) * n.z;
            let alb = match vx.albedo {
                Some(a) => f3(a),
                None => Vec3::from(tx.p.albedo),
            } * v3(ins.tint);
            let alpha = before - after;
            let l = v3(self.rp.sun);
            let lit = diffuse(n, spread, -r.d, l);
            r.m.sun += alpha * alb * self.rp.sun[3] * lit;
            if self.trace {
                r.m.log.push(Composite {
                    instance: a_j.inst,
                    level: k,
                    voxel: v,
                    t: t * sh,
                    met: if beside_wall {
                        Met::Wall
                    } else if nb.is_some() {
                        Met::Neighbour
                    } else if sheet {
                        Met::Sheet
                    } else {
                        Met::Layer
                    },
                    axis: a,
                    closed,
                    alpha,
                    transmittance: after,
                    normal: n,
                    spread,
                    n_dot_l: n.dot(l),
                    diffuse: lit,
                });
            }
            r.m.amb += alpha * alb * self.rp.albedo[3];
            if r.m.hit_t < 0.0 && after <= 0.5 {
                r.m.hit_t = t * ins.rot0[3];
                r.m.hit_level = k;
                r.m.hit_size = s * ins.rot0[3];
                r.m.hit_n = n;
                r.m.hit_skip = if sheet {
                    1.0
                } else {
                    (1.0 - vx.iso as f32)
                        .max(1.0e-6)
                        .powf(1.5 * (1.0 - (-(k as f32)).exp2()))
                };
            }
        }
        if after < T_MIN {
            Step::Opaque
        } else {
            Step::Go
        }
    }

    fn world_t(&self, a: &Active) -> f32 {
        a.t * self.sh(a.inst)
    }

    /// The shader's `run`: steps of instance j until it would composite past `limit` or leaves
    /// its box; true when the ray is opaque.
    fn run(&self, r: &mut Ray, j: usize, limit: f32, shade: bool) -> bool {
        let end = r.active[j].end;
        let mut first = true;
        loop {
            if r.steps >= MAX_STEPS {
                return false;
            }
            r.steps += 1;
            let was_first = std::mem::replace(&mut first, false);
            match self.step(r, j, limit, was_first, shade) {
                Step::Opaque => return true,
                Step::Wait => return false,
                Step::Go => {}
            }
            if r.active[j].t >= end {
                return false;
            }
        }
    }

    /// The shader's remove_active: the last takes the place of j.
    fn remove(r: &mut Ray, j: usize) {
        r.active.swap_remove(j);
    }

    /// The shader's `march`: one event per turn (see there) — take the next instance listed in
    /// the cell, or run the nearest active one, or move to the next cell.
    fn march(&self, o: Vec3, d: Vec3, beam: f32, shade: bool) -> March {
        let mut r = Ray {
            m: March {
                sun: Vec3::ZERO,
                amb: Vec3::ZERO,
                t: 1.0,
                hit_t: -1.0,
                hit_level: 0,
                hit_size: 0.0,
                hit_n: Vec3::ZERO,
                hit_skip: 1.0,
                log: Vec::new(),
            },
            st: State::new(self.rp.flags[0] | self.rp.flags[1] != 0),
            steps: 0,
            active: Vec::with_capacity(ACTIVE),
            o,
            d,
            engaged: false,
            layer_done: None,
        };
        let dims = self.rp.top_dims.map(|x| x as i32);
        let cell = v3(self.rp.top_cell);
        let ol = o - v3(self.rp.top_lo);
        let ext = Vec3::new(dims[0] as f32, dims[1] as f32, dims[2] as f32) * cell;
        let (s0, s1, _) = box_span(ol, d, ext);
        if s0 >= s1 {
            return r.m;
        }
        let p0 = ol + d * s0;
        let mut c = [0, 1, 2].map(|a| ((p0[a] / cell[a]).floor() as i32).clamp(0, dims[a] - 1));
        let mut next = [0f32; 3];
        let mut delta = [0f32; 3];
        let mut stepv = [0i32; 3];
        for a in 0..3 {
            stepv[a] = if d[a] > 0.0 { 1 } else { -1 };
            let first = (c[a] + (d[a] > 0.0) as i32) as f32 * cell[a];
            next[a] = if d[a] == 0.0 {
                1.0e30
            } else {
                (first - ol[a]) / d[a]
            };
            delta[a] = if d[a] == 0.0 {
                1.0e30
            } else {
                cell[a] / d[a].abs()
            };
        }
        let cell_index = |c: [i32; 3]| {
            c[0] as usize
                + self.rp.top_dims[0] as usize
                    * (c[1] as usize + self.rp.top_dims[1] as usize * c[2] as usize)
        };
        let mut b0 = s0;
        let mut b1 = next[0].min(next[1].min(next[2])).min(s1);
        let mut ci = cell_index(c);
        let (mut q, mut q_end) = (self.cells[ci], self.cells[ci + 1]);
        let mut first_cell = true;
        let mut last = false;
        // An instance waiting for a free slot, and its entry in world units.
        let mut pending: Option<(Active, f32)> = None;
        for _turn in 0..4 * MAX_STEPS {
            if r.steps >= MAX_STEPS {
                break;
            }
            // The cell's listed instances, all in one turn (see the shader).
            while q < q_end && pending.is_none() {
                let id = self.cells[q as usize];
                q += 1;
                let ins = &self.inst[id as usize];
                let tx = &self.tex[ins.eye[3].to_bits() as usize];
                let sh = ins.rot0[3];
                let (og, dg) = (grid_point(ins, o), grid_dir(ins, d));
                let g0 = tx.p.levels[0].grid().dims;
                let (g_in, g_out, g_axis) =
                    box_span(og, dg, Vec3::new(g0[0] as f32, g0[1] as f32, g0[2] as f32));
                let enter = g_in * sh;
                if g_in >= g_out || enter >= b1 || (!first_cell && enter < b0) {
                    continue;
                }
                let level = if beam > 0.0 {
                    let kb = (beam / sh).log2().round();
                    kb.clamp(0.0, (tx.p.levels.len() - 1) as f32) as u32
                } else {
                    AUTO_LEVEL
                };
                let a = Active {
                    inst: id,
                    t: g_in,
                    end: g_out,
                    axis: g_axis,
                    level,
                };
                if r.active.len() < ACTIVE {
                    r.active.push(a);
                } else {
                    pending = Some((a, enter));
                }
            }
            let (mut jn, mut tn, mut second) = (0, 1.0e30f32, 1.0e30f32);
            for i in 0..r.active.len() {
                let ti = self.world_t(&r.active[i]);
                if ti < tn {
                    second = tn;
                    jn = i;
                    tn = ti;
                } else {
                    second = second.min(ti);
                }
            }
            let (j, limit);
            if let Some((p, p_enter)) = pending {
                if r.active.len() < ACTIVE {
                    r.active.push(p);
                    pending = None;
                    continue;
                }
                if tn < p_enter {
                    (j, limit) = (jn, second.min(p_enter));
                } else {
                    (j, limit) = (0, 1.0e30);
                }
            } else {
                let until = if last { 1.0e30 } else { b1 };
                if !r.active.is_empty() && tn < until {
                    (j, limit) = (jn, second.min(until));
                } else if last {
                    break;
                } else if b1 >= s1 {
                    last = true;
                    continue;
                } else {
                    // On to the next cell that lists something (or the last one).
                    loop {
                        b0 = b1;
                        first_cell = false;
                        let a = if next[0] <= next[1] && next[0] <= next[2] {
                            0
                        } else if next[1] <= next[2] {
                            1
                        } else {
                            2
                        };
                        c[a] += stepv[a];
                        next[a] += delta[a];
                        if (0..3).any(|a| c[a] < 0 || c[a] >= dims[a]) {
                            last = true;
                            break;
                        }
                        b1 = next[0].min(next[1].min(next[2])).min(s1);
                        ci = cell_index(c);
                        (q, q_end) = (self.cells[ci], self.cells[ci + 1]);
                        if q < q_end || b1 >= s1 {
                            break;
                        }
                    }
                    continue;
                }
            }
            if self.run(&mut r, j, limit, shade) {
                r.m.t = 0.0;
                return r.m;
            }
            if r.active[j].t >= r.active[j].end {
                Self::remove(&mut r, j);
            }
        }
        r.m.t = r.st.transmittance();
        r.m
    }

    fn ray_dir(&self, px: f32, py: f32) -> Vec3 {
        let r = &self.rp;
        let x = (2.0 * px / r.size[0] as f32 - 1.0) * r.right[3];
        let y = (1.0 - 2.0 * py / r.size[1] as f32) * r.up[3];
        (v3(r.fwd) + v3(r.right) * x + v3(r.up) * y).normalize()
    }

    fn pixel(&self, px: f32, py: f32) -> [f32; 4] {
        self.traced(px, py).rgba
    }

    /// The pixel at (px, py) with its view ray's march (logged when `self.trace`).
    fn traced(&self, px: f32, py: f32) -> PixelTrace {
        let d = self.ray_dir(px, py);
        let m = self.march(Vec3::ZERO, d, 0.0, true);
        let mut v = 1.0;
        let l = v3(self.rp.sun);
        if self.rp.flags[2] == 1 && m.hit_t >= 0.0 && m.hit_n.dot(l) <= 0.0 {
            v = 0.0;
        } else if self.rp.flags[2] == 1 && m.hit_t >= 0.0 {
            let start = d * m.hit_t + l * (1.5 * m.hit_size);
            v = self.march(start, l, m.hit_size, false).t * m.hit_skip;
        }
        let c = m.sun * v + m.amb;
        PixelTrace {
            composites: m.log,
            visibility: v,
            rgba: [c.x, c.y, c.z, 1.0 - m.t],
        }
    }
}

fn brick_allocated(l: &crate::texture::pyramid::Level, x: [i64; 3]) -> bool {
    let bd = l.grid().brick_dims();
    let b = (x[0] / 8) as usize
        + bd[0] as usize * ((x[1] / 8) as usize + bd[1] as usize * (x[2] / 8) as usize);
    l.pool.index[b] != crate::texture::brick_pool::EMPTY
}

/// Renders one pyramid on the CPU: linear premultiplied RGBA, row 0 at the top.
pub fn render(p: &Pyramid, s: &Settings) -> Vec<[f32; 4]> {
    render_instanced(&Instanced::single(p), s)
}

/// Renders a scene of instances on the CPU, as the shader does.
pub fn render_instanced(scene: &Instanced, s: &Settings) -> Vec<[f32; 4]> {
    use rayon::prelude::*;
    let ctx = Ctx::new(scene, s, false);
    let (w, h) = (s.camera.width, s.camera.height);
    (0..w * h)
        .into_par_iter()
        .map(|i| ctx.pixel((i % w) as f32 + 0.5, (i / w) as f32 + 0.5))
        .collect()
}

/// Pixel (x, y) of `render_instanced` (row 0 at the top) with every voxel its view ray
/// composited: the per-pixel trace to diagnose an image by (`hitex render --trace`).
pub fn trace_pixel(scene: &Instanced, s: &Settings, x: u32, y: u32) -> PixelTrace {
    Ctx::new(scene, s, true).traced(x as f32 + 0.5, y as f32 + 0.5)
}

impl<'a> Ctx<'a> {
    fn new(scene: &'a Instanced, s: &Settings, trace: bool) -> Self {
        let top = top_grid(scene);
        // The mirror reads the pyramids themselves; the shader's texture table is all it needs.
        let textures = texture_table(&scene.shapes()).unwrap_or_default();
        Ctx {
            tex: scene
                .pyramids
                .iter()
                .map(|p| Texture {
                    p,
                    idx: p.levels.iter().map(LevelIndex::new).collect(),
                })
                .collect(),
            inst: records(&scene.grids(), &scene.instances, s.camera.eye),
            rp: params(&textures, scene.instances.len(), &top, s),
            cells: top.cells,
            trace,
        }
    }
}
