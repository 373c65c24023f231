// The voxel payload format, shared by payload.wgsl, reduce.wgsl and the renderer.
// Rust mirror: src/cpu/format.rs (a test checks encode/decode agree).
//
// Per stored voxel, PAYLOAD_WORDS u32 (+1 RGBA8 albedo word when the scene's albedo varies):
//   w0: ρx | ρy << 8 | ρz << 16       directional density along each axis, u8 fraction of 255
//   w1: mask_x | mask_y << 16          4×4 coverage masks: bit cu + 4·cv, (u, v) = axes (a+1, a+2)
//   w2: mask_z | oct(n_x) << 16
//   w3: oct(n_y) | oct(n_z) << 16      per-axis visible normal: the surface normal flipped toward
//                                      +a, weighted by projected area (−n for a viewer on −a),
//                                      octahedral u8×2

const PAYLOAD_WORDS: u32 = 4u;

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

struct Voxel {
    rho: vec3<f32>,
    mask: vec3<u32>,
    // normal facing +x, +y, +z respectively
    nx: vec3<f32>,
    ny: vec3<f32>,
    nz: vec3<f32>,
}

fn decode_voxel(w0: u32, w1: u32, w2: u32, w3: u32) -> Voxel {
    var v: Voxel;
    v.rho = vec3<f32>(dequantize_unit(w0), dequantize_unit(w0 >> 8u), dequantize_unit(w0 >> 16u));
    v.mask = vec3<u32>(w1 & 0xffffu, w1 >> 16u, w2 & 0xffffu);
    v.nx = oct_decode(w2 >> 16u);
    v.ny = oct_decode(w3 & 0xffffu);
    v.nz = oct_decode(w3 >> 16u);
    return v;
}

fn encode_voxel(rho: vec3<f32>, mask: vec3<u32>, nx: vec3<f32>, ny: vec3<f32>, nz: vec3<f32>) -> vec4<u32> {
    let w0 = quantize_unit(rho.x) | (quantize_unit(rho.y) << 8u) | (quantize_unit(rho.z) << 16u);
    let w1 = (mask.x & 0xffffu) | (mask.y << 16u);
    let w2 = (mask.z & 0xffffu) | (oct_encode(nx) << 16u);
    let w3 = oct_encode(ny) | (oct_encode(nz) << 16u);
    return vec4<u32>(w0, w1, w2, w3);
}

fn pack_rgba8(c: vec3<f32>) -> u32 {
    return quantize_unit(c.x) | (quantize_unit(c.y) << 8u) | (quantize_unit(c.z) << 16u) | (255u << 24u);
}

fn unpack_rgb8(w: u32) -> vec3<f32> {
    return vec3<f32>(dequantize_unit(w), dequantize_unit(w >> 8u), dequantize_unit(w >> 16u));
}

// Rank of bit `bit` among the set bits of the brick mask at `slot` (its place in the compact list).
fn mask_rank(mask: array<u32, 16>, bit: u32) -> u32 {
    var m = mask;
    var r = 0u;
    let words = bit >> 5u;
    for (var i = 0u; i < words; i++) {
        r += countOneBits(m[i]);
    }
    return r + countOneBits(m[bit >> 5u] & ((1u << (bit & 31u)) - 1u));
}
