//! The pinhole camera every renderer shares (DESIGN "Three renderers, one camera"): pixel centres
//! at +0.5, row 0 at the top, +x right and +y up on screen.

use crate::error::Error;
use crate::error::Result;
use glam::DVec3;

#[derive(Clone, Copy, Debug, PartialEq)]
/// A pinhole camera (DESIGN "Three renderers, one camera").
pub struct Camera {
    /// Position.
    pub eye: DVec3,
    /// The point looked at.
    pub target: DVec3,
    /// Up direction (need not be orthogonal to the view).
    pub up: DVec3,
    /// Vertical field of view, degrees.
    pub fov_y: f64,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

/// Orthonormal camera frame: right, up, forward.
pub struct Frame {
    /// Unit vector to the right on screen.
    pub right: DVec3,
    /// Unit vector up on screen.
    pub up: DVec3,
    /// Unit view direction.
    pub fwd: DVec3,
    /// tan(fov_y / 2)
    pub tan_half: f64,
}

impl Camera {
    /// The default view of a bounding box: from c + d·r/sin(fov/2), d = normalize(0.35, 0.25, 1)
    /// with +y up, or normalize(0.35, −1, 0.25) with +z up.
    pub fn default_for(
        lo: [f64; 3],
        hi: [f64; 3],
        z_up: bool,
        fov_y: f64,
        width: u32,
        height: u32,
    ) -> Self {
        let (lo, hi) = (DVec3::from(lo), DVec3::from(hi));
        let c = (lo + hi) * 0.5;
        let r = ((hi - lo) * 0.5).length().max(1e-12);
        let (d, up) = if z_up {
            (DVec3::new(0.35, -1.0, 0.25).normalize(), DVec3::Z)
        } else {
            (DVec3::new(0.35, 0.25, 1.0).normalize(), DVec3::Y)
        };
        let dist = r / (fov_y.to_radians() / 2.0).sin();
        Self {
            eye: c + d * dist,
            target: c,
            up,
            fov_y,
            width,
            height,
        }
    }

    /// Checks size, field of view and the vectors; each failure is its own `Error` variant.
    pub fn validate(&self) -> Result<()> {
        if self.width == 0 || self.height == 0 || self.width > 16384 || self.height > 16384 {
            return Err(Error::ImageSize {
                width: self.width,
                height: self.height,
                max: 16384,
            });
        }
        if !(self.fov_y > 0.0 && self.fov_y < 180.0) {
            return Err(Error::FieldOfView(self.fov_y));
        }
        let v = [self.eye, self.target, self.up];
        if v.iter().any(|x| !x.is_finite()) {
            crate::bail_input!("camera vectors must be finite");
        }
        let fwd = self.target - self.eye;
        if fwd.length() == 0.0 {
            return Err(Error::EyeAtTarget);
        }
        if fwd.normalize().cross(self.up.normalize_or_zero()).length() < 1e-9 {
            return Err(Error::UpParallel);
        }
        Ok(())
    }

    /// The orthonormal camera frame.
    pub fn frame(&self) -> Frame {
        let fwd = (self.target - self.eye).normalize();
        let right = fwd.cross(self.up).normalize();
        let up = right.cross(fwd);
        Frame {
            right,
            up,
            fwd,
            tan_half: (self.fov_y.to_radians() / 2.0).tan(),
        }
    }

    /// Unit direction through the point (px, py) of the image (pixel centres at +0.5).
    pub fn ray_dir(&self, px: f64, py: f64) -> DVec3 {
        let f = self.frame();
        let aspect = self.width as f64 / self.height as f64;
        let x = (2.0 * px / self.width as f64 - 1.0) * f.tan_half * aspect;
        let y = (1.0 - 2.0 * py / self.height as f64) * f.tan_half;
        (f.fwd + f.right * x + f.up * y).normalize()
    }

    /// Cone width per unit distance: the angle one pixel subtends.
    pub fn pixel_angle(&self) -> f64 {
        2.0 * (self.fov_y.to_radians() / 2.0).tan() / self.height as f64
    }
}

/// Parses "X,Y,Z" (negative numbers allowed).
pub fn parse_vec3(s: &str) -> Result<DVec3, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("'{s}': {e}"))?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        return Err(format!("'{s}': expected three finite numbers X,Y,Z"));
    }
    Ok(DVec3::new(v[0], v[1], v[2]))
}

/// Parses "WxH".
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    parse_u32_pair(s, &['x', 'X'], "WxH")
}

/// Parses "X,Y": a pixel's column and row.
pub fn parse_pixel(s: &str) -> Result<(u32, u32), String> {
    parse_u32_pair(s, &[','], "X,Y")
}

/// Two u32 split by one of `sep`; `form` names the expected shape in the error.
fn parse_u32_pair(s: &str, sep: &[char], form: &str) -> Result<(u32, u32), String> {
    let (a, b) = s
        .split_once(sep)
        .ok_or_else(|| format!("'{s}': expected {form}"))?;
    let a = a.trim().parse::<u32>().map_err(|e| format!("'{s}': {e}"))?;
    let b = b.trim().parse::<u32>().map_err(|e| format!("'{s}': {e}"))?;
    Ok((a, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_pixel_looks_at_the_target_and_row_0_is_up() {
        let c = Camera {
            eye: DVec3::new(0.0, 0.0, 3.0),
            target: DVec3::ZERO,
            up: DVec3::Y,
            fov_y: 90.0,
            width: 2,
            height: 2,
        };
        let d = c.ray_dir(1.0, 1.0);
        assert!((d - DVec3::new(0.0, 0.0, -1.0)).length() < 1e-12);
        let top_left = c.ray_dir(0.5, 0.5);
        assert!(top_left.y > 0.0 && top_left.x < 0.0);
        assert!(parse_vec3("-1,2,3.5").unwrap() == DVec3::new(-1.0, 2.0, 3.5));
        assert!(parse_vec3("1,2").is_err() && parse_size("0x0").unwrap() == (0, 0));
        let bad = Camera { fov_y: 180.0, ..c };
        assert!(bad.validate().is_err());
    }
}
