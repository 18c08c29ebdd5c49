//! A PNG of the map: map points (grey), the trajectory (blue), detected trees (green circles of
//! their fitted radius, with ids), row lines (orange) and the navigation line (red, dashed look
//! by segments). Axes in metres, equal scale.

use super::rows::RowLine;
use super::trees::Tree;
use super::Pose2;
use orchard_core::Result;
use orchard_plot::{draw_error, Axes, Extent, Figure, FONT};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Width of the map image, pixels (its height follows the map's aspect ratio).
const WIDTH: u32 = 1600;

/// Margin around the map's points and trajectory, metres.
const PAD_M: f64 = 1.0;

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
    let extent =
        Extent::of(map.iter().copied().chain(poses.iter().map(|p| [p.x, p.y]))).unwrap_or(Extent {
            lo: [-1.0, -1.0],
            hi: [1.0, 1.0],
        });
    let fig = MapFigure {
        path,
        map,
        poses,
        trees,
        rows,
        title,
        extent,
    };
    orchard_plot::write_png(&fig, path, force)
}

/// The map figure of one run.
struct MapFigure<'a> {
    path: &'a Path,
    map: &'a [[f64; 2]],
    poses: &'a [Pose2],
    trees: &'a [Tree],
    rows: &'a [RowLine],
    title: &'a str,
    /// The points' and poses' bounding box, unpadded.
    extent: Extent,
}

impl MapFigure<'_> {
    fn err(&self, e: impl std::fmt::Display) -> orchard_core::Error {
        draw_error(&self.name(), e)
    }
}

impl Figure for MapFigure<'_> {
    fn name(&self) -> String {
        format!("map {}", self.path.display())
    }

    fn size(&self) -> (u32, u32) {
        let e = &self.extent;
        let (w, h) = (e.width() + 2.0 * PAD_M, e.height() + 2.0 * PAD_M);
        let height = ((WIDTH as f64 * h / w).round() as u32).clamp(300, 1600) + 60;
        (WIDTH, height)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let err = |e| self.err(e);
        let e = self.extent.padded(PAD_M);
        let mut chart = Axes::new(self.title, 22, "x (m)", "y (m)")
            .margin(10)
            .label_areas(35, 45)
            .light_lines(WHITE.mix(0.0))
            .build(root, e.x(), e.y())
            .map_err(err)?;
        chart
            .draw_series(
                self.map
                    .iter()
                    .map(|p| Circle::new((p[0], p[1]), 1, RGBColor(120, 120, 120).filled())),
            )
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                self.poses.iter().map(|p| (p.x, p.y)),
                BLUE.stroke_width(2),
            ))
            .map_err(err)?;
        for r in self.rows {
            let style = if r.name == "centre" {
                RED.stroke_width(2)
            } else {
                RGBColor(255, 140, 0).stroke_width(2)
            };
            chart
                .draw_series(LineSeries::new(
                    vec![(r.start[0], r.start[1]), (r.end[0], r.end[1])],
                    style,
                ))
                .map_err(err)?;
        }
        for t in self.trees {
            let ring: Vec<(f64, f64)> = (0..=48)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 48.0;
                    (t.x + t.radius_m * a.cos(), t.y + t.radius_m * a.sin())
                })
                .collect();
            chart
                .draw_series(LineSeries::new(ring, GREEN.stroke_width(2)))
                .map_err(err)?;
            chart
                .draw_series(std::iter::once(Cross::new(
                    (t.x, t.y),
                    4,
                    GREEN.stroke_width(2),
                )))
                .map_err(err)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{}", t.id),
                    (t.x + 0.1, t.y + t.radius_m + 0.1),
                    (FONT, 14),
                )))
                .map_err(err)?;
        }
        Ok(())
    }
}
