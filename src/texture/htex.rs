//! Saved pyramids (`.htex`): a versioned little-endian file, checked end to end, so a scene is
//! built once and `render`, `view`, `stats` and `bench` can start from it.
//!
//! Layout: magic "HITEX3D\0", version u32, flags u32 (bit 0 culled, bit 1 albedo channel), the
//! scene albedo f32×3 (used where the payload has no albedo channel),
//! grid origin f64×3, voxel size f64, dims u32×3, level count u32, payload stride u32; per level
//! the lengths (u64) of its index, mask, payload and kept-mask arrays (the last 0 unless culled);
//! then those arrays (u32), level by level; then an FNV-1a 64 checksum of everything before it.

use crate::error::{Error, Result};
use crate::texture::brick_pool::{BrickPool, EMPTY};
use crate::texture::grid::{Grid, BRICK_WORDS};
use crate::texture::pyramid::{level_count, Level, Pyramid};

/// The first bytes of every `.htex` file.
pub const MAGIC: &[u8; 8] = b"HITEX3D\0";
/// 2: payload word 5 carries the surface slab (version-1 files lack it: rebuild them).
/// 3: the mask words hold 32 coverage samples per axis, not touched / full cells (rebuild).
/// 4: payload word 6 carries the normals' spread (rebuild).
pub const VERSION: u32 = 4;

/// FNV-1a 64 of `bytes`: the checksum of saved pyramids (and the bench's cache keys).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    fnv1a_extend(0xcbf2_9ce4_8422_2325, bytes)
}

/// Continues an FNV-1a 64 hash `h` over `bytes` (hashes of several pieces).
pub fn fnv1a_extend(mut h: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The file bytes of a pyramid (header, sizes, levels, checksum).
pub fn encode(p: &Pyramid) -> Vec<u8> {
    let mut out = Vec::new();
    let g = p.levels[0].grid();
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    let flags = p.culled as u32 | (p.has_albedo() as u32) << 1;
    out.extend_from_slice(&flags.to_le_bytes());
    for c in p.albedo {
        out.extend_from_slice(&c.to_le_bytes());
    }
    for o in g.origin {
        out.extend_from_slice(&o.to_le_bytes());
    }
    out.extend_from_slice(&g.h.to_le_bytes());
    for d in g.dims {
        out.extend_from_slice(&d.to_le_bytes());
    }
    out.extend_from_slice(&(p.levels.len() as u32).to_le_bytes());
    out.extend_from_slice(&p.levels[0].stride.to_le_bytes());
    for l in &p.levels {
        let kept = l.kept.as_ref().map_or(0, Vec::len);
        for len in [
            l.pool.index.len(),
            l.pool.masks.len(),
            l.payload.len(),
            kept,
        ] {
            out.extend_from_slice(&(len as u64).to_le_bytes());
        }
    }
    for l in &p.levels {
        for arr in [&l.pool.index, &l.pool.masks, &l.payload] {
            out.extend_from_slice(bytemuck::cast_slice(arr));
        }
        if let Some(k) = &l.kept {
            out.extend_from_slice(bytemuck::cast_slice(k));
        }
    }
    let sum = fnv1a(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    out
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8]> {
        if self.b.len() - self.at < n {
            crate::bail_input!("truncated");
        }
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn u32s(&mut self, n: u64) -> Result<Vec<u32>> {
        let bytes = n
            .checked_mul(4)
            .filter(|&b| b <= (self.b.len() - self.at) as u64);
        let Some(bytes) = bytes else {
            crate::bail_input!("truncated")
        };
        Ok(bytemuck::pod_collect_to_vec(self.take(bytes as usize)?))
    }
}

/// Parses and checks a saved pyramid; `name` is for error messages.
pub fn decode(name: &str, bytes: &[u8]) -> Result<Pyramid> {
    let bad = |why: &str| Error::Input(format!("{name}: not a usable hitex pyramid ({why})"));
    if bytes.len() < MAGIC.len() + 4 || &bytes[..8] != MAGIC {
        return Err(bad("no hitex header: not a .htex file"));
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
    if version != VERSION {
        return Err(bad(&format!(
            "file version {version}, this build reads version {VERSION}"
        )));
    }
    if bytes.len() < 20 {
        return Err(bad("truncated"));
    }
    let (body, sum) = bytes.split_at(bytes.len() - 8);
    if fnv1a(body) != u64::from_le_bytes(sum.try_into().unwrap()) {
        return Err(bad("checksum mismatch: the file is truncated or corrupted"));
    }
    let mut r = Reader { b: body, at: 12 };
    let parsed = (|| -> Result<Pyramid> {
        let flags = r.u32()?;
        let albedo = [r.u32()?, r.u32()?, r.u32()?].map(f32::from_bits);
        if albedo.iter().any(|c| !(0.0..=1.0).contains(c)) {
            crate::bail_input!("scene albedo {albedo:?} out of range");
        }
        let origin = [r.f64()?, r.f64()?, r.f64()?];
        let h = r.f64()?;
        let dims = [r.u32()?, r.u32()?, r.u32()?];
        let grid = Grid::explicit(origin, h, dims)?;
        let n = r.u32()?;
        let stride = r.u32()?;
        if n != level_count(grid) {
            crate::bail_input!("{n} levels, a {dims:?} grid has {}", level_count(grid));
        }
        if stride != crate::texture::format::stride(flags & 2 != 0) {
            crate::bail_input!("payload stride {stride} does not match its flags");
        }
        let lens: Vec<[u64; 4]> = (0..n)
            .map(|_| Ok([r.u64()?, r.u64()?, r.u64()?, r.u64()?]))
            .collect::<Result<_>>()?;
        let culled = flags & 1 != 0;
        let mut levels = Vec::new();
        for (k, len) in lens.iter().enumerate() {
            let g = grid.level(k as u32);
            let index = r.u32s(len[0])?;
            let masks = r.u32s(len[1])?;
            let payload = r.u32s(len[2])?;
            let kept = if culled { Some(r.u32s(len[3])?) } else { None };
            if !culled && len[3] != 0 {
                crate::bail_input!("level {k} has culling masks but the file is not culled");
            }
            if index.len() as u64 != g.brick_count() || masks.len() % BRICK_WORDS as usize != 0 {
                crate::bail_input!("level {k} sizes do not match its grid");
            }
            let slots = masks.len() / BRICK_WORDS as usize;
            let mut next = 0;
            for &s in index.iter().filter(|&&s| s != EMPTY) {
                if s != next {
                    crate::bail_input!("level {k} brick index out of order");
                }
                next += 1;
            }
            if let Some(km) = &kept {
                if km.len() != masks.len() || km.iter().zip(&masks).any(|(a, m)| a & !m != 0) {
                    crate::bail_input!("level {k} culling masks do not match its occupancy");
                }
            }
            let voxels: u64 = kept
                .as_ref()
                .unwrap_or(&masks)
                .iter()
                .map(|w| w.count_ones() as u64)
                .sum();
            if next as usize != slots || voxels * stride as u64 != payload.len() as u64 {
                crate::bail_input!("level {k} payload does not match its occupancy");
            }
            levels.push(Level {
                pool: BrickPool {
                    grid: g,
                    index,
                    masks,
                },
                stride,
                payload,
                kept,
            });
        }
        if r.at != body.len() {
            crate::bail_input!("trailing bytes");
        }
        Ok(Pyramid {
            levels,
            albedo,
            culled,
        })
    })();
    parsed.map_err(|e| bad(&e.to_string()))
}

/// Reads a `.htex`; truncated, corrupted or foreign files are refused.
pub fn load(path: &std::path::Path) -> Result<Pyramid> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| anyhow::anyhow!("cannot read {name}: {e}"))?;
    decode(&name, &bytes)
}

/// Writes a `.htex` atomically.
pub fn save(path: &std::path::Path, p: &Pyramid) -> Result<()> {
    crate::output::write_atomic(path, &encode(p))
}
