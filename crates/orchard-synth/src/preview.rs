//! A side view of one tile as a PNG, to look at what was generated: the upper panel shows the
//! points in their colours as seen from the +v alley (far points drawn first), the lower panel
//! the same points coloured by truth label (ground brown, wood grey, leaf green, apples red,
//! distractors magenta, outliers black, shifted copy cyan).

use super::labels;
use super::scene::Scene;
use super::tile::TileResult;
use orchard_core::{Error, Result};
use orchard_io::atomic::AtomicFile;
use plotters::prelude::*;
use std::path::Path;

/// Renders the side view of `tile` to `png` (atomically).
pub fn side_view(sc: &Scene, tile: &TileResult, png: &Path, force: bool) -> Result<()> {
    // The temporary file keeps the `.png` extension, so plotters renders straight into it.
    let f = AtomicFile::create(png, force)?;
    let tmp = f.temp_path().to_path_buf();
    let err = |e: &dyn std::fmt::Display| Error::bad_input(png, format!("drawing preview: {e}"));
    let pts = &tile.points;
    let s = &tile.spec;
    let u0 = s.u_range[0].max(s.first_tree_u - 0.6);
    let u1 = (s.first_tree_u + (s.positions as f64 - 0.4) * sc.p.tree_spacing_m).min(s.u_range[1]);
    let zmax = sc.p.canopy_top_m + 0.5;
    let (w, h) = (1400u32, 1000u32);
    {
        let root = BitMapBackend::new(&tmp, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let panels = root.split_evenly((2, 1));
        let mut order: Vec<usize> = (0..pts.len())
            .filter(|&i| {
                let dv = pts.v[i] - s.v_row;
                pts.u[i] >= u0 && pts.u[i] <= u1 && dv > -0.3 && dv < 2.0
            })
            .collect();
        order.sort_by(|&a, &b| pts.v[a].total_cmp(&pts.v[b]));
        for (k, panel) in panels.iter().enumerate() {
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
            let mut chart = ChartBuilder::on(panel)
                .caption(title, ("sans-serif", 18))
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(45)
                .build_cartesian_2d(u0..u1, -0.3..zmax)
                .map_err(|e| err(&e))?;
            chart
                .configure_mesh()
                .x_desc("along row (m)")
                .y_desc("height above ground (m)")
                .draw()
                .map_err(|e| err(&e))?;
            let plot = chart.plotting_area();
            for &i in &order {
                let hz = pts.z[i] - sc.ground_z(pts.u[i], s.v_row);
                let c = if k == 0 {
                    let c = pts.rgb[i];
                    RGBColor((c[0] >> 8) as u8, (c[1] >> 8) as u8, (c[2] >> 8) as u8)
                } else {
                    label_colour(pts.label[i])
                };
                plot.draw_pixel((pts.u[i], hz), &c).map_err(|e| err(&e))?;
            }
        }
        root.present().map_err(|e| err(&e))?;
    }
    f.commit()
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
