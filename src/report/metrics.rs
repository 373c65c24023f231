//! Image error against a reference (DESIGN "Measurements"): RMSE over linear premultiplied RGB
//! (composited over black), mean and max |Δalpha|, and mean FLIP (Andersson et al. 2020, the
//! `nv-flip` crate, on the sRGB images over black as a viewer sees them).

use crate::error::Result;
use serde::Serialize;

#[derive(Clone, Copy, Debug, Serialize)]
/// Image error against a reference.
pub struct ImageError {
    /// RMSE of linear premultiplied RGB.
    pub rmse: f64,
    /// Mean |Δalpha|.
    pub alpha_mae: f64,
    /// Largest |Δalpha|.
    pub alpha_max: f64,
    /// Mean FLIP.
    pub flip: f64,
}

/// The error of `test` against `reference`, both linear premultiplied RGBA of `w`×`h`.
pub fn compare(reference: &[[f32; 4]], test: &[[f32; 4]], w: u32, h: u32) -> Result<ImageError> {
    let n = w as usize * h as usize;
    if reference.len() != n || test.len() != n {
        crate::bail_input!(
            "image sizes differ: {} and {} pixels for {w}x{h}",
            reference.len(),
            test.len()
        );
    }
    if n == 0 {
        crate::bail_input!("empty images");
    }
    if let Some(p) = reference
        .iter()
        .chain(test)
        .find(|p| p.iter().any(|c| !c.is_finite()))
    {
        crate::bail_input!("non-finite pixel {p:?}");
    }
    let (mut se, mut ae, mut amax) = (0.0f64, 0.0f64, 0.0f64);
    for (r, t) in reference.iter().zip(test) {
        for c in 0..3 {
            se += ((r[c] - t[c]) as f64).powi(2);
        }
        let da = ((r[3] - t[3]) as f64).abs();
        ae += da;
        amax = amax.max(da);
    }
    let rgb8 = |img: &[[f32; 4]]| -> Vec<u8> {
        img.iter()
            .flat_map(|p| [0, 1, 2].map(|c| crate::render::image::srgb(p[c])))
            .collect()
    };
    let fr = nv_flip::FlipImageRgb8::with_data(w, h, &rgb8(reference));
    let ft = nv_flip::FlipImageRgb8::with_data(w, h, &rgb8(test));
    let map = nv_flip::flip(fr, ft, nv_flip::DEFAULT_PIXELS_PER_DEGREE);
    let flip = nv_flip::FlipPool::from_image(&map).mean() as f64;
    Ok(ImageError {
        rmse: (se / (3 * n) as f64).sqrt(),
        alpha_mae: ae / n as f64,
        alpha_max: amax,
        flip,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_images_have_no_error() {
        let img = vec![[0.2, 0.4, 0.1, 0.5]; 64];
        let e = compare(&img, &img, 8, 8).unwrap();
        assert_eq!((e.rmse, e.alpha_mae, e.alpha_max), (0.0, 0.0, 0.0));
        assert!(e.flip.abs() < 1e-6);
    }

    #[test]
    fn known_differences() {
        let a = vec![[0.0, 0.0, 0.0, 0.0]; 64];
        let mut b = a.clone();
        b[0] = [1.0, 1.0, 1.0, 1.0];
        let e = compare(&a, &b, 8, 8).unwrap();
        assert!((e.rmse - (1.0f64 / 64.0).sqrt()).abs() < 1e-12);
        assert!((e.alpha_mae - 1.0 / 64.0).abs() < 1e-12);
        assert_eq!(e.alpha_max, 1.0);
        assert!(e.flip > 0.0);
        assert!(compare(&a, &b[..32], 8, 8).is_err());
    }
}
