// Level k+1 from level k, 2×2×2 (DESIGN step 6). Mirror: src/cpu/reduce.rs.
//
// occupancy: OR of the children. Along axis a the parent's cross-section is four quadrants, each
// covered by two children stacked along a; stacked children combine as a union, not an average,
// so a wall one voxel thick stays opaque head-on at every level: the parent's samples are
// samples of the children's union (OR of their masks), two per parent cell out of the eight its
// 2×2 child cells hold, picked by the parent's lateral position only — so aligned plates keep
// one plate's samples, shifted ones their union, and a fog's samples stay independent. Density:
// the union's coverage. Normals and albedo: coverage-weighted merge.

struct ReduceParams {
    // xyz: child-level brick dims; w: child slots
    child_bricks: vec4<u32>,
    // xyz: parent-level brick dims; w: parent slots
    parent_bricks: vec4<u32>,
    // xyz: child-level voxel dims; w: payload stride (words)
    child_dims: vec4<u32>,
    // x: has albedo; y: the parent level's voxels (reduce_payload's invocations)
    flags: vec4<u32>,
}

@group(0) @binding(0) var<uniform> rp: ReduceParams;
@group(0) @binding(1) var<storage, read> child_index: array<u32>;
@group(0) @binding(2) var<storage, read> child_masks: array<u32>;
@group(0) @binding(3) var<storage, read> child_slot_brick: array<u32>;
// Per child slot and mask word, the number of the word's first voxel (word_ranks in
// src/build/pool.rs).
@group(0) @binding(4) var<storage, read> child_ranks: array<u32>;
//@paged child_payload read 5 0
@group(0) @binding(6) var<storage, read_write> parent_flags: array<atomic<u32>>;
@group(0) @binding(7) var<storage, read> parent_index: array<u32>;
@group(0) @binding(8) var<storage, read_write> parent_masks: array<atomic<u32>>;
@group(0) @binding(9) var<storage, read> parent_slot_brick: array<u32>;
// Per parent slot and mask word, the number of the word's first voxel (word_ranks).
@group(0) @binding(10) var<storage, read> parent_ranks: array<u32>;
//@paged payload_out read_write 11 1
// parent_masks again as plain words, for reduce_payload, which only reads them: llvmpipe runs an
// atomic load lane by lane. No entry point touches both views.
@group(0) @binding(12) var<storage, read_write> parent_mask_words: array<u32>;
// Per parent voxel (in list order) its slot << 9 | bit: reduce_cells writes it, reduce_payload
// reads it (a binary search over the slots per voxel took a third of reduce_payload).
@group(0) @binding(13) var<storage, read_write> parent_cells: array<u32>;

fn brick_coords(b: u32, bd: vec3<u32>) -> vec3<u32> {
    return vec3<u32>(b % bd.x, (b / bd.x) % bd.y, b / (bd.x * bd.y));
}

fn brick_linear(c: vec3<u32>, bd: vec3<u32>) -> u32 {
    return c.x + bd.x * (c.y + bd.y * c.z);
}

@compute @workgroup_size(WORKGROUP)
fn reduce_mark(@builtin(global_invocation_id) gid: vec3<u32>) {
    let s = invocation_index(gid);
    if (s >= rp.child_bricks.w) {
        return;
    }
    let cb = brick_coords(child_slot_brick[s], rp.child_bricks.xyz);
    atomicOr(&parent_flags[brick_linear(cb / 2u, rp.parent_bricks.xyz)], 1u);
}

@compute @workgroup_size(WORKGROUP)
fn reduce_occupancy(@builtin(global_invocation_id) gid: vec3<u32>) {
    let s = invocation_index(gid);
    if (s >= rp.child_bricks.w) {
        return;
    }
    let cb = brick_coords(child_slot_brick[s], rp.child_bricks.xyz);
    let ps = parent_index[brick_linear(cb / 2u, rp.parent_bricks.xyz)];
    let off = (cb % 2u) * (BRICK / 2u);
    var bits: array<u32, 16>;
    for (var w = 0u; w < BRICK_WORDS; w++) {
        var m = child_masks[s * BRICK_WORDS + w];
        while (m != 0u) {
            let bit = w * 32u + firstTrailingBit(m);
            m &= m - 1u;
            let c = vec3<u32>(bit % BRICK, (bit / BRICK) % BRICK, bit / (BRICK * BRICK));
            let p = off + c / 2u;
            let pbit = p.x + BRICK * (p.y + BRICK * p.z);
            bits[pbit >> 5u] |= 1u << (pbit & 31u);
        }
    }
    for (var w = 0u; w < BRICK_WORDS; w++) {
        if (bits[w] != 0u) {
            atomicOr(&parent_masks[ps * BRICK_WORDS + w], bits[w]);
        }
    }
}

// A parent's key for picking child samples along axis a: its lateral coordinates only, so
// identical geometry at any depth picks the same samples. Mirror: src/cpu/reduce.rs
// lateral_key, hash_u32, pick_hash.
fn lateral_key(u: u32, v: u32, a: u32) -> u32 {
    return hash_u32(u * 0x9e3779b1u ^ hash_u32(v * 0x85ebca77u + a));
}

// The pick of parent cell c (see parent_pick).
fn pick_hash(key: u32, c: u32) -> u32 {
    return hash_u32(key + c * 0x27d4eb2fu) >> 7u;
}

// Density and mask of the parent along one axis.
struct AxisUnion {
    rho: f32,
    mask: u32,
}

// The coverage of two stacked children's union: r0 + r1 less their overlap, which the samples
// tell — the share of the sparser mask's samples the other covers, times its ρ (identical masks
// overlap wholly, disjoint ones not at all, independent ones by r0·r1 on average; a child whose
// samples all missed overlaps independently). Below 1 unless every sample of the union is
// covered, as the march and culling take ρ = 1 for a closed voxel. Mirror: union_cover.
fn union_cover(r0: f32, m0: u32, r1: f32, m1: u32) -> f32 {
    let n0 = countOneBits(m0);
    let n1 = countOneBits(m1);
    var overlap = r0 * r1;
    if (n0 > 0u && n1 > 0u) {
        let share = f32(countOneBits(m0 & m1)) / f32(min(n0, n1));
        overlap = select(r1, r0, n0 <= n1) * share;
    }
    var cover = clamp(r0 + r1 - overlap, max(r0, r1), min(1.0, r0 + r1));
    if ((m0 | m1) != 0xffffffffu) {
        cover = min(cover, 254.0 / 255.0);
    }
    return cover;
}

// The union of two children stacked along the axis, into quadrant (qu, qv) = (q & 1, q >> 1) of
// the parent's mask: each parent cell keeps two samples of its 2×2 child cells (parent_pick)
// from the union of the children's masks.
fn quadrant(r0: f32, m0: u32, r1: f32, m1: u32, q: u32, key: u32) -> AxisUnion {
    let u = m0 | m1;
    let qu = q & 1u;
    let qv = q >> 1u;
    var out = 0u;
    for (var c4 = 0u; c4 < 4u; c4++) {
        let pu = c4 & 1u;
        let pv = c4 >> 1u;
        let c = (2u * qu + pu) + 4u * (2u * qv + pv);
        let h = pick_hash(key, c);
        for (var j = 0u; j < 2u; j++) {
            let p = parent_pick(h, j);
            let bit = (2u * pu + p.x) + 4u * (2u * pv + p.y) + 16u * p.z;
            out |= ((u >> bit) & 1u) << (c + 16u * j);
        }
    }
    return AxisUnion(union_cover(r0, m0, r1, m1), out);
}

fn axis_union(r0: vec4<f32>, m0: vec4<u32>, r1: vec4<f32>, m1: vec4<u32>, key: u32) -> AxisUnion {
    let a = quadrant(r0.x, m0.x, r1.x, m1.x, 0u, key);
    let b = quadrant(r0.y, m0.y, r1.y, m1.y, 1u, key);
    let c = quadrant(r0.z, m0.z, r1.z, m1.z, 2u, key);
    let d = quadrant(r0.w, m0.w, r1.w, m1.w, 3u, key);
    return AxisUnion((a.rho + b.rho + c.rho + d.rho) / 4.0, a.mask | b.mask | c.mask | d.mask);
}

// Payload offset of child j (= dx + 2dy + 4dz) of parent voxel pv, or EMPTY when it has none;
// cs: the child brick, the same for all eight (a parent voxel's children start at even
// coordinates and a brick's side is even).
fn child_payload_offset(pv: vec3<u32>, j: u32, cs: u32) -> u32 {
    let c = pv * 2u + vec3<u32>(j & 1u, (j >> 1u) & 1u, j >> 2u);
    if (any(c >= rp.child_dims.xyz)) {
        return EMPTY;
    }
    let lc = c % BRICK;
    let cbit = lc.x + BRICK * (lc.y + BRICK * lc.z);
    let w = cs * BRICK_WORDS + (cbit >> 5u);
    let m = child_masks[w];
    if ((m & (1u << (cbit & 31u))) == 0u) {
        return EMPTY;
    }
    return (child_ranks[w] + countOneBits(m & ((1u << (cbit & 31u)) - 1u))) * rp.child_dims.w;
}

fn or_nonzero(n: vec3<f32>, a: u32) -> vec3<f32> {
    if (dot(n, n) > 0.0) {
        return n;
    }
    var e = vec3<f32>(0.0);
    e[a] = 1.0;
    return e;
}

// The parent's visible normal: the children's mean normals summed, or, where those cancel, their
// unit normals.
fn mean_normal(n: vec3<f32>, unit: vec3<f32>, a: u32) -> vec3<f32> {
    if (dot(n, n) > 1.0e-12) {
        return n;
    }
    return or_nonzero(unit, a);
}

// A child's slab as its parent sees it: the extreme values of n_p·(q − ½) over the child box ∩
// the child slab (vertices: the box corners inside the slab, the box edges' crossings of its two
// planes), q in parent-local coordinates, the child at `off` ∈ {0, 1}³ halves. Mirror:
// src/cpu/slab.rs child_extent.
fn child_extent(nc: vec3<f32>, slab: vec2<f32>, off: vec3<f32>, np: vec3<f32>) -> vec2<f32> {
    // The eight corners i = x + 2y + 4z in two vec4s (z = 0, z = 1): nc·(p − ½) and
    // np·((p + off)·½ − ½); the twelve edges are four lanes each along x, y and z.
    let px = vec4<f32>(0.0, 1.0, 0.0, 1.0);
    let py = vec4<f32>(0.0, 0.0, 1.0, 1.0);
    let dxy = nc.x * (px - vec4<f32>(0.5)) + nc.y * (py - vec4<f32>(0.5));
    let d0 = dxy - vec4<f32>(0.5 * nc.z);
    let d1 = dxy + vec4<f32>(0.5 * nc.z);
    let vxy = np.x * ((px + vec4<f32>(off.x)) * 0.5 - vec4<f32>(0.5))
        + np.y * ((py + vec4<f32>(off.y)) * 0.5 - vec4<f32>(0.5));
    let v0 = vxy + vec4<f32>(np.z * (off.z * 0.5 - 0.5));
    let v1 = vxy + vec4<f32>(np.z * ((1.0 + off.z) * 0.5 - 0.5));
    var lo = vec4<f32>(1.0e30);
    var hi = vec4<f32>(-1.0e30);
    let in0 = (d0 >= vec4<f32>(slab.x)) & (d0 <= vec4<f32>(slab.y));
    let in1 = (d1 >= vec4<f32>(slab.x)) & (d1 <= vec4<f32>(slab.y));
    lo = min(lo, min(select(vec4<f32>(1.0e30), v0, in0), select(vec4<f32>(1.0e30), v1, in1)));
    hi = max(hi, max(select(vec4<f32>(-1.0e30), v0, in0), select(vec4<f32>(-1.0e30), v1, in1)));
    // Edge ends per axis: along x corners (0,1) (2,3) (4,5) (6,7); along y (0,2) (1,3) (4,6)
    // (5,7); along z (0..3, 4..7).
    for (var a = 0u; a < 3u; a++) {
        var da = d0;
        var db = d1;
        var va = v0;
        var vb = v1;
        if (a == 0u) {
            da = vec4<f32>(d0.xz, d1.xz);
            db = vec4<f32>(d0.yw, d1.yw);
            va = vec4<f32>(v0.xz, v1.xz);
            vb = vec4<f32>(v0.yw, v1.yw);
        } else if (a == 1u) {
            da = vec4<f32>(d0.xy, d1.xy);
            db = vec4<f32>(d0.zw, d1.zw);
            va = vec4<f32>(v0.xy, v1.xy);
            vb = vec4<f32>(v0.zw, v1.zw);
        }
        for (var k = 0u; k < 2u; k++) {
            let plane = vec4<f32>(slab[k]);
            let ok = (da != db) & ((da - plane) * (db - plane) <= vec4<f32>(0.0));
            let v = va + (plane - da) / (db - da) * (vb - va);
            lo = min(lo, select(vec4<f32>(1.0e30), v, ok));
            hi = max(hi, select(vec4<f32>(-1.0e30), v, ok));
        }
    }
    return vec2<f32>(min(min(lo.x, lo.y), min(lo.z, lo.w)), max(max(hi.x, hi.y), max(hi.z, hi.w)));
}

// One invocation per parent slot and mask word: the word's voxels' (slot, bit), at their places
// in the parent's voxel list.
@compute @workgroup_size(WORKGROUP)
fn reduce_cells(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = invocation_index(gid);
    let s = i / BRICK_WORDS;
    if (s >= rp.parent_bricks.w) {
        return;
    }
    var r = parent_ranks[i];
    var m = parent_mask_words[i];
    let w = i % BRICK_WORDS;
    while (m != 0u) {
        parent_cells[r] = (s << 9u) | (w * 32u + firstTrailingBit(m));
        m &= m - 1u;
        r++;
    }
}

// One invocation per parent voxel (a dispatch over every slot's 512 bits left most of them
// idle, and llvmpipe runs a loop's body for a group of lanes even where none of them enters it). Children j = dx + 2dy + 4dz; along axis a a child
// lies in layer d_a of quadrant q = d_u + 2·d_v, (u, v) = (a+1, a+2). Quadrant values live in
// vec4 lanes rather than private arrays (which llvmpipe spills to memory).
@compute @workgroup_size(WORKGROUP)
fn reduce_payload(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = invocation_index(gid);
    if (i >= rp.flags.y) {
        return;
    }
    let sb = parent_cells[i];
    let ps = sb >> 9u;
    let pbit = sb & 511u;
    let pb = brick_coords(parent_slot_brick[ps], rp.parent_bricks.xyz);
    let pv = pb * BRICK + vec3<u32>(pbit % BRICK, (pbit / BRICK) % BRICK, pbit / (BRICK * BRICK));
    let stride = rp.child_dims.w;

    var rx0 = vec4<f32>(0.0);
    var rx1 = vec4<f32>(0.0);
    var ry0 = vec4<f32>(0.0);
    var ry1 = vec4<f32>(0.0);
    var rz0 = vec4<f32>(0.0);
    var rz1 = vec4<f32>(0.0);
    var mx0 = vec4<u32>(0u);
    var mx1 = vec4<u32>(0u);
    var my0 = vec4<u32>(0u);
    var my1 = vec4<u32>(0u);
    var mz0 = vec4<u32>(0u);
    var mz1 = vec4<u32>(0u);
    var nx = vec3<f32>(0.0);
    var ny = vec3<f32>(0.0);
    var nz = vec3<f32>(0.0);
    // The children's unit normals weighted by coverage (the direction where their mean
    // resultants cancel) and the coverage itself (the spread's denominator).
    var ux0 = vec3<f32>(0.0);
    var uy0 = vec3<f32>(0.0);
    var uz0 = vec3<f32>(0.0);
    var rsum = vec3<f32>(0.0);
    var alb = vec3<f32>(0.0);
    var wsum = 0.0;
    var iso = 0.0;
    // The children's payload offsets, for the slab's second pass over them.
    var co_lo = vec4<u32>(EMPTY);
    var co_hi = vec4<u32>(EMPTY);
    // Occupied, so its first child lies in the grid and in an allocated brick.
    let cs = child_index[brick_linear(pv * 2u / BRICK, rp.child_bricks.xyz)];
    for (var j = 0u; j < 8u; j++) {
        let d = vec3<u32>(j & 1u, (j >> 1u) & 1u, j >> 2u);
        let o = child_payload_offset(pv, j, cs);
        if (o == EMPTY) {
            continue;
        }
        if (j < 4u) {
            co_lo[j] = o;
        } else {
            co_hi[j & 3u] = o;
        }
        let v = decode_voxel(child_payload_load(o), child_payload_load(o + 1u), child_payload_load(o + 2u), child_payload_load(o + 3u), child_payload_load(o + 4u), child_payload_load(o + 5u), child_payload_load(o + 6u));
        let qx = d.y + 2u * d.z;
        let qy = d.z + 2u * d.x;
        let qz = d.x + 2u * d.y;
        if (d.x == 0u) {
            rx0[qx] = v.rho.x;
            mx0[qx] = v.mask.x;
        } else {
            rx1[qx] = v.rho.x;
            mx1[qx] = v.mask.x;
        }
        if (d.y == 0u) {
            ry0[qy] = v.rho.y;
            my0[qy] = v.mask.y;
        } else {
            ry1[qy] = v.rho.y;
            my1[qy] = v.mask.y;
        }
        if (d.z == 0u) {
            rz0[qz] = v.rho.z;
            mz0[qz] = v.mask.z;
        } else {
            rz1[qz] = v.rho.z;
            mz1[qz] = v.mask.z;
        }
        iso += v.iso / 8.0;
        nx += v.rho.x * v.spread.x * v.nx;
        ny += v.rho.y * v.spread.y * v.ny;
        nz += v.rho.z * v.spread.z * v.nz;
        ux0 += v.rho.x * v.nx;
        uy0 += v.rho.y * v.ny;
        uz0 += v.rho.z * v.nz;
        rsum += v.rho;
        if (rp.flags.x != 0u) {
            let wt = v.rho.x + v.rho.y + v.rho.z + 1.0e-3;
            alb += wt * unpack_rgb8(child_payload_load(o + PAYLOAD_WORDS));
            wsum += wt;
        }
    }
    let ux = axis_union(rx0, mx0, rx1, mx1, lateral_key(pv.y, pv.z, 0u));
    let uy = axis_union(ry0, my0, ry1, my1, lateral_key(pv.z, pv.x, 1u));
    let uz = axis_union(rz0, mz0, rz1, mz1, lateral_key(pv.x, pv.y, 2u));
    let prho = vec3<f32>(ux.rho, uy.rho, uz.rho);
    let pmask = vec3<u32>(ux.mask, uy.mask, uz.mask);
    let o = i * stride;
    let words = encode_voxel(prho, iso, pmask, mean_normal(nx, ux0, 0u), mean_normal(ny, uy0, 1u), mean_normal(nz, uz0, 2u),
        resultant(nx, ny, nz, rsum));
    store_voxel(words, o);
    // The slab: each child's box ∩ slab, bounded along the parent's own stored normal.
    let np = oct_decode(normal_bits(words.b.y, words.b.z, slab_axis(decode_rho(words.a.x))));
    var e = vec2<f32>(1.0e30, -1.0e30);
    for (var j = 0u; j < 8u; j++) {
        let d = vec3<u32>(j & 1u, (j >> 1u) & 1u, j >> 2u);
        let co = select(co_hi[j & 3u], co_lo[j & 3u], j < 4u);
        if (co == EMPTY) {
            continue;
        }
        let cax = slab_axis(decode_rho(child_payload_load(co)));
        let w5 = child_payload_load(co + 5u);
        let nc = oct_decode(normal_bits(child_payload_load(co + 4u), w5, cax));
        let ce = child_extent(nc, vec2<f32>(slab_dequantize(w5 >> 16u), slab_dequantize(w5 >> 24u)), vec3<f32>(d), np);
        e = vec2<f32>(min(e.x, ce.x), max(e.y, ce.y));
    }
    payload_out_store(o + 5u, (words.b.z & 0xffffu) | (slab_bits(e) << 16u));
    if (rp.flags.x != 0u) {
        payload_out_store(o + PAYLOAD_WORDS, pack_rgba8(alb / wsum));
    }
}
