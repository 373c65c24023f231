//! Base-colour maps of surface materials (glTF's baseColorTexture): decoded from PNG or JPEG
//! into linear RGB and alpha, addressed with the sampler's wrap modes, and averaged over a
//! triangle's UV footprint. The average is what a triangle's albedo becomes today; the albedo
//! inside one triangle does not vary yet, and alpha only weights that average.

use crate::error::{Error, Result};

/// The largest side a map may have (a header claiming more is refused before decoding).
pub const MAX_SIDE: u32 = 16384;
/// Most UV points one triangle's average reads (a triangle over a whole large map is sampled,
/// not read texel by texel).
pub const MAX_POINTS: usize = 4096;

/// How UVs outside [0, 1] address the map (glTF's sampler wrap modes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Wrap {
    /// The map repeats.
    #[default]
    Repeat,
    /// The map repeats, every other copy mirrored.
    MirroredRepeat,
    /// The edge texels extend outward.
    ClampToEdge,
}

impl Wrap {
    /// The texel index (of `n`) that coordinate `t` (in texels) falls in.
    fn texel(self, t: f32, n: u32) -> u32 {
        let n_i = n as i64;
        let i = t.floor() as i64;
        let j = match self {
            Wrap::Repeat => i.rem_euclid(n_i),
            Wrap::MirroredRepeat => {
                let k = i.rem_euclid(2 * n_i);
                if k < n_i {
                    k
                } else {
                    2 * n_i - 1 - k
                }
            }
            Wrap::ClampToEdge => i.clamp(0, n_i - 1),
        };
        j as u32
    }
}

/// A decoded map: linear RGB (from sRGB) and linear alpha per texel, row 0 at v = 0.
#[derive(Clone, Debug)]
pub struct AlbedoMap {
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// Linear RGB and alpha, row-major.
    pub texels: Vec<[f32; 4]>,
    /// Wrap modes along u and v.
    pub wrap: [Wrap; 2],
}

/// sRGB-encoded 8-bit value to linear.
pub fn srgb_to_linear(c: u8) -> f32 {
    let c = c as f32 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// An alpha-weighted mean of texel colours.
#[derive(Default)]
struct WeightedMean {
    sum: [f64; 3],
    weight: f64,
}

impl WeightedMean {
    fn add(&mut self, t: [f32; 4]) {
        let w = t[3] as f64;
        for k in 0..3 {
            self.sum[k] += w * t[k] as f64;
        }
        self.weight += w;
    }

    /// None where every texel added was fully transparent.
    fn get(&self) -> Option<[f32; 3]> {
        (self.weight > 0.0).then(|| self.sum.map(|v| (v / self.weight) as f32))
    }
}

impl AlbedoMap {
    /// Decodes PNG or JPEG bytes (`name` for messages); larger than `MAX_SIDE` on a side, a
    /// corrupt file or another format is one error.
    pub fn decode(name: &str, bytes: &[u8]) -> Result<Self> {
        let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| Error::Input(format!("{name}: cannot read the image ({e})")))?;
        match reader.format() {
            Some(image::ImageFormat::Png | image::ImageFormat::Jpeg) => {}
            Some(f) => {
                return Err(Error::Input(format!(
                    "{name}: {f:?} images are not supported (PNG or JPEG)"
                )))
            }
            None => return Err(Error::Input(format!("{name}: not a PNG or JPEG image"))),
        }
        let (w, h) = reader
            .into_dimensions()
            .map_err(|e| Error::Input(format!("{name}: corrupt image ({e})")))?;
        if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
            return Err(Error::Input(format!(
                "{name}: a {w}x{h} image; at most {MAX_SIDE} texels a side"
            )));
        }
        let img = image::ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| Error::Input(format!("{name}: cannot read the image ({e})")))?
            .decode()
            .map_err(|e| Error::Input(format!("{name}: corrupt image ({e})")))?
            .to_rgba8();
        let lut: Vec<f32> = (0..=255u8).map(srgb_to_linear).collect();
        let texels = img
            .pixels()
            .map(|p| {
                [
                    lut[p[0] as usize],
                    lut[p[1] as usize],
                    lut[p[2] as usize],
                    p[3] as f32 / 255.0,
                ]
            })
            .collect();
        Ok(Self {
            width: w,
            height: h,
            texels,
            wrap: [Wrap::Repeat; 2],
        })
    }

    /// The texel under `uv` (nearest; the wrap modes apply outside [0, 1]).
    pub fn texel(&self, uv: [f32; 2]) -> [f32; 4] {
        let x = self.wrap[0].texel(uv[0] * self.width as f32, self.width);
        let y = self.wrap[1].texel(uv[1] * self.height as f32, self.height);
        self.texels[(y * self.width + x) as usize]
    }

    /// The mean colour over the triangle `uv` spans, each point weighted by its alpha (what a
    /// masked or blended leaf shows is its opaque part); None where every point read is fully
    /// transparent or a coordinate is not finite. The points are the centroids of a regular
    /// subdivision, about one per texel the triangle covers, at least 16 and at most
    /// `MAX_POINTS`.
    pub fn triangle_mean(&self, uv: [[f32; 2]; 3]) -> Option<[f32; 3]> {
        if uv.iter().flatten().any(|c| !c.is_finite()) {
            return None;
        }
        let (a, b, c) = (uv[0], uv[1], uv[2]);
        let area = 0.5
            * ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])).abs()
            * self.width as f32
            * self.height as f32;
        let points = (area as usize).clamp(16, MAX_POINTS);
        // The centroids of the n² sub-triangles of a grid n to a side (n(n + 1)/2 upward,
        // n(n − 1)/2 downward): equal areas, so their mean is the area mean.
        let n = ((points as f64).sqrt().ceil() as usize).max(4);
        let mut mean = WeightedMean::default();
        let mut add = |s: f32, t: f32| {
            mean.add(self.texel([
                a[0] + s * (b[0] - a[0]) + t * (c[0] - a[0]),
                a[1] + s * (b[1] - a[1]) + t * (c[1] - a[1]),
            ]))
        };
        let nf = n as f32;
        for i in 0..n {
            for j in 0..n - i {
                add((i as f32 + 1.0 / 3.0) / nf, (j as f32 + 1.0 / 3.0) / nf);
                if i + j + 1 < n {
                    add((i as f32 + 2.0 / 3.0) / nf, (j as f32 + 2.0 / 3.0) / nf);
                }
            }
        }
        mean.get()
    }

    /// The alpha-weighted mean colour of the whole map; None where it is fully transparent.
    pub fn mean(&self) -> Option<[f32; 3]> {
        let mut mean = WeightedMean::default();
        for &t in &self.texels {
            mean.add(t);
        }
        mean.get()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(w: u32, h: u32, f: impl Fn(u32, u32) -> [f32; 4]) -> AlbedoMap {
        AlbedoMap {
            width: w,
            height: h,
            texels: (0..w * h).map(|i| f(i % w, i / w)).collect(),
            wrap: [Wrap::Repeat; 2],
        }
    }

    #[test]
    fn wrap_modes_address_the_texels() {
        assert_eq!(Wrap::Repeat.texel(-0.5, 4), 3);
        assert_eq!(Wrap::Repeat.texel(5.5, 4), 1);
        assert_eq!(Wrap::MirroredRepeat.texel(4.5, 4), 3);
        assert_eq!(Wrap::MirroredRepeat.texel(-0.5, 4), 0);
        assert_eq!(Wrap::ClampToEdge.texel(-7.0, 4), 0);
        assert_eq!(Wrap::ClampToEdge.texel(9.0, 4), 3);
    }

    #[test]
    fn the_triangle_mean_weights_by_alpha() {
        // Left half red and opaque, right half green and transparent.
        let m = map(2, 1, |x, _| {
            if x == 0 {
                [1.0, 0.0, 0.0, 1.0]
            } else {
                [0.0, 1.0, 0.0, 0.0]
            }
        });
        let whole = m
            .triangle_mean([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
            .unwrap();
        assert!(
            (whole[0] - 1.0).abs() < 1e-6 && whole[1].abs() < 1e-6,
            "{whole:?}"
        );
        assert!(m
            .triangle_mean([[0.6, 0.0], [1.0, 0.0], [1.0, 1.0]])
            .is_none());
        // Opaque halves: the mean is the area share.
        let m = map(2, 1, |x, _| {
            if x == 0 {
                [1.0, 0.0, 0.0, 1.0]
            } else {
                [0.0, 1.0, 0.0, 1.0]
            }
        });
        let q = m
            .triangle_mean([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
            .unwrap();
        // The triangle (0,0),(1,0),(1,1) has 1/4 of its area left of u = 0.5.
        assert!(
            (q[0] - 0.25).abs() < 0.03 && (q[1] - 0.75).abs() < 0.03,
            "{q:?}"
        );
    }

    #[test]
    fn srgb_decodes_to_linear() {
        assert_eq!(srgb_to_linear(0), 0.0);
        assert!((srgb_to_linear(255) - 1.0).abs() < 1e-6);
        assert!((srgb_to_linear(128) - 0.2158).abs() < 1e-3);
    }
}
