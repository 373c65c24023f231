// The cone march (DESIGN step 8): a fragment pass on a fullscreen triangle. Per pixel a cone from
// the eye, width t·(pixel angle) at distance t; a digitized line (3D DDA) through the pyramid,
// each step at the level whose voxel matches the cone width (+ LOD bias) or a forced level; empty
// bricks skipped whole (the largest empty brick above, and empty voxels one or two levels up); each step crosses one voxel face and composites the voxel entered with
// its density along that axis (the denser of entry and exit axis where the line turns), by the
// correlated model of src/cpu/composite.rs (or the
// exponential ablation); prefiltered Lambert shading from the voxel's visible normal; shadows by
// a second march toward the sun from where the pixel's opacity passes ½. CPU mirror:
// src/cpu/cone_march.rs. Everything is in level-0 grid space (voxels).

struct LevelInfo {
    // xyz: voxel dims; w: first entry of this level in index_all
    dims: vec4<u32>,
    // xyz: brick dims; w: first slot of this level in the per-slot arrays
    bricks: vec4<u32>,
}

struct RenderParams {
    // grid-space eye; w: pixel angle (cone width per unit distance)
    eye: vec4<f32>,
    // w: tan(fov/2)·aspect
    right: vec4<f32>,
    // w: tan(fov/2)
    up: vec4<f32>,
    // w: LOD bias
    fwd: vec4<f32>,
    // xyz: unit vector toward the sun; w: E/π
    sun: vec4<f32>,
    // xyz: the scene albedo where the payload has none; w: ambient A
    albedo: vec4<f32>,
    // x, y: image size; z: level count; w: forced level or AUTO_LEVEL
    size: vec4<u32>,
    // x: 1 = exponential transmittance; y: 1 = isotropic density; z: shadows; w: payload stride
    flags: vec4<u32>,
    levels: array<LevelInfo, 16>,
}

@group(0) @binding(0) var<uniform> rp: RenderParams;
@group(0) @binding(1) var<storage, read> index_all: array<u32>;
@group(0) @binding(2) var<storage, read> masks_all: array<u32>;
@group(0) @binding(3) var<storage, read> kept_all: array<u32>;
// Per slot and mask word: the payload index of the word's first set bit (offset + rank so far).
@group(0) @binding(4) var<storage, read> ranks_all: array<u32>;
@group(0) @binding(5) var<storage, read> payload_all: array<u32>;

const AUTO_LEVEL: u32 = 0xffffffffu;
const MAX_STEPS: u32 = 4096u;
const T_MIN: f32 = 1.0e-3;
// Mirror: src/cpu/reduce.rs EDGE_CLOSE, EDGE_OVERLAP.
const EDGE_CLOSE: f32 = 0.97;
const EDGE_OVERLAP: f32 = 1.9;

// ---- transmittance state (src/cpu/composite.rs): one 4×4 cell state per axis (the cells are
// that axis's cross-section), all restarted when the level changes ----
var<private> t_base: f32;
var<private> cells: array<vec4<f32>, 12>;
var<private> sums: array<vec4<f32>, 12>;
var<private> closed: vec3<u32>;
var<private> edge: vec3<u32>;
var<private> cur_level: u32;
// cells_mean of each axis, kept current (only the axis composited changes).
var<private> means: vec3<f32>;

fn lanes(bits: u32, q: u32) -> vec4<bool> {
    let b = bits >> (4u * q);
    return vec4<bool>((b & 1u) != 0u, (b & 2u) != 0u, (b & 4u) != 0u, (b & 8u) != 0u);
}

fn cells_mean(a: u32) -> f32 {
    var t = 0.0;
    for (var q = 0u; q < 4u; q++) {
        let s = sums[4u * a + q];
        let edge_t = select(vec4<f32>(1.0) - s, vec4<f32>(0.0), s >= vec4<f32>(EDGE_CLOSE));
        let use_edge = lanes(edge[a], q) & (s <= vec4<f32>(EDGE_OVERLAP));
        var c = select(cells[4u * a + q], edge_t, use_edge);
        c = select(c, vec4<f32>(0.0), lanes(closed[a], q));
        t += c.x + c.y + c.z + c.w;
    }
    return t / 16.0;
}

fn transmittance() -> f32 {
    if (rp.flags.x == 1u) {
        return t_base;
    }
    return t_base * means.x * means.y * means.z;
}

fn reset_cells() {
    for (var q = 0u; q < 12u; q++) {
        cells[q] = vec4<f32>(1.0);
        sums[q] = vec4<f32>(0.0);
    }
    closed = vec3<u32>(0u);
    edge = vec3<u32>(0u);
    means = vec3<f32>(1.0);
}

fn composite(rho: f32, mask: u32, axis: u32, level: u32) {
    if (rp.flags.x == 1u) {
        t_base *= 1.0 - rho;
        return;
    }
    // The cells are cross-sections at one level: a new level starts afresh with what got through.
    if (level != cur_level) {
        t_base = transmittance();
        reset_cells();
        cur_level = level;
    }
    if (rho <= 0.0) {
        return;
    }
    let full = mask >> 16u;
    let partial = (mask & 0xffffu) & ~full;
    let p = partial_fill(rho, mask);
    closed[axis] |= full;
    if (full != 0u) {
        edge[axis] |= partial;
    }
    for (var q = 0u; q < 4u; q++) {
        let l = lanes(partial, q);
        let i = 4u * axis + q;
        cells[i] = select(cells[i], cells[i] * (1.0 - p), l);
        sums[i] = select(sums[i], sums[i] + vec4<f32>(p), l);
    }
    means[axis] = cells_mean(axis);
}

// ---- the pyramid ----
fn slot_of(k: u32, v: vec3<i32>) -> u32 {
    let li = rp.levels[k];
    let b = vec3<u32>(v) / BRICK;
    let s = index_all[li.dims.w + b.x + li.bricks.x * (b.y + li.bricks.y * b.z)];
    if (s == EMPTY) {
        return EMPTY;
    }
    return li.bricks.w + s;
}

fn bit_of(v: vec3<i32>) -> u32 {
    let l = vec3<u32>(v) % BRICK;
    return l.x + BRICK * (l.y + BRICK * l.z);
}

fn has_bit(arr_word: u32, bit: u32) -> bool {
    return (arr_word & (1u << (bit & 31u))) != 0u;
}

fn payload_base(gslot: u32, bit: u32) -> u32 {
    let w = gslot * BRICK_WORDS + (bit >> 5u);
    let r = ranks_all[w] + countOneBits(kept_all[w] & ((1u << (bit & 31u)) - 1u));
    return r * rp.flags.w;
}

// Exit of the ray from the box [lo, hi]: (t, axis).
fn box_exit(o: vec3<f32>, d: vec3<f32>, lo: vec3<f32>, hi: vec3<f32>) -> vec2<f32> {
    let inv = 1.0 / d;
    let tf = select((lo - o) * inv, (hi - o) * inv, d > vec3<f32>(0.0));
    let t = select(tf, vec3<f32>(1.0e30), d == vec3<f32>(0.0));
    if (t.x <= t.y && t.x <= t.z) {
        return vec2<f32>(t.x, 0.0);
    }
    if (t.y <= t.z) {
        return vec2<f32>(t.y, 1.0);
    }
    return vec2<f32>(t.z, 2.0);
}

fn level_for(t: f32) -> u32 {
    if (rp.size.w != AUTO_LEVEL) {
        return rp.size.w;
    }
    let w = max(t * rp.eye.w, 1.0e-6);
    let k = floor(log2(w) + rp.fwd.w);
    return u32(clamp(k, 0.0, f32(rp.size.z - 1u)));
}

struct March {
    sun: vec3<f32>,
    amb: vec3<f32>,
    t: f32,
    hit_t: f32,
    hit_level: u32,
    // the visible normal where the opacity passed ½
    hit_n: vec3<f32>,
}

// Marches from t0 to t1 along o + t·d, entering by `axis`; level `fixed` (or AUTO_LEVEL: by the
// cone width). Shading is accumulated unless `shade` is false.
fn march(o: vec3<f32>, d: vec3<f32>, t0: f32, t1: f32, axis0: u32, fixed: u32, shade: bool) -> March {
    var m: March;
    m.sun = vec3<f32>(0.0);
    m.amb = vec3<f32>(0.0);
    m.hit_t = -1.0;
    m.hit_level = 0u;
    m.hit_n = vec3<f32>(0.0);
    t_base = 1.0;
    reset_cells();
    cur_level = 99u;
    var t = t0;
    var axis = axis0;
    let l = rp.sun.xyz;
    for (var step = 0u; step < MAX_STEPS; step++) {
        if (t >= t1) {
            break;
        }
        var k = fixed;
        if (fixed == AUTO_LEVEL) {
            k = level_for(t);
        }
        let s = f32(1u << k);
        let dims = vec3<i32>(rp.levels[k].dims.xyz);
        // Probe just past t. The nudge grows with t: far from the eye a fixed 1e-4 voxel is below
        // f32's step at t, and the march would stall on one face.
        let nudge = max(1.0e-4 * s, t * 4.0e-6);
        let p = o + d * (t + nudge);
        let v = clamp(vec3<i32>(floor(p / s)), vec3<i32>(0), dims - vec3<i32>(1));
        let gslot = slot_of(k, v);
        var lo = vec3<f32>(v) * s;
        var hi = lo + vec3<f32>(s);
        if (gslot == EMPTY) {
            // An empty brick: skip it whole — or the largest empty brick above it (each level
            // up doubles its side).
            var bs = s * f32(BRICK);
            var b = vec3<f32>(v / i32(BRICK)) * bs;
            for (var k2 = k + 1u; k2 < rp.size.z; k2++) {
                let s2 = f32(1u << k2);
                let d2 = vec3<i32>(rp.levels[k2].dims.xyz);
                let v2 = clamp(vec3<i32>(floor(p / s2)), vec3<i32>(0), d2 - vec3<i32>(1));
                if (slot_of(k2, v2) != EMPTY) {
                    break;
                }
                bs = s2 * f32(BRICK);
                b = vec3<f32>(v2 / i32(BRICK)) * bs;
            }
            lo = b;
            hi = b + vec3<f32>(bs);
        } else if (!has_bit(masks_all[gslot * BRICK_WORDS + (bit_of(v) >> 5u)], bit_of(v))) {
            // An empty voxel in an occupied brick: skip the empty voxel one or two levels up
            // (2 or 4 voxels a side) where that one is empty too — the walk spends most of its
            // steps here otherwise.
            for (var up = 1u; up <= 2u; up++) {
                let kj = k + up;
                if (kj >= rp.size.z) {
                    break;
                }
                let sj = f32(1u << kj);
                let dj = vec3<i32>(rp.levels[kj].dims.xyz);
                let vj = clamp(vec3<i32>(floor(p / sj)), vec3<i32>(0), dj - vec3<i32>(1));
                let gj = slot_of(kj, vj);
                if (gj != EMPTY && has_bit(masks_all[gj * BRICK_WORDS + (bit_of(vj) >> 5u)], bit_of(vj))) {
                    break;
                }
                lo = vec3<f32>(vj) * sj;
                hi = lo + vec3<f32>(sj);
            }
        }
        let e = box_exit(o, d, lo, hi);
        if (gslot != EMPTY) {
            let bit = bit_of(v);
            if (has_bit(kept_all[gslot * BRICK_WORDS + (bit >> 5u)], bit)) {
                let o5 = payload_base(gslot, bit);
                // Only what this step uses is decoded (format.wgsl has the layout).
                let w0 = payload_all[o5];
                let rhos = vec3<f32>(dequantize_unit(w0), dequantize_unit(w0 >> 8u), dequantize_unit(w0 >> 16u));
                // A step that turns (enters by one axis, leaves by another) crosses both faces:
                // it takes the denser of the two axes, so a wall cannot be slipped through
                // sideways (the rule hidden-voxel culling assumes).
                let out_axis = u32(e.y);
                let a = select(axis, out_axis, rhos[out_axis] > rhos[axis]);
                var rho = rhos[a];
                var mask = payload_all[o5 + 1u + a];
                if (rp.flags.y == 1u) {
                    rho = dequantize_unit(w0 >> 24u);
                    mask = 0xffffu;
                }
                let before = transmittance();
                composite(rho, mask, a, k);
                let after = transmittance();
                if (shade) {
                    let alpha = before - after;
                    let nw = payload_all[o5 + 4u + a / 2u];
                    var n = oct_decode(select(nw & 0xffffu, nw >> 16u, a == 1u));
                    // The stored normal faces +a: flip it toward the viewer.
                    if (d[a] > 0.0) {
                        n = -n;
                    }
                    var alb = rp.albedo.xyz;
                    if (rp.flags.w > PAYLOAD_WORDS) {
                        alb = unpack_rgb8(payload_all[o5 + PAYLOAD_WORDS]);
                    }
                    m.sun += alpha * alb * rp.sun.w * max(0.0, dot(n, l));
                    m.amb += alpha * alb * rp.albedo.w;
                    if (m.hit_t < 0.0 && after <= 0.5) {
                        m.hit_t = t;
                        m.hit_level = k;
                        m.hit_n = n;
                    }
                }
                if (after < T_MIN) {
                    m.t = 0.0;
                    return m;
                }
            }
        }
        t = max(e.x, t + 0.1 * nudge);
        axis = u32(e.y);
    }
    m.t = transmittance();
    return m;
}

// Entry of the ray into the grid box: (t_enter, t_exit, axis of the entry face); t_enter > t_exit
// when it misses.
fn grid_span(o: vec3<f32>, d: vec3<f32>) -> vec3<f32> {
    let hi = vec3<f32>(rp.levels[0].dims.xyz);
    let inv = 1.0 / d;
    let ta = select(-o * inv, vec3<f32>(-1.0e30), d == vec3<f32>(0.0));
    let tb = select((hi - o) * inv, vec3<f32>(1.0e30), d == vec3<f32>(0.0));
    let tn = min(ta, tb);
    let tf = max(ta, tb);
    // A ray parallel to a slab outside it misses.
    let outside = (d == vec3<f32>(0.0)) & ((o < vec3<f32>(0.0)) | (o > hi));
    var t0 = max(tn.x, max(tn.y, tn.z));
    var axis = 0.0;
    if (tn.y >= tn.x && tn.y >= tn.z) {
        axis = 1.0;
    } else if (tn.z >= tn.x && tn.z >= tn.y) {
        axis = 2.0;
    }
    if (t0 < 0.0) {
        // The eye is inside the grid: enter along the dominant axis of the ray.
        t0 = 0.0;
        let ad = abs(d);
        axis = select(select(2.0, 1.0, ad.y >= ad.z), 0.0, ad.x >= ad.y && ad.x >= ad.z);
    }
    var t1 = min(tf.x, min(tf.y, tf.z));
    if (any(outside)) {
        t1 = -1.0;
    }
    return vec3<f32>(t0, t1, axis);
}

@vertex
fn vs_main(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    let p = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    return vec4<f32>(p * 2.0 - vec2<f32>(1.0), 0.0, 1.0);
}

fn ray_dir(px: f32, py: f32) -> vec3<f32> {
    let x = (2.0 * px / f32(rp.size.x) - 1.0) * rp.right.w;
    let y = (1.0 - 2.0 * py / f32(rp.size.y)) * rp.up.w;
    return normalize(rp.fwd.xyz + rp.right.xyz * x + rp.up.xyz * y);
}

fn render_pixel(px: f32, py: f32) -> vec4<f32> {
    let o = rp.eye.xyz;
    let d = ray_dir(px, py);
    let span = grid_span(o, d);
    if (span.x >= span.y) {
        return vec4<f32>(0.0);
    }
    let m = march(o, d, span.x, span.y, u32(span.z), AUTO_LEVEL, true);
    var v = 1.0;
    if (rp.flags.z == 1u && m.hit_t >= 0.0 && dot(m.hit_n, rp.sun.xyz) <= 0.0) {
        // The surface faces away from the sun: it shadows itself.
        v = 0.0;
    } else if (rp.flags.z == 1u && m.hit_t >= 0.0) {
        // Shadow: a beam of the hit's level toward the sun, from one and a half voxels off the
        // lit side of the surface (so it never starts behind the wall it leaves).
        let s = f32(1u << m.hit_level);
        let ph = o + d * m.hit_t;
        let l = rp.sun.xyz;
        let start = ph + l * (1.5 * s);
        let sspan = grid_span(start, l);
        if (sspan.x < sspan.y) {
            v = march(start, l, sspan.x, sspan.y, u32(sspan.z), m.hit_level, false).t;
        }
    }
    let c = m.sun * v + m.amb;
    return vec4<f32>(c, 1.0 - m.t);
}

@fragment
fn fs_main(@builtin(position) pos: vec4<f32>) -> @location(0) vec4<f32> {
    return render_pixel(pos.x, pos.y);
}
