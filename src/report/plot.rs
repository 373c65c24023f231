//! `speed_error.png`: GPU time (log) against mean FLIP, one panel per scene and camera, one
//! curve per method (cone over LOD bias, cone over forced levels, raster over samples) and the
//! ablations as labelled points. Fonts come from egui's bundled set, so no system fonts are read.

use crate::error::Result;
use crate::report::row::Row;
use anyhow::anyhow;
use plotters::prelude::*;
use std::path::Path;

fn font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            epaint_default_fonts::UBUNTU_LIGHT,
        );
    });
}

/// The time-vs-error plot of the report, one curve per method.
pub fn speed_error(path: &Path, rows: &[Row]) -> Result<()> {
    font();
    let mut keys: Vec<(String, String)> = Vec::new();
    for r in rows {
        let k = (r.scene.clone(), r.camera.clone());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    let cols = keys.len().clamp(1, 3);
    let nrows = keys.len().div_ceil(cols).max(1);
    let (w, h) = (520 * cols as u32, 400 * nrows as u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    let e = |e: &dyn std::fmt::Display| anyhow!("drawing {}: {e}", path.display());
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let panels = root.split_evenly((nrows, cols));
        for (panel, (scene, camera)) in panels.iter().zip(&keys) {
            let sel: Vec<&Row> = rows
                .iter()
                .filter(|r| &r.scene == scene && &r.camera == camera && r.gpu_ms.is_finite())
                .collect();
            if sel.is_empty() {
                continue;
            }
            let tmin = sel
                .iter()
                .map(|r| r.gpu_ms)
                .fold(f64::INFINITY, f64::min)
                .max(1e-3);
            let tmax = sel
                .iter()
                .map(|r| r.gpu_ms)
                .fold(0.0, f64::max)
                .max(tmin * 2.0);
            let fmax = sel.iter().map(|r| r.err.flip).fold(0.0, f64::max).max(1e-3);
            let mut chart = ChartBuilder::on(panel)
                .caption(format!("{scene} / {camera}"), ("sans-serif", 20))
                .margin(10)
                .x_label_area_size(36)
                .y_label_area_size(56)
                .build_cartesian_2d((tmin * 0.7).log10()..(tmax * 1.4).log10(), 0.0..fmax * 1.15)
                .map_err(|x| e(&x))?;
            chart
                .configure_mesh()
                .x_desc("GPU ms (log scale)")
                .x_labels(8)
                .x_label_formatter(&|x| {
                    let ms = 10f64.powf(*x);
                    if ms < 10.0 {
                        format!("{ms:.1}")
                    } else {
                        format!("{ms:.0}")
                    }
                })
                .y_desc("mean FLIP vs reference")
                .label_style(("sans-serif", 13))
                .draw()
                .map_err(|x| e(&x))?;
            for (family, label, color) in [
                ("cone", "cone, LOD bias -1..+2", RED),
                ("cone forced", "cone, forced level 0..4", MAGENTA),
                ("raster", "raster, 1..64 spp", BLUE),
            ] {
                let mut pts: Vec<(f64, f64)> = sel
                    .iter()
                    .filter(|r| r.method == family)
                    .map(|r| (r.gpu_ms.log10(), r.err.flip))
                    .collect();
                if pts.is_empty() {
                    continue;
                }
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                chart
                    .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                    .map_err(|x| e(&x))?
                    .label(label)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                    });
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
                    .map_err(|x| e(&x))?;
            }
            let green = RGBColor(0, 140, 60);
            chart
                .draw_series(sel.iter().filter(|r| r.method == "cone ablation").map(|r| {
                    EmptyElement::at((r.gpu_ms.log10(), r.err.flip))
                        + TriangleMarker::new((0, 0), 5, green.filled())
                        + Text::new(r.variant.clone(), (7, -4), ("sans-serif", 12))
                }))
                .map_err(|x| e(&x))?
                .label("cone ablations")
                .legend(move |(x, y)| TriangleMarker::new((x + 9, y), 5, green.filled()));
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .label_font(("sans-serif", 13))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()
                .map_err(|x| e(&x))?;
        }
        root.present().map_err(|x| e(&x))?;
    }
    let img = image::RgbImage::from_raw(w, h, buf).ok_or_else(|| anyhow!("plot buffer size"))?;
    let mut png = std::io::Cursor::new(Vec::new());
    img.write_to(&mut png, image::ImageFormat::Png)
        .map_err(|x| e(&x))?;
    crate::output::write_atomic(path, &png.into_inner())
}
