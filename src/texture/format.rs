//! The voxel payload format (mirror of `shaders/format.wgsl`; see there for the word layout).

/// Payload words per voxel without albedo (one more with it).
pub const PAYLOAD_WORDS: u32 = 7;
/// Coverage samples per voxel edge: the level-0 densities and masks come from SAMPLES² points of
/// each cross-section (two rows of 16 bits per word in the payload pass's scratch).
pub const SAMPLES: usize = 16;
/// Fixed-point scale of the payload pass's integer sums (area, albedo·area, normal moments).
pub const FIX: f64 = 65536.0;
/// The payload pass's scratch words per voxel: 3 axes × SAMPLES² coverage bits, then the fixed-point sums.
pub const COVERAGE_WORDS: u64 = (3 * SAMPLES * SAMPLES / 32) as u64;
/// area·n·nᵀ (xx yy zz xy xz yz), area·|n| (x y z): the sum scratch words per voxel of a scene
/// without albedo.
pub const SUM_MOMENTS: u64 = 9;
/// The moments, then area and albedo·area ×3.
pub const SUM_WORDS: u64 = SUM_MOMENTS + 4;

/// Payload words per voxel: the albedo word only when the scene's albedo varies.
pub fn stride(has_albedo: bool) -> u32 {
    PAYLOAD_WORDS + has_albedo as u32
}

/// [0, 1] to u8, rounded.
pub fn quantize_unit(x: f64) -> u32 {
    (x.clamp(0.0, 1.0) * 255.0).round() as u32
}

/// u8 to [0, 1].
pub fn dequantize_unit(q: u32) -> f64 {
    (q & 255) as f64 / 255.0
}

fn sign_not_zero(x: f64) -> f64 {
    if x >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

/// A unit vector to octahedral u8×2.
pub fn oct_encode(n: [f64; 3]) -> u32 {
    let l1 = n[0].abs() + n[1].abs() + n[2].abs();
    let (mut px, mut py) = (n[0] / l1, n[1] / l1);
    if n[2] < 0.0 {
        let (ox, oy) = (px, py);
        px = (1.0 - oy.abs()) * sign_not_zero(ox);
        py = (1.0 - ox.abs()) * sign_not_zero(oy);
    }
    let q = |p: f64| ((p * 0.5 + 0.5).clamp(0.0, 1.0) * 255.0).round() as u32;
    q(px) | (q(py) << 8)
}

/// Octahedral u8×2 to a unit vector.
pub fn oct_decode(e: u32) -> [f64; 3] {
    let fx = (e & 255) as f64 / 255.0 * 2.0 - 1.0;
    let fy = ((e >> 8) & 255) as f64 / 255.0 * 2.0 - 1.0;
    let mut n = [fx, fy, 1.0 - fx.abs() - fy.abs()];
    let t = (-n[2]).max(0.0);
    n[0] += if n[0] >= 0.0 { -t } else { t };
    n[1] += if n[1] >= 0.0 { -t } else { t };
    normalize(n)
}

/// `n` scaled to unit length (zero stays zero).
pub fn normalize(n: [f64; 3]) -> [f64; 3] {
    let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    n.map(|c| c / l)
}

/// A decoded voxel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Voxel {
    /// Directional densities ρx, ρy, ρz.
    pub rho: [f64; 3],
    /// Isotropic averaged density (the voxel-cone-tracing ablation).
    pub iso: f64,
    /// Per axis: the 32 coverage samples, two per cell of a 4×4 grid over the cross-section
    /// (bit c the first of cell c, bit 16 + c its second).
    pub mask: [u32; 3],
    /// Visible normal facing +a, per axis a.
    pub normal: [[f64; 3]; 3],
    /// Per axis: the mean resultant length of the normals behind `normal` (1: all one way; less
    /// where the voxel's surfaces face several ways, which shading needs: one normal would light
    /// a clump of leaves as if every leaf faced it).
    pub spread: [f64; 3],
    /// The surface slab: every point p of the voxel's surface has d = n·(p − ½) (voxel-local
    /// units) in [lo, hi], n the visible normal of the densest axis (`slab_axis`).
    pub slab: [f64; 2],
    /// The albedo, when the payload carries it.
    pub albedo: Option<[f64; 3]>,
}

impl Voxel {
    /// The axis whose visible normal orients the slab: the densest (the first on a tie).
    pub fn slab_axis(&self) -> usize {
        slab_axis(self.rho)
    }
}

/// The axis whose visible normal the slab is measured along: the densest.
pub fn slab_axis(rho: [f64; 3]) -> usize {
    let mut b = 0;
    for a in 1..3 {
        if rho[a] > rho[b] {
            b = a;
        }
    }
    b
}

/// Slab bounds as u8 steps of 2/255 over [−1, 1], rounded outward (the slab stays conservative).
pub fn slab_lo_q(d: f64) -> u32 {
    (((d + 1.0) * 0.5 * 255.0).floor()).clamp(0.0, 255.0) as u32
}

/// A slab's upper bound to u8, rounded outward.
pub fn slab_hi_q(d: f64) -> u32 {
    (((d + 1.0) * 0.5 * 255.0).ceil()).clamp(0.0, 255.0) as u32
}

/// A slab bound from u8.
pub fn slab_dequantize(q: u32) -> f64 {
    (q & 255) as f64 / 255.0 * 2.0 - 1.0
}

/// Stores the slab [lo, hi] in the free half of word 5 (a slab over the whole voxel when
/// `bounds` is None: nothing to bound it with).
pub fn set_slab(w: &mut [u32], bounds: Option<[f64; 2]>) {
    let (lo, hi) = bounds.map_or((0, 255), |[lo, hi]| (slab_lo_q(lo), slab_hi_q(hi)));
    w[5] = (w[5] & 0xffff) | (lo << 16) | (hi << 24);
}

/// One voxel's payload words decoded.
pub fn decode(w: &[u32]) -> Voxel {
    Voxel {
        rho: [
            dequantize_unit(w[0]),
            dequantize_unit(w[0] >> 8),
            dequantize_unit(w[0] >> 16),
        ],
        iso: dequantize_unit(w[0] >> 24),
        mask: [w[1], w[2], w[3]],
        normal: [
            oct_decode(w[4] & 0xffff),
            oct_decode(w[4] >> 16),
            oct_decode(w[5] & 0xffff),
        ],
        slab: [slab_dequantize(w[5] >> 16), slab_dequantize(w[5] >> 24)],
        spread: [
            dequantize_unit(w[6]),
            dequantize_unit(w[6] >> 8),
            dequantize_unit(w[6] >> 16),
        ],
        albedo: w.get(PAYLOAD_WORDS as usize).map(|&c| unpack_rgb8(c)),
    }
}

/// The spread stored for `n`, a sum of unit normals (each flipped toward +a) of total weight
/// `weight`: their mean resultant length |n| / weight, at most 1; 1 where nothing was summed.
/// Mirror: `resultant` in format.wgsl.
pub fn resultant(n: [f64; 3], weight: f64) -> f64 {
    if weight > 0.0 {
        (n.iter().map(|c| c * c).sum::<f64>().sqrt() / weight).min(1.0)
    } else {
        1.0
    }
}

/// Encodes rho, masks, normals (any length: only their direction is kept) and their spreads
/// (and albedo when given) into `stride(albedo.is_some())` words.
pub fn encode(
    rho: [f64; 3],
    iso: f64,
    mask: [u32; 3],
    normal: [[f64; 3]; 3],
    spread: [f64; 3],
    albedo: Option<[f64; 3]>,
) -> Vec<u32> {
    let mut w = vec![
        quantize_unit(rho[0])
            | (quantize_unit(rho[1]) << 8)
            | (quantize_unit(rho[2]) << 16)
            | (quantize_unit(iso) << 24),
        mask[0],
        mask[1],
        mask[2],
        oct_encode(normal[0]) | (oct_encode(normal[1]) << 16),
        oct_encode(normal[2]) | (255 << 24),
        quantize_unit(spread[0])
            | (quantize_unit(spread[1]) << 8)
            | (quantize_unit(spread[2]) << 16)
            | (255 << 24),
    ];
    if let Some(a) = albedo {
        w.push(pack_rgba8(a));
    }
    w
}

/// An RGB albedo to RGBA8.
pub fn pack_rgba8(c: [f64; 3]) -> u32 {
    quantize_unit(c[0]) | (quantize_unit(c[1]) << 8) | (quantize_unit(c[2]) << 16) | (255 << 24)
}

/// RGBA8 to RGB.
pub fn unpack_rgb8(w: u32) -> [f64; 3] {
    [
        dequantize_unit(w),
        dequantize_unit(w >> 8),
        dequantize_unit(w >> 16),
    ]
}

/// Angle in degrees between two unit vectors.
pub fn angle_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

/// Where mask cell (cu, cv) samples at level 0: sample j (0, 1) of the cell's 4×4 payload
/// samples, (column, row) within the cell. The first samples form a rook pattern (one per row
/// and column of the 16×16, so strips along either axis are sampled evenly); the second sits in
/// the opposite quadrant of its cell.
pub fn level0_sample(cu: u32, cv: u32, j: u32) -> (u32, u32) {
    let (su, sv) = ((cu + cv) & 3, (3 * cu + cv + 2) & 3);
    ((su + 2 * j) & 3, (sv + 2 * j) & 3)
}

/// Where the level-0 mask's samples sit in the coverage words, for extracting all 32 at once:
/// the 16×16 samples of an axis are 8 words of two 16-sample rows, and each row holds exactly
/// two mask samples (`level0_sample` is a rook pattern and its opposite quadrant). Entry 4h + k
/// gives, for the words of rows 8h … 8h + 7 (four lanes, two rows each) and kind k (the word's
/// row 2i + (k >> 1), sample j = k & 1), the bit each lane reads and the mask bit it sets.
pub fn level0_gather() -> [([u32; 4], [u32; 4]); 8] {
    let mut t = [([0; 4], [0; 4]); 8];
    for (e, entry) in t.iter_mut().enumerate() {
        let (h, k) = (e as u32 / 4, e as u32 % 4);
        for i in 0..4u32 {
            let row = 8 * h + 2 * i + (k >> 1);
            let (cv, qy, j) = (row / 4, row % 4, k & 1);
            let cu = (0..4)
                .find(|&cu| level0_sample(cu, cv, j).1 == qy)
                .expect("one sample per row");
            let col = 4 * cu + level0_sample(cu, cv, j).0;
            entry.0[i as usize] = 16 * (k >> 1) + col;
            entry.1[i as usize] = cu + 4 * cv + 16 * j;
        }
    }
    t
}

/// Which sample j (0, 1) of a parent cell keeps of its 2×2 child cells, for pick hash `h`: two
/// diagonal child cells, one sample of each. Returns the child cell's offset (i, j) in the 2×2
/// and which of its two samples.
pub fn parent_pick(h: u32, j: u32) -> (u32, u32, u32) {
    let i = if h & 1 == 1 { 1 - j } else { j };
    (i, j, (h >> (1 + j)) & 1)
}
