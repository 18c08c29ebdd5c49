//! A side view of one tile as a PNG, to look at what was generated: the upper panel shows the
//! points in their colours as seen from the +v alley (far points drawn first), the lower panel
//! the same points coloured by truth label (ground brown, wood grey, leaf green, apples red,
//! distractors magenta, outliers black, shifted copy cyan).

use super::labels;
use super::scene::Scene;
use super::tile::TileResult;
use orchard_core::{Error, Result};
use orchard_plot::{Axes, Figure};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Renders the side view of `tile` to `png` (atomically).
pub fn side_view(sc: &Scene, tile: &TileResult, png: &Path, force: bool) -> Result<()> {
    orchard_plot::write_png(&SideView::new(sc, tile, png), png, force)
}

/// The side view of one tile: the points near its tree row, far ones first.
struct SideView<'a> {
    sc: &'a Scene,
    tile: &'a TileResult,
    png: &'a Path,
    /// Along-row range shown, metres.
    u: [f64; 2],
    /// Top of the height axis, metres above ground.
    zmax: f64,
    /// Indices of the points drawn, in drawing order.
    order: Vec<usize>,
}

impl<'a> SideView<'a> {
    fn new(sc: &'a Scene, tile: &'a TileResult, png: &'a Path) -> Self {
        let pts = &tile.points;
        let s = &tile.spec;
        let u0 = s.u_range[0].max(s.first_tree_u - 0.6);
        let u1 =
            (s.first_tree_u + (s.positions as f64 - 0.4) * sc.p.tree_spacing_m).min(s.u_range[1]);
        let mut order: Vec<usize> = (0..pts.len())
            .filter(|&i| {
                let dv = pts.v[i] - s.v_row;
                pts.u[i] >= u0 && pts.u[i] <= u1 && dv > -0.3 && dv < 2.0
            })
            .collect();
        order.sort_by(|&a, &b| pts.v[a].total_cmp(&pts.v[b]));
        SideView {
            sc,
            tile,
            png,
            u: [u0, u1],
            zmax: sc.p.canopy_top_m + 0.5,
            order,
        }
    }

    fn err(&self, e: impl std::fmt::Display) -> Error {
        Error::bad_input(self.png, format!("drawing preview: {e}"))
    }

    /// Panel `k`: 0 in the points' own colours, 1 in the truth labels' colours.
    fn draw_panel<DB: DrawingBackend>(
        &self,
        panel: &DrawingArea<DB, Shift>,
        k: usize,
    ) -> Result<()> {
        let err = |e| self.err(e);
        let (pts, s) = (&self.tile.points, &self.tile.spec);
        let title = if k == 0 {
            format!(
                "block {}-{}: side view from the alley, point colours",
                s.row + 1,
                s.block + 1
            )
        } else {
            "truth labels: apple red, leaf green, wood grey, ground brown, distractors magenta"
                .to_string()
        };
        let chart = Axes::new(&title, 18, "along row (m)", "height above ground (m)")
            .margin(8)
            .label_areas(30, 45)
            .build(panel, self.u[0]..self.u[1], -0.3..self.zmax)
            .map_err(err)?;
        let plot = chart.plotting_area();
        for &i in &self.order {
            let hz = pts.z[i] - self.sc.ground_z(pts.u[i], s.v_row);
            let c = if k == 0 {
                let c = pts.rgb[i];
                RGBColor((c[0] >> 8) as u8, (c[1] >> 8) as u8, (c[2] >> 8) as u8)
            } else {
                label_colour(pts.label[i])
            };
            plot.draw_pixel((pts.u[i], hz), &c).map_err(err)?;
        }
        Ok(())
    }
}

impl Figure for SideView<'_> {
    fn name(&self) -> String {
        format!("preview {}", self.png.display())
    }

    fn size(&self) -> (u32, u32) {
        (1400, 1000)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        for (k, panel) in root.split_evenly((2, 1)).iter().enumerate() {
            self.draw_panel(panel, k)?;
        }
        Ok(())
    }
}

fn label_colour(l: u32) -> RGBColor {
    if l & labels::SHIFTED_BIT != 0 {
        return RGBColor(0, 200, 220);
    }
    if l >= labels::APPLE_BASE {
        return RGBColor(220, 20, 30);
    }
    match l {
        labels::GROUND => RGBColor(150, 110, 60),
        labels::WOOD => RGBColor(110, 110, 110),
        labels::LEAF => RGBColor(60, 160, 60),
        labels::OUTLIER => RGBColor(0, 0, 0),
        _ => RGBColor(230, 0, 230),
    }
}
