// Level k+1 from level k, 2×2×2 (DESIGN step 6). Mirror: src/cpu/reduce.rs.
//
// occupancy: OR of the children. Directional density along axis a: the parent's cross-section is
// four quadrants, each covered by two children stacked along a; stacked children combine as a
// union, not an average, so a wall one voxel thick stays opaque head-on at every level. The union
// uses the coverage masks to estimate how much the two children overlap: per mask cell a full
// cell covers it and a touched one is taken as uniformly filled by what ρ leaves after the full
// cells, combining independently, so identical full masks (aligned plates) overlap fully and
// scattered specks combine independently. Masks: downsampled 2×2 into the quadrant (touched: OR;
// full: every sub-cell full in either child). Normals and albedo: coverage-weighted merge.

struct ReduceParams {
    // xyz: child-level brick dims; w: child slots
    child_bricks: vec4<u32>,
    // xyz: parent-level brick dims; w: parent slots
    parent_bricks: vec4<u32>,
    // xyz: child-level voxel dims; w: payload stride (words)
    child_dims: vec4<u32>,
    // x: has albedo
    flags: vec4<u32>,
}

@group(0) @binding(0) var<uniform> rp: ReduceParams;
@group(0) @binding(1) var<storage, read> child_index: array<u32>;
@group(0) @binding(2) var<storage, read> child_masks: array<u32>;
@group(0) @binding(3) var<storage, read> child_slot_brick: array<u32>;
@group(0) @binding(4) var<storage, read> child_offsets: array<u32>;
@group(0) @binding(5) var<storage, read> child_payload: array<u32>;
@group(0) @binding(6) var<storage, read_write> parent_flags: array<atomic<u32>>;
@group(0) @binding(7) var<storage, read> parent_index: array<u32>;
@group(0) @binding(8) var<storage, read_write> parent_masks: array<atomic<u32>>;
@group(0) @binding(9) var<storage, read> parent_slot_brick: array<u32>;
@group(0) @binding(10) var<storage, read> parent_offsets: array<u32>;
@group(0) @binding(11) var<storage, read_write> payload_out: array<u32>;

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

// Mirror: src/cpu/reduce.rs EDGE_CLOSE.

// Union of two fills of one cell. Where a child is a surface edge (it has full cells), partial
// cells are the two sides of a surface crossing between the children and add up; else the fills
// combine independently.
fn cell_union(f0: f32, f1: f32, edges: bool) -> f32 {
    if (edges && f0 < 1.0 && f1 < 1.0) {
        // Sides that nearly meet close the cell: the fills are per-voxel means of quantized ρ.
        return select(f0 + f1, 1.0, f0 + f1 >= EDGE_CLOSE);
    }
    return 1.0 - (1.0 - f0) * (1.0 - f1);
}

struct Union {
    // coverage of the quadrant, a fraction
    cover: f32,
    // the quadrant's cells (child resolution) the union covers fully
    full: u32,
}

// Union of two stacked children (see the header), cell by cell of their masks. Cells fall into
// four classes — full in a child, touched by both, by one only, by neither — so the sum over the
// 16 cells is a few popcounts.
fn union_cells(r0: f32, m0: u32, r1: f32, m1: u32) -> Union {
    let f0 = m0 >> 16u;
    let f1 = m1 >> 16u;
    let full = f0 | f1;
    let a = (m0 & 0xffffu) & ~full;
    let b = (m1 & 0xffffu) & ~full;
    let both = a & b;
    let only0 = a & ~b;
    let only1 = b & ~a;
    let p0 = partial_fill(r0, m0);
    let p1 = partial_fill(r1, m1);
    let edges = f0 != 0u || f1 != 0u;
    let ub = cell_union(p0, p1, edges);
    let u0 = cell_union(p0, 0.0, edges);
    let u1 = cell_union(0.0, p1, edges);
    let sum = f32(countOneBits(full)) + f32(countOneBits(only0)) * u0
        + f32(countOneBits(only1)) * u1 + f32(countOneBits(both)) * ub;
    var out: Union;
    out.full = full | select(0u, both, ub >= 1.0) | select(0u, only0, u0 >= 1.0)
        | select(0u, only1, u1 >= 1.0);
    if (r0 <= 0.0 || m0 == 0u) {
        out.cover = r1;
    } else if (r1 <= 0.0 || m1 == 0u) {
        out.cover = r0;
    } else {
        out.cover = clamp(sum / 16.0, max(r0, r1), min(1.0, r0 + r1));
    }
    return out;
}

// The union of two stacked children, downsampled into quadrant (qu, qv) of the parent's mask: a
// parent cell is touched if any of its 2×2 child cells is, full if the union covers all four.
fn mask_to_quadrant(touched: u32, full: u32, qu: u32, qv: u32) -> u32 {
    var out = 0u;
    for (var pv = 0u; pv < 2u; pv++) {
        for (var pu = 0u; pu < 2u; pu++) {
            let sub = (0x33u << (2u * pu + 8u * pv));
            let c = (2u * qu + pu) + 4u * (2u * qv + pv);
            if ((touched & sub) != 0u) {
                out |= 1u << c;
            }
            if ((full & sub) == sub) {
                out |= 1u << (16u + c);
            }
        }
    }
    return out;
}

// Density and mask of the parent along one axis from its four quadrant columns.
struct AxisUnion {
    rho: f32,
    mask: u32,
}

fn quadrant(r0: f32, m0: u32, r1: f32, m1: u32, q: u32) -> AxisUnion {
    let u = union_cells(r0, m0, r1, m1);
    return AxisUnion(u.cover, mask_to_quadrant((m0 | m1) & 0xffffu, u.full, q & 1u, q >> 1u));
}

fn axis_union(r0: vec4<f32>, m0: vec4<u32>, r1: vec4<f32>, m1: vec4<u32>) -> AxisUnion {
    let a = quadrant(r0.x, m0.x, r1.x, m1.x, 0u);
    let b = quadrant(r0.y, m0.y, r1.y, m1.y, 1u);
    let c = quadrant(r0.z, m0.z, r1.z, m1.z, 2u);
    let d = quadrant(r0.w, m0.w, r1.w, m1.w, 3u);
    return AxisUnion((a.rho + b.rho + c.rho + d.rho) / 4.0, a.mask | b.mask | c.mask | d.mask);
}

fn child_rank(cs: u32, bit: u32) -> u32 {
    var r = 0u;
    let words = bit >> 5u;
    for (var i = 0u; i < words; i++) {
        r += countOneBits(child_masks[cs * BRICK_WORDS + i]);
    }
    return r + countOneBits(child_masks[cs * BRICK_WORDS + words] & ((1u << (bit & 31u)) - 1u));
}

fn parent_rank(ps: u32, bit: u32) -> u32 {
    var r = 0u;
    let words = bit >> 5u;
    for (var i = 0u; i < words; i++) {
        r += countOneBits(atomicLoad(&parent_masks[ps * BRICK_WORDS + i]));
    }
    return r + countOneBits(atomicLoad(&parent_masks[ps * BRICK_WORDS + words]) & ((1u << (bit & 31u)) - 1u));
}

// Payload offset of child j (= dx + 2dy + 4dz) of parent voxel pv, or EMPTY when it has none.
fn child_payload_offset(pv: vec3<u32>, j: u32) -> u32 {
    let c = pv * 2u + vec3<u32>(j & 1u, (j >> 1u) & 1u, j >> 2u);
    if (any(c >= rp.child_dims.xyz)) {
        return EMPTY;
    }
    let cs = child_index[brick_linear(c / BRICK, rp.child_bricks.xyz)];
    if (cs == EMPTY) {
        return EMPTY;
    }
    let lc = c % BRICK;
    let cbit = lc.x + BRICK * (lc.y + BRICK * lc.z);
    if ((child_masks[cs * BRICK_WORDS + (cbit >> 5u)] & (1u << (cbit & 31u))) == 0u) {
        return EMPTY;
    }
    return (child_offsets[cs] + child_rank(cs, cbit)) * rp.child_dims.w;
}

fn or_nonzero(n: vec3<f32>, a: u32) -> vec3<f32> {
    if (dot(n, n) > 0.0) {
        return n;
    }
    var e = vec3<f32>(0.0);
    e[a] = 1.0;
    return e;
}

// A child's slab as its parent sees it: the extreme values of n_p·(q − ½) over the child box ∩
// the child slab (vertices: the box corners inside the slab, the box edges' crossings of its two
// planes), q in parent-local coordinates, the child at `off` ∈ {0, 1}³ halves. Mirror:
// src/cpu/slab.rs child_extent.
fn child_extent(nc: vec3<f32>, slab: vec2<f32>, off: vec3<f32>, np: vec3<f32>) -> vec2<f32> {
    var e = vec2<f32>(1.0e30, -1.0e30);
    for (var i = 0u; i < 8u; i++) {
        let p = vec3<f32>(vec3<u32>(i & 1u, (i >> 1u) & 1u, i >> 2u));
        let dp = dot(nc, p - vec3<f32>(0.5));
        if (dp >= slab.x && dp <= slab.y) {
            let v = dot(np, (p + off) * 0.5 - vec3<f32>(0.5));
            e = vec2<f32>(min(e.x, v), max(e.y, v));
        }
        for (var a = 0u; a < 3u; a++) {
            let jb = i | (1u << a);
            if (jb == i) {
                continue;
            }
            let q = vec3<f32>(vec3<u32>(jb & 1u, (jb >> 1u) & 1u, jb >> 2u));
            let dq = dot(nc, q - vec3<f32>(0.5));
            for (var k = 0u; k < 2u; k++) {
                let plane = slab[k];
                if (dp != dq && (dp - plane) * (dq - plane) <= 0.0) {
                    let x = p + (plane - dp) / (dq - dp) * (q - p);
                    let v = dot(np, (x + off) * 0.5 - vec3<f32>(0.5));
                    e = vec2<f32>(min(e.x, v), max(e.y, v));
                }
            }
        }
    }
    return e;
}

// One invocation per (parent slot, voxel bit). Children j = dx + 2dy + 4dz; along axis a a child
// lies in layer d_a of quadrant q = d_u + 2·d_v, (u, v) = (a+1, a+2). Quadrant values live in
// vec4 lanes rather than private arrays (which llvmpipe spills to memory).
@compute @workgroup_size(WORKGROUP)
fn reduce_payload(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = invocation_index(gid);
    let ps = i / BRICK_VOXELS;
    let pbit = i % BRICK_VOXELS;
    if (ps >= rp.parent_bricks.w) {
        return;
    }
    if ((atomicLoad(&parent_masks[ps * BRICK_WORDS + (pbit >> 5u)]) & (1u << (pbit & 31u))) == 0u) {
        return;
    }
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
    var alb = vec3<f32>(0.0);
    var wsum = 0.0;
    var iso = 0.0;
    for (var j = 0u; j < 8u; j++) {
        let d = vec3<u32>(j & 1u, (j >> 1u) & 1u, j >> 2u);
        let o = child_payload_offset(pv, j);
        if (o == EMPTY) {
            continue;
        }
        let v = decode_voxel(child_payload[o], child_payload[o + 1u], child_payload[o + 2u], child_payload[o + 3u], child_payload[o + 4u], child_payload[o + 5u]);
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
        nx += v.rho.x * v.nx;
        ny += v.rho.y * v.ny;
        nz += v.rho.z * v.nz;
        if (rp.flags.x != 0u) {
            let wt = v.rho.x + v.rho.y + v.rho.z + 1.0e-3;
            alb += wt * unpack_rgb8(child_payload[o + PAYLOAD_WORDS]);
            wsum += wt;
        }
    }
    let ux = axis_union(rx0, mx0, rx1, mx1);
    let uy = axis_union(ry0, my0, ry1, my1);
    let uz = axis_union(rz0, mz0, rz1, mz1);
    let prho = vec3<f32>(ux.rho, uy.rho, uz.rho);
    let pmask = vec3<u32>(ux.mask, uy.mask, uz.mask);
    let o = (parent_offsets[ps] + parent_rank(ps, pbit)) * stride;
    let words = encode_voxel(prho, iso, pmask, or_nonzero(nx, 0u), or_nonzero(ny, 1u), or_nonzero(nz, 2u));
    store_voxel(words, o);
    // The slab: each child's box ∩ slab, bounded along the parent's own stored normal.
    let np = oct_decode(normal_bits(words.b.y, words.b.z, slab_axis(decode_rho(words.a.x))));
    var e = vec2<f32>(1.0e30, -1.0e30);
    for (var j = 0u; j < 8u; j++) {
        let d = vec3<u32>(j & 1u, (j >> 1u) & 1u, j >> 2u);
        let co = child_payload_offset(pv, j);
        if (co == EMPTY) {
            continue;
        }
        let cax = slab_axis(decode_rho(child_payload[co]));
        let w5 = child_payload[co + 5u];
        let nc = oct_decode(normal_bits(child_payload[co + 4u], w5, cax));
        let ce = child_extent(nc, vec2<f32>(slab_dequantize(w5 >> 16u), slab_dequantize(w5 >> 24u)), vec3<f32>(d), np);
        e = vec2<f32>(min(e.x, ce.x), max(e.y, ce.y));
    }
    payload_out[o + 5u] = (words.b.z & 0xffffu) | (slab_bits(e) << 16u);
    if (rp.flags.x != 0u) {
        payload_out[o + PAYLOAD_WORDS] = pack_rgba8(alb / wsum);
    }
}
