//! A PNG of the map: map points (grey), the trajectory (blue), detected trees (green circles of
//! their fitted radius, with ids), row lines (orange) and the navigation line (red, dashed look
//! by segments). Axes in metres, equal scale.

use super::rows::RowLine;
use super::trees::Tree;
use super::Pose2;
use orchard_core::{Error, Result};
use plotters::prelude::*;
use std::path::Path;

/// Draws the map PNG to `path` (written atomically, refusing to overwrite without `force`).
pub fn draw_map(
    path: &Path,
    force: bool,
    map: &[[f64; 2]],
    poses: &[Pose2],
    trees: &[Tree],
    rows: &[RowLine],
    title: &str,
) -> Result<()> {
    let png = orchard_io::atomic::AtomicFile::create(path, force)?;
    draw(png.temp_path(), map, poses, trees, rows, title)
        .map_err(|e| Error::Numeric(format!("{}: cannot draw the map: {e}", path.display())))?;
    png.commit()?;
    Ok(())
}

fn draw(
    path: &Path,
    map: &[[f64; 2]],
    poses: &[Pose2],
    trees: &[Tree],
    rows: &[RowLine],
    title: &str,
) -> std::result::Result<(), Box<dyn std::error::Error>> {
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for p in map.iter().copied().chain(poses.iter().map(|p| [p.x, p.y])) {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        y0 = y0.min(p[1]);
        y1 = y1.max(p[1]);
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (-1.0, 1.0, -1.0, 1.0);
    }
    let pad = 1.0;
    let (w, h) = ((x1 - x0) + 2.0 * pad, (y1 - y0) + 2.0 * pad);
    let px_w = 1600u32;
    let px_h = ((px_w as f64 * h / w).round() as u32).clamp(300, 1600) + 60;
    let root = BitMapBackend::new(path, (px_w, px_h)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d((x0 - pad)..(x1 + pad), (y0 - pad)..(y1 + pad))?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    chart.draw_series(
        map.iter()
            .map(|p| Circle::new((p[0], p[1]), 1, RGBColor(120, 120, 120).filled())),
    )?;
    chart.draw_series(LineSeries::new(
        poses.iter().map(|p| (p.x, p.y)),
        BLUE.stroke_width(2),
    ))?;
    for r in rows {
        let style = if r.name == "centre" {
            RED.stroke_width(2)
        } else {
            RGBColor(255, 140, 0).stroke_width(2)
        };
        chart.draw_series(LineSeries::new(
            vec![(r.start[0], r.start[1]), (r.end[0], r.end[1])],
            style,
        ))?;
    }
    for t in trees {
        let ring: Vec<(f64, f64)> = (0..=48)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 48.0;
                (t.x + t.radius_m * a.cos(), t.y + t.radius_m * a.sin())
            })
            .collect();
        chart.draw_series(LineSeries::new(ring, GREEN.stroke_width(2)))?;
        chart.draw_series(std::iter::once(Cross::new(
            (t.x, t.y),
            4,
            GREEN.stroke_width(2),
        )))?;
        chart.draw_series(std::iter::once(Text::new(
            format!("{}", t.id),
            (t.x + 0.1, t.y + t.radius_m + 0.1),
            ("sans-serif", 14),
        )))?;
    }
    root.present()?;
    Ok(())
}
