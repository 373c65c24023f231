// The cone march (DESIGN steps 8 and 11): a fragment pass on a fullscreen triangle. Per pixel a
// cone from the eye, width t·(pixel angle) at distance t, through a scene of instances of 3D
// textures. A top-level grid over the instances' world boxes (eye-relative world space) finds
// the instances a ray enters and where; each is entered through its transform and marched in its
// own grid space (voxels of its level 0), where the cone width is the same formula in grid units.
// Instances that overlap along the ray are marched interleaved, step by step in order of world
// distance, so they composite in depth order.
//
// Within an instance: a digitized line (3D DDA) through the pyramid, each step at the level whose
// voxel matches the cone width (+ LOD bias) or a forced level; empty bricks skipped whole (the
// largest empty brick above, and empty voxels one or two levels up); each step crosses one voxel
// face and composites the voxel entered with its density along that axis (where the line turns,
// the exit axis too once the beam meets or has met a voxel's surface slab; see run_step), by the
// correlated model of src/cpu/composite.rs (or the exponential ablation), the beam's cells read
// where the beam is along the dominant axis (`gather`); prefiltered Lambert shading from the
// voxel's visible normals; shadows by a second march toward the sun from where the pixel's
// opacity passes ½. CPU mirror: src/cpu/cone_march.rs.

struct LevelInfo {
    // xyz: voxel dims; w: first entry of this level in index_all
    dims: vec4<u32>,
    // xyz: brick dims; w: first slot of this level in the per-slot arrays
    bricks: vec4<u32>,
}

struct TextureInfo {
    // x: level count; y: payload words per voxel; z: first payload word of this texture
    info: vec4<u32>,
    // xyz: the texture's albedo where the payload has none
    albedo: vec4<f32>,
    levels: array<LevelInfo, MAX_LEVELS>,
}

struct Instance {
    // Rows of the world → grid rotation (Rᵀ); w of rot0: world units per grid unit (scale · h)
    rot0: vec4<f32>,
    rot1: vec4<f32>,
    rot2: vec4<f32>,
    // xyz: the eye in the instance's grid space; w: the texture (bitcast u32)
    eye: vec4<f32>,
    // xyz: albedo tint
    tint: vec4<f32>,
}

struct RenderParams {
    // w: pixel angle (cone width per unit distance)
    eye: vec4<f32>,
    // w: tan(fov/2)·aspect
    right: vec4<f32>,
    // w: tan(fov/2)
    up: vec4<f32>,
    // w: LOD bias
    fwd: vec4<f32>,
    // xyz: unit vector toward the sun; w: E/π
    sun: vec4<f32>,
    // w: ambient A
    albedo: vec4<f32>,
    // x, y: image size; z: instance count; w: forced level or AUTO_LEVEL
    size: vec4<u32>,
    // x: 1 = exponential transmittance; y: 1 = isotropic density; z: shadows
    flags: vec4<u32>,
    // the top-level grid, eye-relative world space: lower corner, cell size, dims
    top_lo: vec4<f32>,
    top_cell: vec4<f32>,
    top_dims: vec4<u32>,
    textures: array<TextureInfo, MAX_TEXTURES>,
}

@group(0) @binding(0) var<uniform> rp: RenderParams;
@group(0) @binding(1) var<storage, read> index_all: array<u32>;
@group(0) @binding(2) var<storage, read> masks_all: array<u32>;
@group(0) @binding(3) var<storage, read> kept_all: array<u32>;
// Per slot and mask word: the texture-local voxel number of the word's first set bit.
@group(0) @binding(4) var<storage, read> ranks_all: array<u32>;
//@paged payload_all read 5 0
@group(0) @binding(6) var<storage, read> instances: array<Instance>;
// The top grid's cells: cell c lists cells[cells[c]] .. cells[cells[c + 1]] (instance numbers).
@group(0) @binding(7) var<storage, read> cells: array<u32>;

// ---- transmittance state (src/model/composite.rs): per axis, the beam's 32 samples across that
// axis's cross-section (4×4 cells, two samples each, as the masks hold them), closed by union;
// restarted when the instance or the level changes ----
var<private> t_base: f32;
var<private> closed: vec3<u32>;
var<private> cur_key: u32;

fn transmittance() -> f32 {
    if (rp.flags.x == 1u) {
        return t_base;
    }
    let open = vec3<f32>(vec3<u32>(32u) - countOneBits(closed)) / 32.0;
    return t_base * open.x * open.y * open.z;
}

// The coverage a beam meets in a voxel whose coverage x is measured over a path of one voxel,
// when its own path there is `depth` voxels long: 1 − (1 − x)^depth (optical depth grows with
// the path). The rays that visit a voxel cover up to √3 of its face on a diagonal; each meeting
// all of x would over-cover by that factor, while over the path lengths they meet x once in
// sum (the volume integral of the optical depth). Full coverage stays full: a wall blocks every
// beam that enters it. Mirror: thinned.
fn thinned(x: f32, depth: f32) -> f32 {
    if (x >= 1.0 || depth == 1.0) {
        return x;
    }
    return 1.0 - pow(max(1.0 - x, 1.0e-30), depth);
}

// Composites one voxel along `axis`: the beam's samples it covers (`bits`), or, in the
// exponential and isotropic ablations, its density `rho` over a path of `depth` voxels.
fn composite(rho: f32, bits: u32, axis: u32, key: u32, depth: f32) {
    if (rp.flags.x == 1u || rp.flags.y == 1u) {
        t_base *= 1.0 - thinned(rho, depth);
        return;
    }
    // The samples are cross-sections of one grid at one level: a new level or another instance
    // starts afresh with what got through.
    if (key != cur_key) {
        t_base = transmittance();
        closed = vec3<u32>(0u);
        cur_key = key;
    }
    closed[axis] |= bits;
}

// ---- the pyramid of texture `tx` ----
fn slot_of(tx: u32, k: u32, v: vec3<i32>) -> u32 {
    let li = rp.textures[tx].levels[k];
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

fn payload_base(tx: u32, gslot: u32, bit: u32) -> u32 {
    let w = gslot * BRICK_WORDS + (bit >> 5u);
    let r = ranks_all[w] + countOneBits(kept_all[w] & ((1u << (bit & 31u)) - 1u));
    return rp.textures[tx].info.z + r * rp.textures[tx].info.y;
}

// Where voxel v of level k of the running texture keeps its payload, or EMPTY where it keeps
// none (an empty brick, an empty or a culled voxel).
fn stored_at(k: u32, v: vec3<i32>) -> u32 {
    let gs = slot_of(r_tx, k, v);
    if (gs == EMPTY) {
        return EMPTY;
    }
    let b = bit_of(v);
    if (!has_bit(kept_all[gs * BRICK_WORDS + (b >> 5u)], b)) {
        return EMPTY;
    }
    return payload_base(r_tx, gs, b);
}

fn voxel_of(p: vec3<f32>, s: f32, dims: vec3<i32>) -> vec3<i32> {
    return clamp(vec3<i32>(floor(p / s)), vec3<i32>(0), dims - vec3<i32>(1));
}

// The visible normal facing +a of the voxel whose payload starts at o5.
fn normal_at(o5: u32, a: u32) -> vec3<f32> {
    return oct_decode(normal_bits(payload_all_load(o5 + 4u), payload_all_load(o5 + 5u), a));
}

// Axis a's normal spread (the mean resultant length of the normals behind its visible normal),
// u8 steps of 1/255.
fn spread_q(o5: u32, a: u32) -> u32 {
    return (payload_all_load(o5 + 6u) >> (8u * a)) & 255u;
}

// Axis a's mean normal: the visible normal scaled by its spread.
fn mean_normal_at(o5: u32, a: u32) -> vec3<f32> {
    return dequantize_unit(spread_q(o5, a)) * normal_at(o5, a);
}

// The axis the ray travels along most (the first on a tie). Mirror: dominant_axis.
fn dominant_axis(d: vec3<f32>) -> u32 {
    let ad = abs(d);
    return select(select(2u, 1u, ad.y >= ad.z), 0u, ad.x >= ad.y && ad.x >= ad.z);
}

// What `gather` read: the beam's samples covered, and the normal of what it read, weighted by
// coverage.
var<private> g_bits: u32;
var<private> g_n: vec3<f32>;
// How many samples `gather` read covered (g_n's weight).
var<private> g_w: f32;

fn div_floor4(x: vec4<i32>) -> vec4<i32> {
    return select((x - vec4<i32>(3)) / 4, x / 4, x >= vec4<i32>(0));
}

// One row of the beam (cells 4·cv .. 4·cv + 3) read from source mask `m` at cells `c`, in the
// lanes `mine`; adds both samples of each to g_bits and returns how many are covered.
fn gather_row(m: u32, c: vec4<u32>, mine: vec4<bool>, cv: u32) -> u32 {
    let one = vec4<u32>(1u);
    let b0 = select(vec4<u32>(0u), (vec4<u32>(m) >> c) & one, mine);
    let b1 = select(vec4<u32>(0u), (vec4<u32>(m) >> (c + vec4<u32>(16u))) & one, mine);
    let lo = b0.x | (b0.y << 1u) | (b0.z << 2u) | (b0.w << 3u);
    let hi = b1.x | (b1.y << 1u) | (b1.z << 2u) | (b1.w << 3u);
    g_bits |= (lo << (4u * cv)) | (hi << (16u + 4u * cv));
    return countOneBits(lo) + countOneBits(hi);
}

// The beam's 4×4 cells across axis `a`, `bw` voxels wide along (a + 1, a + 2) (the cone, at most
// a voxel, or its footprint on a thicker layer's plane), centred on `pm` (voxel-local) in voxel
// `v` of level k of the running texture: cell (cu, cv) reads the mask cell under
// ⌊4·pm_u + bw_u·(cu − 1.5)⌋, ⌊4·pm_v + bw_v·(cv − 1.5)⌋ — in the voxel or in the
// neighbour across a side — of the voxel along `a` that holds the plane through `pm` with depth
// slope `slope` (a-units per lateral unit: a sheet the beam crosses continues into the voxels
// above and below; 0 for a thick voxel), skipping voxels of one sheet when `thick_only`.
// Returns the normal of what it read, weighted by coverage. Mirror: Ctx::gather.
fn gather(v: vec3<i32>, k: u32, a: u32, pm: vec3<f32>, bw: vec2<f32>, slope: vec2<f32>, thick_only: bool) -> vec3<f32> {
    let u = (a + 1u) % 3u;
    let wa = (a + 2u) % 3u;
    // Unit vectors of the three axes (selects, not dynamic component indexing).
    let ea = vec3<bool>(a == 0u, a == 1u, a == 2u);
    let eu = vec3<bool>(u == 0u, u == 1u, u == 2u);
    let ew = vec3<bool>(wa == 0u, wa == 1u, wa == 2u);
    let pa = dot(pm, select(vec3<f32>(0.0), vec3<f32>(1.0), ea));
    let pu = dot(pm, select(vec3<f32>(0.0), vec3<f32>(1.0), eu));
    let pw = dot(pm, select(vec3<f32>(0.0), vec3<f32>(1.0), ew));
    let lane_u = vec4<f32>(-1.5, -0.5, 0.5, 1.5) * bw.x;
    let lane_w = vec4<f32>(-1.5, -0.5, 0.5, 1.5) * bw.y;
    let gu = vec4<i32>(floor(vec4<f32>(4.0 * pu) + lane_u));
    let gw = vec4<i32>(floor(vec4<f32>(4.0 * pw) + lane_w));
    // Per column / row: the neighbour it falls in (−1, 0, 1) and the cell there.
    let nu = div_floor4(gu);
    let nw = div_floor4(gw);
    let cu = vec4<u32>(gu - 4 * nu);
    let cw = vec4<u32>(gw - 4 * nw);
    // Along a: the plane's depth under each column (add the row's share), and the range of
    // neighbours (−1, 0, 1) it reaches over the beam.
    let da = vec4<f32>(pa) + slope.x * 0.25 * lane_u;
    let dw = slope.y * 0.25 * lane_w;
    let d_lo = min(min(da.x + dw.x, da.x + dw.w), min(da.w + dw.x, da.w + dw.w));
    let d_hi = max(max(da.x + dw.x, da.x + dw.w), max(da.w + dw.x, da.w + dw.w));
    let a_lo = clamp(i32(floor(d_lo)), -1, 1);
    let a_hi = clamp(i32(floor(d_hi)), -1, 1);
    g_bits = 0u;
    g_n = vec3<f32>(0.0);
    g_w = 0.0;
    let dims = vec3<i32>(rp.textures[r_tx].levels[k].dims.xyz);
    // The (at most) twelve voxels under the beam, one loop body (lavapipe pays for every copy).
    for (var src = 0u; src < 12u; src++) {
        let iu = i32(src & 1u);
        let iv = i32((src >> 1u) & 1u);
        let sa = a_lo + i32(src >> 2u);
        if ((iu == 1 && nu.w == nu.x) || (iv == 1 && nw.w == nw.x) || sa > a_hi) {
            continue;
        }
        let su = select(nu.x, nu.w, iu == 1);
        let sv = select(nw.x, nw.w, iv == 1);
        let v2 = v + select(vec3<i32>(0), vec3<i32>(su), eu) + select(vec3<i32>(0), vec3<i32>(sv), ew)
            + select(vec3<i32>(0), vec3<i32>(sa), ea);
        if (any(v2 < vec3<i32>(0)) || any(v2 >= dims)) {
            continue;
        }
        let o2 = stored_at(k, v2);
        if (o2 == EMPTY || (thick_only && !is_thick(o2))) {
            continue;
        }
        let m2 = payload_all_load(o2 + 1u + a);
        var cover = 0u;
        for (var row = 0u; row < 4u; row++) {
            let na = clamp(vec4<i32>(floor(da + vec4<f32>(dw[row]))), vec4<i32>(-1), vec4<i32>(1));
            let mine = (nu == vec4<i32>(su)) & (na == vec4<i32>(sa));
            if (nw[row] == sv) {
                cover += gather_row(m2, cu + vec4<u32>(4u * cw[row]), mine, row);
            }
        }
        if (cover > 0u) {
            g_n += f32(cover) * mean_normal_at(o2, a);
            g_w += f32(cover);
        }
    }
    return g_n;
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

// Span of the ray in the box [0, hi]: (t_enter, t_exit, axis of the entry face); t_enter >
// t_exit when it misses; t_enter = 0 (axis: the ray's dominant one) when it starts inside.
fn box_span(o: vec3<f32>, d: vec3<f32>, hi: vec3<f32>) -> vec3<f32> {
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
        t0 = 0.0;
        axis = f32(dominant_axis(d));
    }
    var t1 = min(tf.x, min(tf.y, tf.z));
    if (any(outside)) {
        t1 = -1.0;
    }
    return vec3<f32>(t0, t1, axis);
}

struct March {
    sun: vec3<f32>,
    amb: vec3<f32>,
    t: f32,
    // world distance where the opacity passed ½, the level there and its voxel's world size
    hit_t: f32,
    hit_level: u32,
    hit_size: f32,
    // the visible normal there (world)
    hit_n: vec3<f32>,
    // the transmittance toward the sun of what the shadow beam skips near the hit
    hit_skip: f32,
}

var<private> m: March;
var<private> steps: u32;
// The beam has met a voxel's surface slab (this march; see run_step).
var<private> engaged: bool;
// The layer along the dominant axis whose thicker content was composited last: (key, index).
var<private> layer_done: vec2<u32>;

// ---- the instances being marched along the current ray ----
var<private> n_active: u32;
var<private> a_inst: array<u32, ACTIVE>;
// the ray being marched (eye-relative world); each instance's grid-space ray is made from it
var<private> ray_o: vec3<f32>;
var<private> ray_d: vec3<f32>;
// grid-space distance and exit, entry axis, fixed level (or AUTO_LEVEL)
var<private> a_t: array<f32, ACTIVE>;
var<private> a_end: array<f32, ACTIVE>;
var<private> a_axis: array<u32, ACTIVE>;
var<private> a_level: array<u32, ACTIVE>;

fn level_for(t: f32, levels: u32) -> u32 {
    if (rp.size.w != AUTO_LEVEL) {
        return min(rp.size.w, levels - 1u);
    }
    let w = max(t * rp.eye.w, 1.0e-6);
    let k = floor(log2(w) + rp.fwd.w);
    return u32(clamp(k, 0.0, f32(levels - 1u)));
}

// The run in progress: active slot r_j marched through its box until it would composite a voxel
// at or past world distance r_limit (empty space it crosses regardless, so instances interleave
// only where both have something to composite). Its state lives here, outside the slots, while
// it runs.
var<private> r_j: u32;
var<private> r_o: vec3<f32>;
var<private> r_d: vec3<f32>;
var<private> r_t: f32;
var<private> r_end: f32;
var<private> r_limit: f32;
var<private> r_axis: u32;
var<private> r_fixed: u32;
var<private> r_tx: u32;
var<private> r_levels: u32;
var<private> r_stride: u32;
var<private> r_sh: f32;
var<private> r_key0: u32;
var<private> r_ins: Instance;
var<private> r_first: bool;

// Steps of a run per turn of the march loop.
const GO: u32 = 0u;
const WAIT: u32 = 1u;
const OPAQUE: u32 = 2u;

// An eye-relative world point / direction in instance `ins`'s grid space (directions stay unit:
// the scale goes into t).
fn grid_point(ins: Instance, p: vec3<f32>) -> vec3<f32> {
    return grid_dir(ins, p) / ins.rot0.w + ins.eye.xyz;
}

fn grid_dir(ins: Instance, d: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(dot(ins.rot0.xyz, d), dot(ins.rot1.xyz, d), dot(ins.rot2.xyz, d));
}

fn start_run(j: u32, limit: f32) {
    let ins = instances[a_inst[j]];
    r_ins = ins;
    r_j = j;
    r_key0 = a_inst[j] * 16u;
    r_tx = bitcast<u32>(ins.eye.w);
    r_levels = rp.textures[r_tx].info.x;
    r_stride = rp.textures[r_tx].info.y;
    r_sh = ins.rot0.w;
    r_o = grid_point(ins, ray_o);
    r_d = grid_dir(ins, ray_d);
    r_end = a_end[j];
    r_fixed = a_level[j];
    r_t = a_t[j];
    r_axis = a_axis[j];
    r_limit = limit;
    r_first = true;
}

// A surface normal `n` (either side: stored normals face +a) turned toward a viewer looking
// along `d`: the side of the sheet the ray comes from. Mirror: facing.
fn facing(n: vec3<f32>, d: vec3<f32>) -> vec3<f32> {
    return select(n, -n, dot(n, d) > 0.0);
}

// The mean of max(0, n·l) over normals of mean direction `n` and resultant length `spread`, all
// turned toward the viewer at `v`: the share `spread` as one normal, the rest as spread evenly
// over the viewer's hemisphere ((1 + l·v) / 4 for that). Mirror: diffuse.
fn diffuse(n: vec3<f32>, spread: f32, v: vec3<f32>, l: vec3<f32>) -> f32 {
    let p = clamp(2.0 * spread - 1.0, 0.0, 1.0);
    return p * max(0.0, dot(n, l)) + (1.0 - p) * 0.25 * (1.0 + dot(l, v));
}

// How much more of a thicker voxel's layer the ray along `d` meets than the projection along
// `dom` shows: the projections' densities ρ weighted by how far the ray travels along each axis
// in the layer, |(d ∘ ρ)| / (|d_dom| ρ_dom) ≥ 1. Isotropic content (ρ alike) gives the path
// through the layer, 1 / |d_dom|; sheets the ray runs along (ρ ≈ 0 across the axis it also
// travels) add nothing for it: vertical leaves seen from slightly above are not thickened.
// Where the normals behind `dom`'s visible normal agree (mean normal `nm` of resultant length R
// near 1), the content is one sheet's orientation, which the ray meets |n̂·d| / |n̂_dom| as
// densely as `dom` does, over the layer's path 1 / |d_dom|: the share 3R − 2 takes that ratio
// (a flat leaf seen obliquely is not thickened), the rest the isotropic one. Mirror: layer_path.
fn layer_path(d: vec3<f32>, rho: vec3<f32>, nm: vec3<f32>, dom: u32) -> f32 {
    let rd = abs(d[dom]) * rho[dom];
    if (rd <= 0.0) {
        return 1.0;
    }
    let r = length(nm);
    var nh = vec3<f32>(0.0);
    if (r > 0.0) {
        nh = nm / r;
    }
    let p = clamp(3.0 * r - 2.0, 0.0, 1.0);
    let iso = 0.5 * length(abs(d) * rho) / rho[dom];
    let num = p * abs(dot(nh, d)) + (1.0 - p) * iso;
    let den = abs(d[dom]) * (p * abs(nh[dom]) + (1.0 - p) * 0.5);
    return clamp(num / den, 1.0, 8.0);
}

// How far a thicker voxel's content along `dom` (its mask `m` there) repeats in a layer beside it:
// the larger over the two neighbours along `dom` of (o − e) / (min − e), o their masks' common
// samples, e what independent masks of the same counts share, min what nested ones do; 0 where
// neither neighbour holds content to compare. `layer_path` counts the content the oblique path
// meets in the layer as new; where a surface or culm continues from the layer into the next, that
// content is the same object, already met (the bamboo +3.6 / +4.1 / +2.8 % at levels 2–4 with
// it counted; a fog's independent specks repeat nothing and keep their thickening). Mirror:
// Ctx::layer_repeat.
fn layer_repeat(v: vec3<i32>, k: u32, dom: u32, m: u32) -> f32 {
    let dims = vec3<i32>(rp.textures[r_tx].levels[k].dims.xyz);
    let a1 = f32(countOneBits(m));
    var rep = 0.0;
    for (var side = 0u; side < 2u; side++) {
        var v2 = v;
        v2[dom] += select(-1, 1, side == 1u);
        if (any(v2 < vec3<i32>(0)) || any(v2 >= dims)) {
            continue;
        }
        let o2 = stored_at(k, v2);
        if (o2 == EMPTY) {
            continue;
        }
        let mn = payload_all_load(o2 + 1u + dom);
        let a2 = f32(countOneBits(mn));
        let e = a1 * a2 / 32.0;
        let lo = min(a1, a2);
        if (lo - e > 0.5) {
            rep = max(rep, clamp((f32(countOneBits(m & mn)) - e) / (lo - e), 0.0, 1.0));
        }
    }
    return rep;
}

// A hash of one coordinate with full avalanche: neighbours along any diagonal differ. Mirror:
// mix32.
fn mix32(x: u32) -> u32 {
    return hash_u32(x * 0x9e3779b1u);
}

// A thicker voxel's samples as met over a path of `l` layers (l ≥ 1, `layer_path`: how much more
// of the layer it stands for the ray meets): its content is a volume, met with optical depth growing
// with the path, so its coverage x (of its own samples) grows to 1 − (1 − x)^l — the beam's
// samples it leaves open close with probability (that − x) / (1 − x), at thresholds spread over
// the 32 samples (a golden-ratio sequence offset by a hash of the voxel, so neighbours differ).
// Mirror: thickened.
fn thickened(bits: u32, x: f32, l: f32, v: vec3<i32>, k: u32) -> u32 {
    if (l <= 1.0001 || x <= 0.0 || x >= 1.0) {
        return bits;
    }
    let p = (1.0 - pow(1.0 - x, l) - x) / (1.0 - x);
    let h = vec3<u32>(v);
    let key = f32(mix32(h.x ^ mix32(h.y ^ mix32(h.z ^ mix32(k)))) >> 8u) / 16777216.0;
    var out = bits;
    for (var i = 0u; i < 32u; i++) {
        if (fract(key + f32(i) * 0.618034) < p) {
            out |= 1u << i;
        }
    }
    return out;
}

// Where the running ray crosses the plane n·(p − centre) = `mid` (voxel-local units) of the
// voxel at `lo`, side `s`; nd = n·d, not 0. Mirror: plane_crossing.
fn plane_crossing(lo: vec3<f32>, s: f32, n: vec3<f32>, nd: f32, mid: f32) -> f32 {
    let p0 = (r_o - lo) / s - vec3<f32>(0.5);
    return (mid - dot(n, p0)) / (nd / s);
}

// Whether the running ray at t is inside the voxel at `lo`, side `s`, or at most CROSS_MARGIN
// voxels outside: a sheet is composited where its plane is crossed, once, not in every voxel a
// grazing ray passes whose slab holds it (see model::march::CROSS_MARGIN). Mirror: near_voxel.
fn near_voxel(lo: vec3<f32>, s: f32, t: f32) -> bool {
    let q = (r_o + r_d * t - lo) / s;
    return all(q >= vec3<f32>(-CROSS_MARGIN)) && all(q <= vec3<f32>(1.0 + CROSS_MARGIN));
}

// Whether a voxel with slab [slo, shi] and spread `spread` (u8) along its slab axis holds one
// sheet: a thin slab (SHEET_SLAB) and normals that agree (SHEET_SPREAD). Mirror:
// model::march::is_sheet.
fn one_sheet(slo: f32, shi: f32, spread: u32) -> bool {
    return shi - slo <= SHEET_SLAB && spread >= SHEET_SPREAD;
}

// Whether the stored voxel whose payload starts at o holds more than one sheet.
fn is_thick(o: u32) -> bool {
    let w5 = payload_all_load(o + 5u);
    let sb = slab_axis(decode_rho(payload_all_load(o)));
    return !one_sheet(slab_dequantize(w5 >> 16u), slab_dequantize(w5 >> 24u), spread_q(o, sb));
}

// A thicker voxel beside the empty voxel v (level k, side s) whose layer the beam meets here.
// Where the ray crosses v's layer's mid plane inside v, the beam (one cone wide) reaches across
// v's sides into the neighbours it overlaps; the ray never steps into them in this layer, so
// without this their cells under the beam are never read and a dense stand of thin culms seen
// from the side comes out thin. The thicker neighbour then composites its layer from here (read
// under the beam as always, but not thickened: the ray's path does not cross it). Returns its
// payload offset (its coordinates in `nb_v`), or EMPTY. Mirror: Ctx::beam_neighbour.
var<private> nb_v: vec3<i32>;
fn beam_neighbour(v: vec3<i32>, k: u32, s: f32) -> u32 {
    let dn = dominant_axis(r_d);
    let tm = ((f32(v[dn]) + 0.5) * s - r_o[dn]) / r_d[dn];
    let pm = (r_o + r_d * tm) / s - vec3<f32>(v);
    if (any(pm < vec3<f32>(0.0)) || any(pm > vec3<f32>(1.0))) {
        return EMPTY;
    }
    var wb = 1.0;
    if (r_fixed == AUTO_LEVEL) {
        wb = tm * rp.eye.w / s;
    }
    let h = 0.5 * min(wb, 1.0);
    let side = select(select(vec3<i32>(0), vec3<i32>(1), pm + vec3<f32>(h) > vec3<f32>(1.0)), vec3<i32>(-1), pm - vec3<f32>(h) < vec3<f32>(0.0));
    let ed = vec3<bool>(dn == 0u, dn == 1u, dn == 2u);
    let su = select(side, vec3<i32>(0), ed);
    let dims = vec3<i32>(rp.textures[r_tx].levels[k].dims.xyz);
    // The neighbour across the lateral side the beam reaches farthest past (one candidate: a
    // loop here would cost every step, found or not, on lavapipe).
    let over = max(vec3<f32>(h) - pm, pm + vec3<f32>(h) - vec3<f32>(1.0));
    let eu = vec3<bool>(dn == 2u, dn == 0u, dn == 1u);
    let eq = !(ed | eu);
    let ou = dot(select(vec3<f32>(0.0), over, eu), vec3<f32>(1.0));
    let oq = dot(select(vec3<f32>(0.0), over, eq), vec3<f32>(1.0));
    let off = select(su, vec3<i32>(0), select(eq, eu, oq > ou));
    let vn = v + off;
    if (all(off == vec3<i32>(0)) || any(vn < vec3<i32>(0)) || any(vn >= dims)) {
        return EMPTY;
    }
    let on = stored_at(k, vn);
    if (on != EMPTY && is_thick(on)) {
        nb_v = vn;
        return on;
    }
    return EMPTY;
}

// One step of the run: GO, WAIT (stopped before a voxel past the limit) or OPAQUE.
fn run_step(shade: bool) -> u32 {
    steps++;
    let ins = r_ins;
    var k = r_fixed;
    if (k == AUTO_LEVEL) {
        k = level_for(r_t, r_levels);
    }
    let s = f32(1u << k);
    let dims = vec3<i32>(rp.textures[r_tx].levels[k].dims.xyz);
    // Probe just past t. The nudge grows with t: far from the eye a fixed 1e-4 voxel is below
    // f32's step at t, and the march would stall on one face.
    let nudge = max(1.0e-4 * s, r_t * 4.0e-6);
    let p = r_o + r_d * (r_t + nudge);
    let v0 = voxel_of(p, s, dims);
    let gslot = slot_of(r_tx, k, v0);
    var nb = EMPTY;
    var lo = vec3<f32>(v0) * s;
    var hi = lo + vec3<f32>(s);
    if (gslot == EMPTY) {
        // An empty brick: skip it whole — or the largest empty brick above it (each level up
        // doubles its side).
        var bs = s * f32(BRICK);
        var b = vec3<f32>(v0 / i32(BRICK)) * bs;
        for (var k2 = k + 1u; k2 < r_levels; k2++) {
            let s2 = f32(1u << k2);
            let v2 = voxel_of(p, s2, vec3<i32>(rp.textures[r_tx].levels[k2].dims.xyz));
            if (slot_of(r_tx, k2, v2) != EMPTY) {
                break;
            }
            bs = s2 * f32(BRICK);
            b = vec3<f32>(v2 / i32(BRICK)) * bs;
        }
        lo = b;
        hi = b + vec3<f32>(bs);
    } else if (!has_bit(masks_all[gslot * BRICK_WORDS + (bit_of(v0) >> 5u)], bit_of(v0))) {
        // An empty voxel in an occupied brick: skip the empty voxel one or two levels up (2 or
        // 4 voxels a side) where that one is empty too — the walk spends most of its steps
        // here otherwise — unless the beam meets a neighbour's layer here (`beam_neighbour`).
        if ((rp.flags.x | rp.flags.y) == 0u) {
            nb = beam_neighbour(v0, k, s);
        }
        for (var up = 1u; up <= 2u && nb == EMPTY; up++) {
            let kj = k + up;
            if (kj >= r_levels) {
                break;
            }
            let sj = f32(1u << kj);
            let vj = voxel_of(p, sj, vec3<i32>(rp.textures[r_tx].levels[kj].dims.xyz));
            let gj = slot_of(r_tx, kj, vj);
            if (gj != EMPTY && has_bit(masks_all[gj * BRICK_WORDS + (bit_of(vj) >> 5u)], bit_of(vj))) {
                break;
            }
            lo = vec3<f32>(vj) * sj;
            hi = lo + vec3<f32>(sj);
        }
    }
    let bit = bit_of(v0);
    let kept = (gslot != EMPTY && has_bit(kept_all[gslot * BRICK_WORDS + (bit >> 5u)], bit)) || nb != EMPTY;
    // Empty space is crossed past the limit; a voxel to composite there waits for its turn
    // (what another instance has in front must go first) — except on the run's first step: the
    // run is the nearest, so a tie (two instances at one distance, as shadow rays starting inside
    // two boxes are) must not stall it.
    if (kept && !r_first && r_t * r_sh >= r_limit) {
        return WAIT;
    }
    r_first = false;
    let e = box_exit(r_o, r_d, lo, hi);
    let t_step = r_t;
    r_t = max(e.x, r_t + 0.1 * nudge);
    r_axis = u32(e.y);
    if (!kept) {
        return GO;
    }
    var o5_at = nb;
    if (nb == EMPTY) {
        o5_at = payload_base(r_tx, gslot, bit);
    }
    let o5 = o5_at;
    let v = select(v0, nb_v, nb != EMPTY);
    // Only what this step uses is decoded (format.wgsl has the layout).
    let w0 = payload_all_load(o5);
    let rhos = decode_rho(w0);
    // Which axis's samples to composite. The masks are projections along the axes; the one
    // along the ray's dominant axis is the nearest to its own — except in a voxel holding one
    // sheet of surface (slab at most SHEET_SLAB thick): a beam that meets its slab crosses the
    // sheet, and meets it where it crosses it, which the projection along the sheet's own
    // normal axis tells (a wall the ray runs along stays opaque); a beam beside the slab meets
    // nothing there (a grazing ray does not grow a silhouette).
    let sb = slab_axis(rhos);
    let w5 = payload_all_load(o5 + 5u);
    let n_s = normal_at(o5, sb);
    let lo_v = vec3<f32>(v) * s;
    let ca = (r_o + r_d * t_step - lo_v) / s - vec3<f32>(0.5);
    let cb = (r_o + r_d * r_t - lo_v) / s - vec3<f32>(0.5);
    let da = dot(n_s, ca);
    let db = dot(n_s, cb);
    var w = 1.0;
    if (r_fixed == AUTO_LEVEL) {
        w = t_step * rp.eye.w / s;
    }
    let nd = dot(n_s, r_d);
    let rb = BEAM_HALF * w * sqrt(max(0.0, 1.0 - nd * nd));
    let slo = slab_dequantize(w5 >> 16u);
    let shi = slab_dequantize(w5 >> 24u);
    let band = max(da, db) + rb >= slo - 1.0e-3 && min(da, db) - rb <= shi + 1.0e-3;
    let sheet = one_sheet(slo, shi, spread_q(o5, sb));
    let dom = dominant_axis(r_d);
    var a = dom;
    // Where the ray crosses the mid plane of the voxel's layer along `dom`, and that of the
    // voxel's slab (where it does not run along the slab).
    let t_mid = ((f32(v[dom]) + 0.5) * s - r_o[dom]) / r_d[dom];
    let slab_crossed = abs(nd) > 1.0e-6;
    let crossed = sheet && slab_crossed;
    var t_cross = t_mid;
    if (slab_crossed) {
        t_cross = plane_crossing(lo_v, s, n_s, nd, 0.5 * (slo + shi));
    }
    // A beam beside a voxel's one sheet meets nothing of it, nor does one in its slab that
    // crosses the sheet's plane in another voxel (`near_voxel`) — unless it has met a surface
    // slab before (it is among surfaces: inside a closed one, past a wall's edge) and leaves by a
    // face the sheet closes (ρ = 1 along that axis): then it ran into the wall from its far side,
    // and meets what the wall covers of it along that axis.
    // A slab the beam is in engages it even where the plane is crossed elsewhere, as the flood
    // of build/cull.rs assumes.
    var beside_wall = false;
    let was_engaged = engaged;
    engaged = engaged || band;
    if (sheet) {
        if (!(band && crossed && near_voxel(lo_v, s, t_cross))) {
            if (!(was_engaged && rhos[r_axis] >= 1.0)) {
                return GO;
            }
            beside_wall = true;
            a = r_axis;
        } else {
            a = dominant_axis(n_s);
        }
    }
    // A thicker voxel's projection along `dom` holds its whole layer (one voxel deep along
    // `dom`), and an oblique ray passes through two or three voxels of a layer, each for part of
    // its depth: the first of them composites the layer, once, read where the ray reaches the
    // layer's content (below; the point may lie in a neighbour's column) from the thicker voxels
    // under the beam there; the others meet nothing more of it. Sheets are met where the ray
    // crosses them, so the layer's read skips them.
    let key = r_key0 + k;
    let here = vec2<u32>(key, u32(v[dom]));
    if (!sheet && (rp.flags.x | rp.flags.y) == 0u) {
        if (all(layer_done == here)) {
            return GO;
        }
        layer_done = here;
    }
    let before = transmittance();
    var gathered = vec3<f32>(0.0);
    var gathered_w = 0.0;
    // What to composite: the beam's samples covered (ρ in the ablations). One call of
    // `composite` below: lavapipe pays for every inlined copy of its loops on every step.
    var c_rho = rhos[a];
    var c_bits = 0u;
    if (beside_wall && (rp.flags.x | rp.flags.y) != 0u) {
        c_bits = 0xffffffffu;
    } else if (rp.flags.y == 1u) {
        c_rho = dequantize_unit(w0 >> 24u);
    } else if (rp.flags.x == 0u) {
        // The beam's samples read where the beam is — where the ray crosses the sheet's mid
        // plane (within this voxel) or the layer's — one cone wide, from the voxels there —
        // not the voxel's own cells, which would widen the beam to the voxel (even where they
        // are all covered: a thin culm's silhouette came out whole).
        var tc = t_mid;
        if (sheet) {
            tc = clamp(t_cross, min(t_step, r_t), max(t_step, r_t));
        } else if (slab_crossed && abs(n_s[dom]) > LAYER_SLAB_FACING) {
            // A thicker layer read where the ray reaches its content's depth, the slab's mid
            // plane, within the layer (model::march::LAYER_SLAB_FACING says why).
            let ta = (f32(v[dom]) * s - r_o[dom]) / r_d[dom];
            let tb = ta + s / r_d[dom];
            tc = clamp(t_cross, min(ta, tb), max(ta, tb));
        }
        if (beside_wall) {
            // Into the wall from its far side: the beam's samples it covers along the axis it
            // closes, read where the ray is in the voxel.
            tc = 0.5 * (t_step + r_t);
        }
        let pm = (r_o + r_d * tc - lo_v) / s;
        // A sheet's plane across the beam (its depth along a per lateral unit).
        var slope = vec2<f32>(0.0);
        if (sheet && !beside_wall) {
            let ua = (a + 1u) % 3u;
            let wa = (a + 2u) % 3u;
            let nsa = n_s[a];
            if (abs(nsa) > 1.0e-3) {
                slope = clamp(-vec2<f32>(n_s[ua], n_s[wa]) / nsa, vec2<f32>(-2.0), vec2<f32>(2.0));
            }
        }
        // A thicker layer is read over the beam's footprint on the layer's plane: the cone's
        // cross-section stretched by 1 / |d_dom| along the ray's lateral travel. One object in
        // the layer then covers as much of the read as of the cone; `layer_path`, whose path
        // 1 / |d_dom| assumes this footprint, adds the others a longer path meets. Mirror:
        // footprint.
        var bw = vec2<f32>(min(w, 1.0));
        if (!sheet && !beside_wall) {
            let du = r_d[(a + 1u) % 3u];
            let dv = r_d[(a + 2u) % 3u];
            let lat = du * du + dv * dv;
            if (lat > 1.0e-8) {
                let st = 1.0 / abs(r_d[a]) - 1.0;
                bw = min(bw * (vec2<f32>(1.0) + st * vec2<f32>(du * du, dv * dv) / lat), vec2<f32>(MAX_STRETCH));
            }
        }
        gathered = gather(v, k, a, pm, bw, slope, !sheet);
        gathered_w = g_w;
        c_bits = g_bits;
        // A neighbour read from beside it (`beam_neighbour`) is not thickened.
        if (!sheet && nb == EMPTY) {
            let m_own = payload_all_load(o5 + 1u + a);
            let own = f32(countOneBits(m_own)) / 32.0;
            let path = layer_path(r_d, rhos, mean_normal_at(o5, dom), dom);
            let l = 1.0 + (path - 1.0) * (1.0 - layer_repeat(v, k, dom, m_own));
            c_bits = thickened(c_bits, own, l, v, k);
        }
    }
    // The ablations' path length through the voxel, in its own voxels (see `thinned`; at most
    // the voxel's diagonal); a sheet is met once.
    var depth = min((r_t - t_step) / s, 1.7320508);
    if (sheet) {
        depth = 1.0;
    }
    composite(c_rho, c_bits, a, key, depth);
    let after = transmittance();
    if (shade) {
        let alpha = before - after;
        // Shade by what the viewer sees: the gathered normal where the beam read its neighbours,
        // or a sheet's own along its axis — turned toward the viewer (`facing`);
        // in a thicker voxel the visible normals of the three axes, each turned toward the
        // viewer and weighted by its projected share |d_a|·ρ_a. Then to world (R = (Rᵀ)ᵀ).
        var n = gathered;
        var wn = gathered_w;
        if (sheet && wn == 0.0) {
            n = mean_normal_at(o5, a);
            wn = 1.0;
        }
        if (wn > 0.0) {
            n = facing(n, r_d);
        } else {
            let n0 = mean_normal_at(o5, 0u);
            let n1 = mean_normal_at(o5, 1u);
            let n2 = mean_normal_at(o5, 2u);
            n = abs(r_d.x) * rhos.x * select(n0, -n0, r_d.x > 0.0)
                + abs(r_d.y) * rhos.y * select(n1, -n1, r_d.y > 0.0)
                + abs(r_d.z) * rhos.z * select(n2, -n2, r_d.z > 0.0);
            wn = dot(abs(r_d), rhos);
        }
        // How far the normals behind n agree (1: one orientation).
        var spread = 1.0;
        if (dot(n, n) > 0.0 && wn > 0.0) {
            spread = min(length(n) / wn, 1.0);
            n = normalize(n);
        } else {
            n = normal_at(o5, a);
            if (r_d[a] > 0.0) {
                n = -n;
            }
            spread = dequantize_unit(spread_q(o5, a));
        }
        n = ins.rot0.xyz * n.x + ins.rot1.xyz * n.y + ins.rot2.xyz * n.z;
        var alb = rp.textures[r_tx].albedo.xyz;
        if (r_stride > PAYLOAD_WORDS) {
            alb = unpack_rgb8(payload_all_load(o5 + PAYLOAD_WORDS));
        }
        alb *= ins.tint.xyz;
        m.sun += alpha * alb * rp.sun.w * diffuse(n, spread, -ray_d, rp.sun.xyz);
        m.amb += alpha * alb * rp.albedo.w;
        if (m.hit_t < 0.0 && after <= 0.5) {
            m.hit_t = t_step * r_sh;
            m.hit_level = k;
            m.hit_size = s * r_sh;
            m.hit_n = n;
            // The shadow beam starts 1.5 voxels toward the sun (`render_pixel`) and skips what
            // lies there. A thicker voxel's share of that stretch holds more than the hit's own
            // surface: of the 2^k level-0 voxels it spans along the way the surface fills about
            // one, so the stretch transmits the voxel's isotropic coverage over 1.5·(1 − 2^−k)
            // voxels. A sheet holds the surface alone, and at level 0 the voxel is the surface's.
            // Mirror: the march's hit_skip.
            m.hit_skip = 1.0;
            if (!sheet) {
                let iso = dequantize_unit(w0 >> 24u);
                m.hit_skip = pow(max(1.0 - iso, 1.0e-6), 1.5 * (1.0 - exp2(-f32(k))));
            }
        }
    }
    if (after < T_MIN) {
        return OPAQUE;
    }
    return GO;
}

// World distance of active instance j.
fn world_t(j: u32) -> f32 {
    return a_t[j] * instances[a_inst[j]].rot0.w;
}

fn remove_active(j: u32) {
    n_active -= 1u;
    a_inst[j] = a_inst[n_active];
    a_t[j] = a_t[n_active];
    a_end[j] = a_end[n_active];
    a_axis[j] = a_axis[n_active];
    a_level[j] = a_level[n_active];
}

fn add_active(id: u32, enter: f32, exit: f32, axis: u32, level: u32) {
    let j = n_active;
    n_active++;
    a_inst[j] = id;
    a_t[j] = enter;
    a_end[j] = exit;
    a_axis[j] = axis;
    a_level[j] = level;
}

// Marches the ray o + t·d (eye-relative world, d unit) from t = 0 through every instance it
// enters; `beam` > 0 fixes the cone width (world units) instead of growing it with t. Shading is
// accumulated unless `shade` is false. Leaves the result in m.
//
// One loop, one event per turn: take the next instance listed in the current top-grid cell (it
// joins the active ones if the ray enters it in this cell), or run the nearest active instance
// until it passes the next nearest or the cell's end, or move to the next cell. Written as one
// loop with one call of `run` because lavapipe runs every loop body at least once per group of
// pixels, even pixels that left it: each extra copy of the march costs every pixel.
fn march(o: vec3<f32>, d: vec3<f32>, beam: f32, shade: bool) {
    m.sun = vec3<f32>(0.0);
    m.amb = vec3<f32>(0.0);
    m.t = 1.0;
    m.hit_t = -1.0;
    m.hit_level = 0u;
    m.hit_size = 0.0;
    m.hit_n = vec3<f32>(0.0);
    m.hit_skip = 1.0;
    t_base = 1.0;
    let dims = vec3<i32>(rp.top_dims.xyz);
    let cell = rp.top_cell.xyz;
    let ol = o - rp.top_lo.xyz;
    let span = box_span(ol, d, vec3<f32>(dims) * cell);
    if (span.x >= span.y) {
        return;
    }
    closed = vec3<u32>(0u);
    engaged = false;
    layer_done = vec2<u32>(0xffffffffu);
    cur_key = 0xffffffffu;
    steps = 0u;
    n_active = 0u;
    ray_o = o;
    ray_d = d;
    // A 3D DDA over the top grid's cells, [b0, b1) of the ray in each.
    var c = clamp(vec3<i32>(floor((ol + d * span.x) / cell)), vec3<i32>(0), dims - vec3<i32>(1));
    let stepv = select(vec3<i32>(-1), vec3<i32>(1), d > vec3<f32>(0.0));
    let first = vec3<f32>(c + select(vec3<i32>(0), vec3<i32>(1), d > vec3<f32>(0.0))) * cell;
    var next = select((first - ol) / d, vec3<f32>(1.0e30), d == vec3<f32>(0.0));
    let delta = select(cell / abs(d), vec3<f32>(1.0e30), d == vec3<f32>(0.0));
    var b0 = span.x;
    var b1 = min(min(next.x, min(next.y, next.z)), span.y);
    var ci = u32(c.x) + rp.top_dims.x * (u32(c.y) + rp.top_dims.y * u32(c.z));
    var q = cells[ci];
    var q_end = cells[ci + 1u];
    var first_cell = true;
    // Past the last cell: what is still active runs to its end.
    var last = false;
    // An instance waiting for a free slot: (id, entry, exit, axis, level).
    var pending = false;
    var p_id = 0u;
    var p_t = 0.0;
    var p_enter = 0.0;
    var p_exit = 0.0;
    var p_axis = 0u;
    var p_level = 0u;
    var running = false;
    for (var turn = 0u; turn < 4u * MAX_STEPS; turn++) {
        if (steps >= MAX_STEPS) {
            break;
        }
        if (!running) {
            // The cell's listed instances, all in one turn: those the ray enters in this cell join
            // the active ones (or wait, when the slots are full).
            for (; q < q_end && !pending; q++) {
                let id = cells[q];
                let ins = instances[id];
                let tx = bitcast<u32>(ins.eye.w);
                let sh = ins.rot0.w;
                let og = grid_point(ins, o);
                let dg = grid_dir(ins, d);
                let g = box_span(og, dg, vec3<f32>(rp.textures[tx].levels[0].dims.xyz));
                let enter = g.x * sh;
                // Each instance is entered in exactly one cell: the one whose [b0, b1) holds its
                // entry (the cells' lists are padded, so that cell lists it).
                if (g.x >= g.y || enter >= b1 || (!first_cell && enter < b0)) {
                    continue;
                }
                var level = AUTO_LEVEL;
                if (beam > 0.0) {
                    let kb = round(log2(beam / sh));
                    level = u32(clamp(kb, 0.0, f32(rp.textures[tx].info.x - 1u)));
                }
                if (n_active < ACTIVE) {
                    add_active(id, g.x, g.y, u32(g.z), level);
                } else {
                    pending = true;
                    p_id = id;
                    p_t = g.x;
                    p_enter = enter;
                    p_exit = g.y;
                    p_axis = u32(g.z);
                    p_level = level;
                }
            }
            // The nearest active instance and the next nearest distance.
            var jn = 0u;
            var tn = 1.0e30;
            var second = 1.0e30;
            for (var i = 0u; i < n_active; i++) {
                let ti = world_t(i);
                if (ti < tn) {
                    second = tn;
                    jn = i;
                    tn = ti;
                } else {
                    second = min(second, ti);
                }
            }
            var j = ACTIVE;
            var limit = 0.0;
            if (pending) {
                if (n_active < ACTIVE) {
                    add_active(p_id, p_t, p_exit, p_axis, p_level);
                    pending = false;
                    continue;
                }
                // Too many at once: what lies before the entry goes first (as it would anyway);
                // when none does, the oldest is finished.
                if (tn < p_enter) {
                    j = jn;
                    limit = min(second, p_enter);
                } else {
                    j = 0u;
                    limit = 1.0e30;
                }
            } else {
                var until = b1;
                if (last) {
                    until = 1.0e30;
                }
                if (n_active > 0u && tn < until) {
                    j = jn;
                    limit = min(second, until);
                } else if (last) {
                    break;
                } else if (b1 >= span.y) {
                    last = true;
                    continue;
                } else {
                    // On to the next cell that lists something (or the last one).
                    loop {
                        b0 = b1;
                        first_cell = false;
                        if (next.x <= next.y && next.x <= next.z) {
                            c.x += stepv.x;
                            next.x += delta.x;
                        } else if (next.y <= next.z) {
                            c.y += stepv.y;
                            next.y += delta.y;
                        } else {
                            c.z += stepv.z;
                            next.z += delta.z;
                        }
                        if (any(c < vec3<i32>(0)) || any(c >= dims)) {
                            last = true;
                            break;
                        }
                        b1 = min(min(next.x, min(next.y, next.z)), span.y);
                        ci = u32(c.x) + rp.top_dims.x * (u32(c.y) + rp.top_dims.y * u32(c.z));
                        q = cells[ci];
                        q_end = cells[ci + 1u];
                        if (q < q_end || b1 >= span.y) {
                            break;
                        }
                    }
                    continue;
                }
            }
            start_run(j, limit);
            running = true;
        }
        // A few steps of the run in progress: every turn steps some run, so the pixels of a
        // group move on together whatever each is doing; a short burst keeps the turn's own cost
        // off most steps.
        var st = GO;
        for (var b = 0u; b < BURST; b++) {
            st = run_step(shade);
            if (st != GO || r_t >= r_end || steps >= MAX_STEPS) {
                break;
            }
        }
        if (st == OPAQUE) {
            m.t = 0.0;
            return;
        }
        if (st == WAIT || r_t >= r_end) {
            a_t[r_j] = r_t;
            a_axis[r_j] = r_axis;
            running = false;
            if (r_t >= r_end) {
                remove_active(r_j);
            }
        }
    }
    m.t = transmittance();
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
    let d = ray_dir(px, py);
    var o = vec3<f32>(0.0);
    var dir = d;
    var beam = 0.0;
    var sun = vec3<f32>(0.0);
    var amb = vec3<f32>(0.0);
    var t = 1.0;
    var v = 1.0;
    var skip = 1.0;
    // Pass 0 the view ray, pass 1 the shadow ray: one call site of `march` (see `advance`).
    for (var ray = 0u; ray <= rp.flags.z; ray++) {
        march(o, dir, beam, ray == 0u);
        if (ray == 1u) {
            v = m.t * skip;
            break;
        }
        sun = m.sun;
        amb = m.amb;
        skip = m.hit_skip;
        t = m.t;
        if (rp.flags.z != 1u || m.hit_t < 0.0) {
            break;
        }
        if (dot(m.hit_n, rp.sun.xyz) <= 0.0) {
            // The surface faces away from the sun: it shadows itself.
            v = 0.0;
            break;
        }
        // Shadow: a beam as wide as the hit's voxel toward the sun, from one and a half voxels
        // off the lit side of the surface (so it never starts behind the wall it leaves), times
        // what the skipped stretch transmits (`hit_skip`).
        o = d * m.hit_t + rp.sun.xyz * (1.5 * m.hit_size);
        dir = rp.sun.xyz;
        beam = m.hit_size;
    }
    let c = sun * v + amb;
    return vec4<f32>(c, 1.0 - t);
}

@fragment
fn fs_main(@builtin(position) pos: vec4<f32>) -> @location(0) vec4<f32> {
    return render_pixel(pos.x, pos.y);
}
