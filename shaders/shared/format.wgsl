// The voxel payload format, shared by payload.wgsl, reduce.wgsl and the renderer.
// Rust mirror: src/cpu/format.rs (a test checks encode/decode agree).
//
// Per stored voxel, PAYLOAD_WORDS u32 (+1 RGBA8 albedo word when the scene's albedo varies):
//   w0: ρx | ρy << 8 | ρz << 16       directional density along each axis, u8 fraction of 255,
//       | iso << 24                   and the isotropic averaged density of voxel cone tracers
//                                     (max ρ at level 0, the mean of the 8 children above), for
//                                     the --density isotropic ablation
//   w1, w2, w3: the coverage samples along x, y, z: the cross-section in 4×4 cells, (u, v) = axes
//       (a+1, a+2), two point samples per cell: bit cu + 4·cv the cell's first, bit 16 + cu + 4·cv
//       its second — whether the voxel's geometry, projected along a, covers the sample
//       (level0_sample and parent_pick say where; binary, so a beam composes them by union)
//   w4: oct(n_x) | oct(n_y) << 16      per-axis visible normal: the surface normal flipped toward
//   w5: oct(n_z)                       +a, weighted by projected area (−n for a viewer on −a),
//                                      octahedral u8×2
//       | lo << 16 | hi << 24          the surface slab: every surface point p of the voxel has
//                                      n*·(p − ½) in [lo, hi] (voxel-local units; u8 steps of
//                                      2/255 over [−1, 1], rounded outward), n* the visible
//                                      normal of the densest axis (slab_axis); it tells a ray
//                                      that passes the voxel's surface from one that crosses it
//   w6: s_x | s_y << 8 | s_z << 16    per-axis spread of the normals behind n_a: the length of
//                                     their mean (each unit normal flipped toward +a, weighted by
//                                     projected area), u8 fraction of 255; 1 where the voxel's
//                                     surfaces face one way, less where they face several (a
//                                     clump of leaves), so shading can light them as a
//                                     distribution rather than all as if they faced n_a


// Where mask cell (cu, cv) samples at level 0: sample j (0, 1) of the cell's 4×4 payload
// samples, (column, row) in the cell. The first samples form a rook pattern (one per row and
// column of the 16×16); the second sits in the opposite quadrant of its cell. Mirror:
// src/texture/format.rs level0_sample.
fn level0_sample(cu: u32, cv: u32, j: u32) -> vec2<u32> {
    let s = vec2<u32>((cu + cv) & 3u, (3u * cu + cv + 2u) & 3u);
    return (s + vec2<u32>(2u * j)) & vec2<u32>(3u);
}

// Which samples parent cell c keeps of its 2×2 child cells (cells (2pu + i, 2pv + j)): two
// diagonal child cells, one sample of each, picked by `h` (a hash of the parent's lateral
// position, so geometry repeated at any depth keeps the same samples). Returns per kept
// sample j (0, 1) the child cell's offset (i, j) and which of its samples. Mirror:
// src/texture/format.rs parent_pick.
fn parent_pick(h: u32, j: u32) -> vec3<u32> {
    let anti = h & 1u;
    let i = select(j, 1u - j, anti == 1u);
    return vec3<u32>(i, j, (h >> (1u + j)) & 1u);
}

fn quantize_unit(x: f32) -> u32 {
    return u32(round(clamp(x, 0.0, 1.0) * 255.0));
}

fn dequantize_unit(q: u32) -> f32 {
    return f32(q & 255u) / 255.0;
}

fn sign_not_zero(v: vec2<f32>) -> vec2<f32> {
    return select(vec2<f32>(-1.0), vec2<f32>(1.0), v >= vec2<f32>(0.0));
}

fn oct_encode(n: vec3<f32>) -> u32 {
    let l1 = abs(n.x) + abs(n.y) + abs(n.z);
    var p = n.xy / l1;
    if (n.z < 0.0) {
        p = (vec2<f32>(1.0) - abs(p.yx)) * sign_not_zero(p);
    }
    let q = vec2<u32>(round(clamp(p * 0.5 + vec2<f32>(0.5), vec2<f32>(0.0), vec2<f32>(1.0)) * 255.0));
    return q.x | (q.y << 8u);
}

fn oct_decode(e: u32) -> vec3<f32> {
    let f = vec2<f32>(f32(e & 255u), f32((e >> 8u) & 255u)) / 255.0 * 2.0 - vec2<f32>(1.0);
    var n = vec3<f32>(f, 1.0 - abs(f.x) - abs(f.y));
    let t = max(-n.z, 0.0);
    n.x += select(t, -t, n.x >= 0.0);
    n.y += select(t, -t, n.y >= 0.0);
    return normalize(n);
}

// The densest axis (the first on a tie): its visible normal orients the slab.
fn slab_axis(rho: vec3<f32>) -> u32 {
    var b = 0u;
    if (rho.y > rho.x) {
        b = 1u;
    }
    if (rho.z > rho[b]) {
        b = 2u;
    }
    return b;
}

fn slab_dequantize(q: u32) -> f32 {
    return f32(q & 255u) / 255.0 * 2.0 - 1.0;
}

fn slab_lo_q(d: f32) -> u32 {
    return u32(clamp(floor((d + 1.0) * 0.5 * 255.0), 0.0, 255.0));
}

fn slab_hi_q(d: f32) -> u32 {
    return u32(clamp(ceil((d + 1.0) * 0.5 * 255.0), 0.0, 255.0));
}

// Extent `e` (lo, hi) as the slab's 16 bits of word 5 (>> 16): the whole voxel when empty (lo > hi).
fn slab_bits(e: vec2<f32>) -> u32 {
    if (e.x > e.y) {
        return 255u << 8u;
    }
    return slab_lo_q(e.x) | (slab_hi_q(e.y) << 8u);
}

fn decode_rho(w0: u32) -> vec3<f32> {
    return vec3<f32>(dequantize_unit(w0), dequantize_unit(w0 >> 8u), dequantize_unit(w0 >> 16u));
}

// The octahedral bits of axis a's visible normal, from words 4 and 5.
fn normal_bits(w4: u32, w5: u32, a: u32) -> u32 {
    return select(select(w4 & 0xffffu, w4 >> 16u, a == 1u), w5 & 0xffffu, a == 2u);
}

struct Voxel {
    rho: vec3<f32>,
    iso: f32,
    mask: vec3<u32>,
    // normal facing +x, +y, +z respectively
    nx: vec3<f32>,
    ny: vec3<f32>,
    nz: vec3<f32>,
    // per axis: the mean resultant length of the normals behind that axis's visible normal
    spread: vec3<f32>,
}

fn decode_voxel(w0: u32, w1: u32, w2: u32, w3: u32, w4: u32, w5: u32, w6: u32) -> Voxel {
    var v: Voxel;
    v.rho = decode_rho(w0);
    v.iso = dequantize_unit(w0 >> 24u);
    v.mask = vec3<u32>(w1, w2, w3);
    v.nx = oct_decode(w4 & 0xffffu);
    v.ny = oct_decode(w4 >> 16u);
    v.nz = oct_decode(w5 & 0xffffu);
    v.spread = decode_rho(w6);
    return v;
}

// The spread stored for the per-axis sums nx, ny, nz of unit normals (each flipped toward +a) of
// total weights w: their mean resultant length |n_a| / w_a, at most 1; 1 where nothing was
// summed. Mirror: format::resultant.
fn resultant(nx: vec3<f32>, ny: vec3<f32>, nz: vec3<f32>, w: vec3<f32>) -> vec3<f32> {
    return select(vec3<f32>(1.0), min(vec3<f32>(length(nx), length(ny), length(nz)) / w, vec3<f32>(1.0)), w > vec3<f32>(0.0));
}

struct Words {
    a: vec3<u32>,
    b: vec3<u32>,
    c: u32,
}

fn encode_voxel(rho: vec3<f32>, iso: f32, mask: vec3<u32>, nx: vec3<f32>, ny: vec3<f32>, nz: vec3<f32>, spread: vec3<f32>) -> Words {
    let w0 = quantize_unit(rho.x) | (quantize_unit(rho.y) << 8u) | (quantize_unit(rho.z) << 16u)
        | (quantize_unit(iso) << 24u);
    let w4 = oct_encode(nx) | (oct_encode(ny) << 16u);
    let w6 = quantize_unit(spread.x) | (quantize_unit(spread.y) << 8u) | (quantize_unit(spread.z) << 16u)
        | (255u << 24u);
    return Words(vec3<u32>(w0, mask.x, mask.y), vec3<u32>(mask.z, w4, oct_encode(nz) | (255u << 24u)), w6);
}


fn pack_rgba8(c: vec3<f32>) -> u32 {
    return quantize_unit(c.x) | (quantize_unit(c.y) << 8u) | (quantize_unit(c.z) << 16u) | (255u << 24u);
}

fn unpack_rgb8(w: u32) -> vec3<f32> {
    return vec3<f32>(dequantize_unit(w), dequantize_unit(w >> 8u), dequantize_unit(w >> 16u));
}
