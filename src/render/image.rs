//! Image files (DESIGN "Output"): PNG is sRGB colour with straight alpha, EXR is linear RGBA,
//! premultiplied. Alpha = coverage = 1 − T. Written whole or not at all.

use crate::error::Result;
use anyhow::Context as _;
use std::path::Path;

/// Linear [0, 1] to an 8-bit sRGB code.
pub fn srgb(c: f32) -> u8 {
    let c = c.clamp(0.0, 1.0);
    let s = if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5).floor() as u8
}

/// An sRGB-encoded [0, 1] value to linear.
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Image file kinds, by extension.
pub enum Kind {
    /// 8-bit sRGB, straight alpha.
    Png,
    /// 32-bit float linear, premultiplied.
    Exr,
}

/// The kind of `path` by its extension; anything else is an error.
pub fn kind(path: &Path) -> Result<Kind> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("png") => Ok(Kind::Png),
        Some("exr") => Ok(Kind::Exr),
        _ => crate::bail_input!("{}: the output must end in .png or .exr", path.display()),
    }
}

/// Encodes a linear premultiplied image (row 0 at the top).
pub fn encode(img: &[[f32; 4]], w: u32, h: u32, kind: Kind) -> Result<Vec<u8>> {
    if img.iter().any(|p| p.iter().any(|c| !c.is_finite())) {
        crate::bail_input!("the image has non-finite pixels (a renderer bug); nothing written");
    }
    let mut out = std::io::Cursor::new(Vec::new());
    match kind {
        Kind::Png => {
            let mut buf = image::RgbaImage::new(w, h);
            for (i, p) in img.iter().enumerate() {
                let a = p[3].clamp(0.0, 1.0);
                let straight = |c: f32| if a > 0.0 { c / a } else { 0.0 };
                buf.as_mut()[i * 4..i * 4 + 4].copy_from_slice(&[
                    srgb(straight(p[0])),
                    srgb(straight(p[1])),
                    srgb(straight(p[2])),
                    (a * 255.0 + 0.5).floor() as u8,
                ]);
            }
            buf.write_to(&mut out, image::ImageFormat::Png)
                .context("encoding PNG")?;
        }
        Kind::Exr => {
            let data: Vec<f32> = img.iter().flatten().copied().collect();
            let buf = image::Rgba32FImage::from_raw(w, h, data).context("image size")?;
            buf.write_to(&mut out, image::ImageFormat::OpenExr)
                .context("encoding EXR")?;
        }
    }
    Ok(out.into_inner())
}

/// Writes a linear premultiplied image (row 0 at the top) as PNG or EXR, atomically.
pub fn save(path: &Path, img: &[[f32; 4]], w: u32, h: u32) -> Result<()> {
    let bytes = encode(img, w, h, kind(path)?)?;
    crate::output::write_atomic(path, &bytes)
}

/// Reads a PNG or EXR back as linear premultiplied RGBA (for `compare` and tests).
pub fn load(path: &Path) -> Result<(Vec<[f32; 4]>, u32, u32)> {
    let k = kind(path)?;
    let img = image::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    let (w, h) = (img.width(), img.height());
    let f = img.to_rgba32f();
    let px = f.pixels().map(|p| {
        let [r, g, b, a] = p.0;
        match k {
            Kind::Exr => [r, g, b, a],
            // to_rgba32f keeps sRGB-encoded values: decode and premultiply.
            Kind::Png => {
                let lin = srgb_to_linear;
                [lin(r) * a, lin(g) * a, lin(b) * a, a]
            }
        }
    });
    Ok((px.collect(), w, h))
}
