// Level-0 voxel payload (DESIGN step 5), over the triangle×voxel overlaps: the list fill_bricks
// recorded (payload_raster gives each its voxel), or, where that list did not fit, the pair walk
// of pairs.wgsl again (payload_pairs).
//
// payload_raster: for every overlap, the triangle's piece inside the voxel is sampled along each
// axis at 16×16 points of the voxel's cross-section and OR-ed into the voxel's coverage bits — the
// union of the pieces, so overlapping leaves never exceed 1 — and its area (from the samples),
// albedo·area and second moment area·n·nᵀ are added with fixed-point integer atomics, so the
// result does not depend on thread order. payload_finalize turns them into the stored format;
// payload_slab and payload_slab_pack bound the surface along the stored normal. Work is done in
// windows of slots so the scratch fits one storage binding. Mirror: src/cpu/payload.rs.

struct PayloadParams {
    slot_lo: u32,
    slot_hi: u32,
    voxel_lo: u32,
    voxel_count: u32,
    stride: u32,
    has_albedo: u32,
    hit_capacity: u32,
    // pairs of this window in pair_list from list_lo (0: walk every pair, as the only window)
    listed: u32,
    list_lo: u32,
    // this window's first hit in the hit list (the recorded overlaps regrouped by window)
    hit_lo: u32,
    // 0: the hits are fill_bricks' list, whose voxels payload_raster fills in (payload_pairs
    // writes them itself)
    ranked: u32,
    // sum words per voxel: the 9 moments, then area and albedo·area where albedo is carried
    sum_stride: u32,
}

@group(0) @binding(4) var<storage, read> brick_index: array<u32>;
@group(0) @binding(5) var<storage, read> masks: array<u32>;
// Per slot and mask word, the window-independent number of the word's first voxel
// (crate::build::pool::word_ranks).
@group(0) @binding(6) var<storage, read> word_ranks: array<u32>;
@group(0) @binding(7) var<storage, read_write> coverage: array<atomic<u32>>;
@group(0) @binding(8) var<storage, read_write> sums: array<atomic<i32>>;
@group(0) @binding(9) var<storage, read> tri_albedo: array<u32>;
//@paged payload_out read_write 10 0
@group(0) @binding(11) var<uniform> wp: PayloadParams;
// 3 words per hit: triangle, voxel (in the window), slot << 9 | bit; payload_pairs counts them
// in the last word of slab_bounds.
@group(0) @binding(12) var<storage, read_write> hits: array<u32>;
@group(0) @binding(13) var<storage, read> slot_brick: array<u32>;
// Per window, the pairs whose brick lies in it (see `listed`).
@group(0) @binding(14) var<storage, read> pair_list: array<u32>;
// The scratch again, as plain words, for the passes that only read it: llvmpipe runs an atomic
// load lane by lane (finalize read its 37 scratch words 2.4× slower through the atomic view). No
// entry point touches one array through both views.
@group(0) @binding(15) var<storage, read_write> coverage_words: array<u32>;
@group(0) @binding(16) var<storage, read_write> sum_words: array<i32>;
// Per voxel the slab's extent, biased so that 0 (cleared) means none: SLAB_BIAS − lo, SLAB_BIAS + hi
// (both gathered with atomicMax); the last word counts the hits payload_pairs records.
@group(0) @binding(17) var<storage, read_write> slab_bounds: array<atomic<u32>>;

const SLAB_BIAS: i32 = 0x1000000;


var<private> slot: u32;

fn pair_begin() -> bool {
    slot = brick_index[pair_brick];
    return slot != EMPTY && slot >= wp.slot_lo && slot < wp.slot_hi;
}

fn pair_end() {}

// The closed half-plane A·u + B(v) >= 0, B(v) = B0 + Bv·v, as a bound on u that is linear in v:
// u >= α + β·v (kind 1), u <= α + β·v (kind −1), or, when A = 0, the row condition
// B0 + Bv·v >= 0 (kind 0, α = B0, β = Bv).
struct Bound {
    alpha: f32,
    beta: f32,
    kind: i32,
}

fn make_bound(a: f32, b0: f32, bv: f32) -> Bound {
    if (a == 0.0) {
        return Bound(b0, bv, 0);
    }
    return Bound(-b0 / a, -bv / a, select(-1, 1, a > 0.0));
}

// Bound b applied to two rows v = vs at once: iv = (lo of both rows, hi of both rows); a row
// condition (kind 0) that fails empties its row.
fn apply_bound2(iv: vec4<f32>, b: Bound, vs: vec2<f32>) -> vec4<f32> {
    let x = vec2<f32>(b.alpha) + b.beta * vs;
    if (b.kind == 1) {
        return vec4<f32>(max(iv.xy, x), iv.zw);
    }
    if (b.kind == -1) {
        return vec4<f32>(iv.xy, min(iv.zw, x));
    }
    let out = x < vec2<f32>(0.0);
    return vec4<f32>(select(iv.xy, vec2<f32>(1.0), out), select(iv.zw, vec2<f32>(0.0), out));
}

fn edge_bound(p: vec3<f32>, q: vec3<f32>, sg: f32) -> Bound {
    let d = q.xy - p.xy;
    return make_bound(-sg * d.y, sg * (d.y * p.x - d.x * p.y), sg * d.x);
}

// The triangle's piece in the voxel seen along an axis, with the vertices permuted so that the
// axis is z (cyclic, so the normal permutes the same way): a sample (u, v) of the cross-section
// is covered iff it lies in the projected triangle (3 edge functions) and the triangle's depth
// there lies in [0, 1] (2 more) — the projection of triangle ∩ voxel box, without clipping.
// Only rows within the triangle's v-extent are visited. Writes 16×16 sample bits (two rows per
// word) to the coverage scratch; returns the count.
fn raster_piece(q0: vec3<f32>, q1: vec3<f32>, q2: vec3<f32>, n: vec3<f32>, base: u32) -> u32 {
    let sg = sign(n.z);
    let wu = -n.x / n.z;
    let wv = -n.y / n.z;
    let w0 = q0.z - wu * q0.x - wv * q0.y;
    let b0 = edge_bound(q0, q1, sg);
    let b1 = edge_bound(q1, q2, sg);
    let b2 = edge_bound(q2, q0, sg);
    let b3 = make_bound(wu, w0, wv);
    let b4 = make_bound(-wu, 1.0 - w0, -wv);
    let vmin = min(q0.y, min(q1.y, q2.y));
    let vmax = max(q0.y, max(q1.y, q2.y));
    let r0 = max(0, i32(ceil(clamp(vmin * f32(SAMPLES) - 0.5, -1.0, f32(SAMPLES + 1u)))));
    let r1 = min(i32(SAMPLES) - 1, i32(floor(clamp(vmax * f32(SAMPLES) - 0.5, -1.0, f32(SAMPLES + 1u)))));
    // Two rows (one coverage word) per step, in vec2 lanes: half the loop's steps.
    var total = 0u;
    let ns = f32(SAMPLES);
    for (var q = r0 / 2; q <= r1 / 2; q++) {
        let rows = vec2<i32>(2 * q, 2 * q + 1);
        let vs = (vec2<f32>(rows) + vec2<f32>(0.5)) / ns;
        var iv = vec4<f32>(0.0, 0.0, 1.0, 1.0);
        iv = apply_bound2(iv, b0, vs);
        iv = apply_bound2(iv, b1, vs);
        iv = apply_bound2(iv, b2, vs);
        iv = apply_bound2(iv, b3, vs);
        iv = apply_bound2(iv, b4, vs);
        let c0 = max(vec2<i32>(0), vec2<i32>(ceil(clamp(iv.xy * ns - vec2<f32>(0.5), vec2<f32>(-1.0), vec2<f32>(ns + 1.0)))));
        let c1 = min(vec2<i32>(i32(SAMPLES) - 1), vec2<i32>(floor(clamp(iv.zw * ns - vec2<f32>(0.5), vec2<f32>(-1.0), vec2<f32>(ns + 1.0)))));
        let on = (iv.xy <= iv.zw) & (c0 <= c1) & (rows >= vec2<i32>(r0)) & (rows <= vec2<i32>(r1));
        let span = ((vec2<u32>(2u) << vec2<u32>(max(c1, vec2<i32>(0)))) - vec2<u32>(1u))
            & ~((vec2<u32>(1u) << vec2<u32>(max(c0, vec2<i32>(0)))) - vec2<u32>(1u));
        let bits = select(vec2<u32>(0u), span, on);
        let word = bits.x | (bits.y << 16u);
        if (word != 0u) {
            atomicOr(&coverage[base + u32(q)], word);
            total += countOneBits(word);
        }
    }
    return total;
}

fn fix(x: f32) -> i32 {
    return i32(round(x * FIX));
}

// The walk only records overlaps: rasterizing inside its divergent loops would run with few
// active SIMD lanes; payload_raster then takes one overlap per invocation.
fn pair_hit(l: vec3<i32>) -> bool {
    let bit = u32(l.x) + BRICK * (u32(l.y) + BRICK * u32(l.z));
    let vi = voxel_of((slot << 9u) | bit);
    let h = atomicAdd(&slab_bounds[arrayLength(&slab_bounds) - 1u], 1u);
    if (h < wp.hit_capacity) {
        hits[3u * h] = pair_tri;
        hits[1u + 3u * h] = vi;
        hits[2u + 3u * h] = (slot << 9u) | bit;
    }
    return false;
}

// One recorded overlap: the triangle, its voxel in the window, and the triangle's vertices
// relative to the brick corner (the same arithmetic as the walk) and to the voxel.
struct Hit {
    t: u32,
    vi: u32,
    r: array<vec3<f32>, 3>,
    lf: vec3<f32>,
}

fn hit_at(h: u32) -> Hit {
    var hit: Hit;
    hit.t = hits[3u * h];
    hit.vi = hits[1u + 3u * h];
    let sb = hits[2u + 3u * h];
    let bd = params.brick_dims.xyz;
    let b = slot_brick[sb >> 9u];
    let origin = vec3<i32>(vec3<u32>(b % bd.x, (b / bd.x) % bd.y, b / (bd.x * bd.y)) * BRICK);
    let bit = sb & 511u;
    hit.lf = vec3<f32>(vec3<u32>(bit % BRICK, (bit / BRICK) % BRICK, bit / (BRICK * BRICK)));
    for (var k = 0u; k < 3u; k++) {
        let gv = vertices[indices[3u * hit.t + k]];
        hit.r[k] = vec3<f32>(gv.cell.xyz - origin) + gv.frac.xyz;
    }
    return hit;
}

// The voxel (in the window) of the overlap at slot << 9 | bit: its word's first voxel plus the
// rank of the bit within the word.
fn voxel_of(sb: u32) -> u32 {
    let w = (sb >> 9u) * BRICK_WORDS + ((sb & 511u) >> 5u);
    return word_ranks[w] + countOneBits(masks[w] & ((1u << (sb & 31u)) - 1u)) - wp.voxel_lo;
}

@compute @workgroup_size(WORKGROUP)
fn payload_raster(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = invocation_index(gid);
    if (i >= wp.hit_capacity) {
        return;
    }
    let h = wp.hit_lo + i;
    if (wp.ranked == 0u) {
        hits[1u + 3u * h] = voxel_of(hits[2u + 3u * h]);
    }
    let hit = hit_at(h);
    let t = hit.t;
    let vi = hit.vi;
    let r = hit.r;
    let n = cross(r[1] - r[0], r[2] - r[1]);
    let lf = hit.lf;
    let p0 = r[0] - lf;
    let p1 = r[1] - lf;
    let p2 = r[2] - lf;
    let an = abs(n);
    let tiny = 1.0e-6 * (an.x + an.y + an.z);
    let base = vi * COVERAGE_WORDS;
    // Edge-on along an axis, the projection has no area and is skipped.
    var counts = vec3<u32>(0u);
    if (an.x > tiny) {
        counts.x = raster_piece(p0.yzx, p1.yzx, p2.yzx, n.yzx, base);
    }
    if (an.y > tiny) {
        counts.y = raster_piece(p0.zxy, p1.zxy, p2.zxy, n.zxy, base + 8u);
    }
    if (an.z > tiny) {
        counts.z = raster_piece(p0, p1, p2, n, base + 16u);
    }
    // A triangle collinear in f32 (a near-degenerate one, fine in f64) covers no sample; its
    // zero normal must not reach normalize, whose NaN the sums would take as an integer.
    if (counts.x + counts.y + counts.z == 0u) {
        return;
    }
    // Piece area from the samples along the dominant axis (projected area / |cos|).
    let nn = normalize(n);
    var area = 0.0;
    if (an.x >= an.y && an.x >= an.z) {
        area = f32(counts.x) / 256.0 / abs(nn.x);
    } else if (an.y >= an.z) {
        area = f32(counts.y) / 256.0 / abs(nn.y);
    } else {
        area = f32(counts.z) / 256.0 / abs(nn.z);
    }
    if (area <= 0.0) {
        return;
    }
    let s = vi * wp.sum_stride;
    atomicAdd(&sums[s], fix(area * nn.x * nn.x));
    atomicAdd(&sums[s + 1u], fix(area * nn.y * nn.y));
    atomicAdd(&sums[s + 2u], fix(area * nn.z * nn.z));
    atomicAdd(&sums[s + 3u], fix(area * nn.x * nn.y));
    atomicAdd(&sums[s + 4u], fix(area * nn.x * nn.z));
    atomicAdd(&sums[s + 5u], fix(area * nn.y * nn.z));
    atomicAdd(&sums[s + 6u], fix(area * abs(nn.x)));
    atomicAdd(&sums[s + 7u], fix(area * abs(nn.y)));
    atomicAdd(&sums[s + 8u], fix(area * abs(nn.z)));
    if (wp.has_albedo != 0u) {
        atomicAdd(&sums[s + 9u], fix(area));
        let alb = unpack_rgb8(tri_albedo[t]);
        atomicAdd(&sums[s + 10u], fix(area * alb.x));
        atomicAdd(&sums[s + 11u], fix(area * alb.y));
        atomicAdd(&sums[s + 12u], fix(area * alb.z));
    }
    return;
}


@compute @workgroup_size(WORKGROUP)
fn payload_pairs(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = invocation_index(gid);
    if (wp.listed != 0u) {
        if (i < wp.listed) {
            visit_pair(pair_list[wp.list_lo + i]);
        }
    } else if (i < params.brick_dims.w) {
        visit_pair(i);
    }
}

fn axis_normal(m: vec3<f32>, a: u32) -> vec3<f32> {
    if (dot(m, m) > 0.0) {
        return m;
    }
    var e = vec3<f32>(0.0);
    e[a] = 1.0;
    return e;
}

// The window's scratch zeroed, one voxel per invocation: a compute pass runs on every core, where
// lavapipe's buffer fill is one thread's memset (and takes the fresh memory's page faults alone).
@compute @workgroup_size(WORKGROUP)
fn payload_clear(@builtin(global_invocation_id) gid: vec3<u32>) {
    let v = invocation_index(gid);
    if (v >= wp.voxel_count) {
        return;
    }
    for (var i = 0u; i < COVERAGE_WORDS; i++) {
        coverage_words[v * COVERAGE_WORDS + i] = 0u;
    }
    for (var i = 0u; i < wp.sum_stride; i++) {
        sum_words[v * wp.sum_stride + i] = 0;
    }
}

@compute @workgroup_size(WORKGROUP)
fn payload_finalize(@builtin(global_invocation_id) gid: vec3<u32>) {
    let v = invocation_index(gid);
    if (v >= wp.voxel_count) {
        return;
    }
    let cb = v * COVERAGE_WORDS;
    var rho = vec3<f32>(0.0);
    var mask = vec3<u32>(0u);
    for (var a = 0u; a < 3u; a++) {
        // The axis's 8 coverage words (two 16-sample rows each), read once into vec4 lanes.
        var lo = vec4<u32>(0u);
        var hi = vec4<u32>(0u);
        for (var i = 0u; i < 4u; i++) {
            lo[i] = coverage_words[cb + 8u * a + i];
            hi[i] = coverage_words[cb + 8u * a + 4u + i];
        }
        let ones = countOneBits(lo) + countOneBits(hi);
        let count = ones.x + ones.y + ones.z + ones.w;
        // Each mask cell keeps two of its 4×4 samples (level0_sample): the mask is binary, and
        // identical geometry gives identical bits at any depth. The samples' places in the words
        // are fixed (L0_SRC*, L0_DST*: texture::format::level0_gather), so all 32 move at once.
        let one = vec4<u32>(1u);
        var m4 = ((lo >> L0_SRC0) & one) << L0_DST0;
        m4 |= ((lo >> L0_SRC1) & one) << L0_DST1;
        m4 |= ((lo >> L0_SRC2) & one) << L0_DST2;
        m4 |= ((lo >> L0_SRC3) & one) << L0_DST3;
        m4 |= ((hi >> L0_SRC4) & one) << L0_DST4;
        m4 |= ((hi >> L0_SRC5) & one) << L0_DST5;
        m4 |= ((hi >> L0_SRC6) & one) << L0_DST6;
        m4 |= ((hi >> L0_SRC7) & one) << L0_DST7;
        let m = m4.x | m4.y | m4.z | m4.w;
        rho[a] = f32(count) / 256.0;
        mask[a] = m;
    }
    let s = v * wp.sum_stride;
    let xx = f32(sum_words[s]);
    let yy = f32(sum_words[s + 1u]);
    let zz = f32(sum_words[s + 2u]);
    let xy = f32(sum_words[s + 3u]);
    let xz = f32(sum_words[s + 4u]);
    let yz = f32(sum_words[s + 5u]);
    let nx = axis_normal(vec3<f32>(xx, xy, xz), 0u);
    let ny = axis_normal(vec3<f32>(xy, yy, yz), 1u);
    let nz = axis_normal(vec3<f32>(xz, yz, zz), 2u);
    // The spread: |Σ area·|n_a|·n̂| / Σ area·|n_a| per axis (1: one orientation; less where the
    // voxel's surfaces face several ways and one normal would light all of them alike).
    let proj = vec3<f32>(f32(sum_words[s + 6u]), f32(sum_words[s + 7u]), f32(sum_words[s + 8u]));
    let spread = resultant(nx, ny, nz, proj);
    let o = (wp.voxel_lo + v) * wp.stride;
    store_voxel(encode_voxel(rho, max(rho.x, max(rho.y, rho.z)), mask, nx, ny, nz, spread), o);
    if (wp.has_albedo != 0u) {
        let area = f32(sum_words[s + 9u]);
        var alb = vec3<f32>(0.8);
        if (area > 0.0) {
            alb = vec3<f32>(f32(sum_words[s + 10u]), f32(sum_words[s + 11u]), f32(sum_words[s + 12u])) / area;
        }
        payload_out_store(o + PAYLOAD_WORDS, pack_rgba8(alb));
    }
}

// Triangle p0 p1 p2 (voxel-local) clipped to the unit box: the extreme values of n·(p − ½) over
// what is left; x > y when nothing is. Mirror: `model::slab::clipped_extent` (the polygon's
// vertices are the triangle's vertices in the box, its edges' crossings of the box faces and the
// box edges' crossings of the triangle: no clipped polygon is kept).
fn clipped_extent(p0: vec3<f32>, p1: vec3<f32>, p2: vec3<f32>, n: vec3<f32>) -> vec2<f32> {
    var e = vec2<f32>(1.0e30, -1.0e30);
    for (var i = 0u; i < 3u; i++) {
        let p = select(select(p2, p1, i == 1u), p0, i == 0u);
        let q = select(select(p0, p2, i == 1u), p1, i == 0u);
        e = box_point(e, p, true, n);
        // The edge's crossings of the six face planes: t per axis for the faces at 0 and at 1.
        let dq = q - p;
        let t0 = (vec3<f32>(0.0) - p) / dq;
        let t1 = (vec3<f32>(1.0) - p) / dq;
        let ok = dq != vec3<f32>(0.0);
        e = box_point(e, p + t0.x * dq, ok.x && t0.x >= 0.0 && t0.x <= 1.0, n);
        e = box_point(e, p + t1.x * dq, ok.x && t1.x >= 0.0 && t1.x <= 1.0, n);
        e = box_point(e, p + t0.y * dq, ok.y && t0.y >= 0.0 && t0.y <= 1.0, n);
        e = box_point(e, p + t1.y * dq, ok.y && t1.y >= 0.0 && t1.y <= 1.0, n);
        e = box_point(e, p + t0.z * dq, ok.z && t0.z >= 0.0 && t0.z <= 1.0, n);
        e = box_point(e, p + t1.z * dq, ok.z && t1.z >= 0.0 && t1.z <= 1.0, n);
    }
    // The box edges' crossings of the triangle, the four edges along an axis in vec4 lanes:
    // corner k puts (k & 1, k >> 1) in the axis's two other coordinates.
    let nt = cross(p1 - p0, p2 - p0);
    let nn = dot(nt, nt);
    let cb = vec4<f32>(0.0, 1.0, 0.0, 1.0);
    let cc = vec4<f32>(0.0, 0.0, 1.0, 1.0);
    let z4 = vec4<f32>(0.0);
    for (var a = 0u; a < 3u; a++) {
        // The corners' coordinates with the axis's own at 0, then the crossing there.
        var xx = z4;
        var xy = cb;
        var xz = cc;
        var na = nt.x;
        if (a == 1u) {
            xx = cc;
            xy = z4;
            xz = cb;
            na = nt.y;
        } else if (a == 2u) {
            xx = cb;
            xy = cc;
            xz = z4;
            na = nt.z;
        }
        let t = (nt.x * (vec4<f32>(p0.x) - xx) + nt.y * (vec4<f32>(p0.y) - xy)
            + nt.z * (vec4<f32>(p0.z) - xz)) / na;
        if (a == 0u) {
            xx = t;
        } else if (a == 1u) {
            xy = t;
        } else {
            xz = t;
        }
        let on = edge_side(p0, p1, xx, xy, xz, nt) >= vec4<f32>(-SLAB_EPS * nn)
            & edge_side(p1, p2, xx, xy, xz, nt) >= vec4<f32>(-SLAB_EPS * nn)
            & edge_side(p2, p0, xx, xy, xz, nt) >= vec4<f32>(-SLAB_EPS * nn);
        let ok = on & (t >= vec4<f32>(-SLAB_EPS)) & (t <= vec4<f32>(1.0 + SLAB_EPS))
            & vec4<bool>(na * na > 1.0e-12 * nn);
        let d = n.x * (xx - vec4<f32>(0.5)) + n.y * (xy - vec4<f32>(0.5)) + n.z * (xz - vec4<f32>(0.5));
        let lo = select(vec4<f32>(1.0e30), d, ok);
        let hi = select(vec4<f32>(-1.0e30), d, ok);
        e = vec2<f32>(min(e.x, min(min(lo.x, lo.y), min(lo.z, lo.w))), max(e.y, max(max(hi.x, hi.y), max(hi.z, hi.w))));
    }
    return e;
}

// `x` (when `take` and inside the box, within SLAB_EPS) widens the extent e of n·(x − ½).
fn box_point(e: vec2<f32>, x: vec3<f32>, take: bool, n: vec3<f32>) -> vec2<f32> {
    let d = dot(n, x - vec3<f32>(0.5));
    let inside = all(x >= vec3<f32>(-SLAB_EPS)) && all(x <= vec3<f32>(1.0 + SLAB_EPS));
    return select(e, vec2<f32>(min(e.x, d), max(e.y, d)), take && inside);
}

// Which side of the triangle's edge p → q four points (components in lanes) lie on, as
// (q − p) × (x − p) · nt = (x − p) · (nt × (q − p)): at least 0 on the triangle's side.
fn edge_side(p: vec3<f32>, q: vec3<f32>, xx: vec4<f32>, xy: vec4<f32>, xz: vec4<f32>, nt: vec3<f32>) -> vec4<f32> {
    let m = cross(nt, q - p);
    return (xx - vec4<f32>(p.x)) * m.x + (xy - vec4<f32>(p.y)) * m.y + (xz - vec4<f32>(p.z)) * m.z;
}

// Per overlap, after payload_finalize: the piece's extent along the voxel's slab normal (the
// stored visible normal of its densest axis), gathered with integer min/max (order-free).
@compute @workgroup_size(WORKGROUP)
fn payload_slab(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = invocation_index(gid);
    if (i >= wp.hit_capacity) {
        return;
    }
    let h = wp.hit_lo + i;
    let hit = hit_at(h);
    let vi = hit.vi;
    let o = (wp.voxel_lo + vi) * wp.stride;
    let ax = slab_axis(decode_rho(payload_out_load(o)));
    let n = oct_decode(normal_bits(payload_out_load(o + 4u), payload_out_load(o + 5u), ax));
    let e = clipped_extent(hit.r[0] - hit.lf, hit.r[1] - hit.lf, hit.r[2] - hit.lf, n);
    if (e.x > e.y) {
        return;
    }
    atomicMax(&slab_bounds[2u * vi], u32(SLAB_BIAS - i32(floor(e.x * FIX))));
    atomicMax(&slab_bounds[2u * vi + 1u], u32(SLAB_BIAS + i32(ceil(e.y * FIX))));
}

// Per voxel: the gathered extent into the free half of word 5 (the whole voxel when no piece
// survived clipping).
@compute @workgroup_size(WORKGROUP)
fn payload_slab_pack(@builtin(global_invocation_id) gid: vec3<u32>) {
    let v = invocation_index(gid);
    if (v >= wp.voxel_count) {
        return;
    }
    let lo = atomicLoad(&slab_bounds[2u * v]);
    let hi = atomicLoad(&slab_bounds[2u * v + 1u]);
    var e = vec2<f32>(1.0, -1.0);
    if (lo != 0u) {
        e = vec2<f32>(f32(SLAB_BIAS - i32(lo)), f32(i32(hi) - SLAB_BIAS)) / FIX;
    }
    let o = (wp.voxel_lo + v) * wp.stride + 5u;
    payload_out_store(o, (payload_out_load(o) & 0xffffu) | (slab_bits(e) << 16u));
}
