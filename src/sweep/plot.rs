//! The sweep heatmap (`sweep.png` and `sweep.svg`, plotters), like Fig. 4 of Hobart et al.
//! 2025: the objective over the first two swept parameters (x: the first, y: the second), each
//! cell labelled with its value and the total apple count, the best cell outlined. With more than
//! two swept parameters a cell shows the best value over the others (the title says so); with
//! one parameter the map is a single row. Colours run from dark (worst) to yellow (best) whatever
//! the objective's direction; cells without a value are grey.

use super::grid::show;
use super::Swept;
use orchard_core::{Error, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Width and height of the heatmap in pixels.
pub const SIZE: (u32, u32) = (1100, 800);

/// Viridis at five stops (dark purple → yellow).
const RAMP: [(u8, u8, u8); 5] = [
    (68, 1, 84),
    (59, 82, 139),
    (33, 145, 140),
    (94, 201, 98),
    (253, 231, 37),
];

fn ramp(t: f64) -> RGBColor {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (RAMP.len() - 1) as f64;
    let i = (x.floor() as usize).min(RAMP.len() - 2);
    let f = x - i as f64;
    let (a, b) = (RAMP[i], RAMP[i + 1]);
    let mix = |p: u8, q: u8| (p as f64 + f * (q as f64 - p as f64)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// One cell of the heatmap: the best setting with these first two values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    /// Column (value index of the first parameter).
    pub x: usize,
    /// Row (value index of the second parameter; 0 with one parameter).
    pub y: usize,
    /// The setting shown.
    pub setting: usize,
    /// Its objective value.
    pub value: Option<f64>,
}

/// The cells of the heatmap, row-major.
pub fn cells(s: &Swept) -> (usize, usize, Vec<Cell>) {
    let params = &s.plan.grid.params;
    let nx = params.first().map(|p| p.values.len()).unwrap_or(1);
    let ny = params.get(1).map(|p| p.values.len()).unwrap_or(1);
    let rest: usize = params.iter().skip(2).map(|p| p.values.len()).product();
    let o = s.plan.objective;
    let mut out = Vec::with_capacity(nx * ny);
    for y in 0..ny {
        for x in 0..nx {
            // Settings are numbered first parameter slowest.
            let base = (x * ny + y) * rest;
            let ids: Vec<usize> = (base..base + rest).collect();
            let vals: Vec<Option<f64>> = ids.iter().map(|&i| s.results[i].objective).collect();
            let k = super::objective::best_index(o, &vals).unwrap_or(0);
            out.push(Cell {
                x,
                y,
                setting: ids[k],
                value: vals[k],
            });
        }
    }
    (nx, ny, out)
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, s: &Swept) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| Error::Numeric(format!("heatmap: {e}"));
    root.fill(&WHITE).map_err(err)?;
    let (map, legend) = root.split_horizontally(SIZE.0 - 170);
    let (nx, ny, cells) = cells(s);
    let params = &s.plan.grid.params;
    let o = s.plan.objective;
    let finite: Vec<f64> = cells
        .iter()
        .filter_map(|c| c.value)
        .filter(|v| v.is_finite())
        .collect();
    let lo = finite.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = finite.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let goodness = |v: f64| {
        let t = if hi > lo { (v - lo) / (hi - lo) } else { 1.0 };
        if o.higher_is_better() {
            t
        } else {
            1.0 - t
        }
    };
    let mut title = format!("{} vs {}", o.label(), reference_name(s));
    if params.len() > 2 {
        title.push_str(" (best over the other parameters)");
    }
    let xname = params.first().map(|p| p.name.clone()).unwrap_or_default();
    let yname = params.get(1).map(|p| p.name.clone()).unwrap_or_default();
    let xlabels: Vec<String> = params
        .first()
        .map(|p| p.values.iter().map(show).collect())
        .unwrap_or_default();
    let ylabels: Vec<String> = params
        .get(1)
        .map(|p| p.values.iter().map(show).collect())
        .unwrap_or_else(|| vec![String::new()]);
    let mut chart = ChartBuilder::on(&map)
        .caption(title, ("sans-serif", 22))
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(90)
        .build_cartesian_2d(0f64..nx as f64, 0f64..ny as f64)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(0)
        .y_labels(0)
        .x_desc(xname)
        .y_desc(yname)
        .axis_desc_style(("sans-serif", 18))
        .draw()
        .map_err(err)?;
    // Tick labels at the cell centres, drawn in pixels (plotters' automatic ticks would fall
    // between cells).
    let tick = |h: HPos, v: VPos| {
        ("sans-serif", 16)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(h, v))
    };
    for (i, l) in xlabels.iter().enumerate() {
        let (px, py) = chart.backend_coord(&(i as f64 + 0.5, 0.0));
        map.draw(&Text::new(
            l.clone(),
            (px, py + 8),
            tick(HPos::Center, VPos::Top),
        ))
        .map_err(err)?;
    }
    for (j, l) in ylabels.iter().enumerate() {
        let (px, py) = chart.backend_coord(&(0.0, j as f64 + 0.5));
        map.draw(&Text::new(
            l.clone(),
            (px - 8, py),
            tick(HPos::Right, VPos::Center),
        ))
        .map_err(err)?;
    }
    let seg = |i: usize| i as f64;
    for c in &cells {
        let fill = match c.value {
            Some(v) if v.is_finite() => ramp(goodness(v)),
            _ => RGBColor(200, 200, 200),
        };
        let corners = [(seg(c.x), seg(c.y)), (seg(c.x + 1), seg(c.y + 1))];
        chart
            .draw_series(std::iter::once(Rectangle::new(corners, fill.filled())))
            .map_err(err)?;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                corners,
                WHITE.stroke_width(1),
            )))
            .map_err(err)?;
        let dark = matches!(c.value, Some(v) if v.is_finite() && goodness(v) < 0.55);
        let colour = if dark { WHITE } else { BLACK };
        let value = match c.value {
            Some(v) if v.is_finite() => fmt_value(v),
            _ => "n/a".into(),
        };
        let r = &s.results[c.setting];
        let font = |size: u32| {
            ("sans-serif", size)
                .into_font()
                .color(&colour)
                .pos(Pos::new(HPos::Center, VPos::Center))
        };
        let centre = (c.x as f64 + 0.5, c.y as f64 + 0.5);
        chart
            .draw_series(std::iter::once(
                EmptyElement::at(centre)
                    + Text::new(value, (0, -10), font(22))
                    + Text::new(format!("{} apples", r.total_apples), (0, 16), font(14)),
            ))
            .map_err(err)?;
    }
    if let Some(b) = s.best {
        if let Some(c) = cells.iter().find(|c| c.setting == b) {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(seg(c.x), seg(c.y)), (seg(c.x + 1), seg(c.y + 1))],
                    RGBColor(220, 20, 60).stroke_width(5),
                )))
                .map_err(err)?;
        }
    }

    // Colour bar: best at the top.
    let (_, lh) = legend.dim_in_pixel();
    let (bx, by, bw, bh) = (30i32, 110i32, 36i32, (lh as i32 - 260).max(100));
    legend
        .draw(&Text::new(
            o.name().to_string(),
            (10, 60),
            ("sans-serif", 18).into_font(),
        ))
        .map_err(err)?;
    let steps = 100;
    for k in 0..steps {
        let t = (k as f64 + 0.5) / steps as f64;
        let yb = by + bh - ((k + 1) * bh) / steps;
        let yt = by + bh - (k * bh) / steps;
        legend
            .draw(&Rectangle::new([(bx, yb), (bx + bw, yt)], ramp(t).filled()))
            .map_err(err)?;
    }
    legend
        .draw(&Rectangle::new(
            [(bx, by), (bx + bw, by + bh)],
            BLACK.stroke_width(1),
        ))
        .map_err(err)?;
    if lo.is_finite() && hi.is_finite() {
        let (best, worst) = if o.higher_is_better() {
            (hi, lo)
        } else {
            (lo, hi)
        };
        for (v, y, what) in [(best, by, "best"), (worst, by + bh, "worst")] {
            legend
                .draw(&Text::new(
                    format!("{} {what}", fmt_value(v)),
                    (bx + bw + 8, y - 8),
                    ("sans-serif", 15).into_font(),
                ))
                .map_err(err)?;
        }
    }
    legend
        .draw(&Rectangle::new(
            [(bx, by + bh + 40), (bx + bw, by + bh + 64)],
            RGBColor(220, 20, 60).stroke_width(3),
        ))
        .map_err(err)?;
    legend
        .draw(&Text::new(
            "chosen",
            (bx + bw + 8, by + bh + 44),
            ("sans-serif", 15).into_font(),
        ))
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

fn fmt_value(v: f64) -> String {
    if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 10.0 {
        format!("{v:.1}")
    } else if v.abs() >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}

fn reference_name(s: &Swept) -> String {
    let name = s
        .plan
        .reference
        .path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "the reference".into());
    match s.plan.reference.kind {
        super::objective::ReferenceKind::Truth(_) => format!("the truth of {name}"),
        _ => name,
    }
}

/// Writes `sweep.png` and `sweep.svg` into the output folder, atomically.
pub fn write_heatmap(dir: &orchard_io::atomic::OutputDir, s: &Swept) -> Result<()> {
    let png = dir.file("sweep.png")?;
    {
        let root = BitMapBackend::new(png.temp_path(), SIZE).into_drawing_area();
        draw(root, s)?;
    }
    png.commit()?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        draw(root, s)?;
    }
    dir.write_with("sweep.svg", |w| w.write_all(svg.as_bytes()))?;
    Ok(())
}
