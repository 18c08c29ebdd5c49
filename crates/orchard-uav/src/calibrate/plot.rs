//! The calibration scatter plot: harvest against estimate, one colour per cultivar (hollow
//! markers for excluded blocks), the 1:1 line, each group's fitted line with its 95 %
//! confidence band (shaded) and 95 % prediction band (dashed), and R², RMSE and LOOCV RMSE in
//! the legend. When a group's chosen model has covariates, the line drawn is its one-variable
//! base model (a multiple regression is no line in this plane); the chosen model's fitted values
//! are drawn as crosses and its figures are given in the legend too.
//!
//! Both axes share one range starting at 0, so the 1:1 line is the diagonal.

use super::model::{GroupModels, Model, Target};
use super::Outcome;
use orchard_core::{Error, Result};
use plotters::coord::Shift;
use plotters::prelude::*;

/// A rendered plot, in memory.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// PNG bytes.
    pub png: Vec<u8>,
    /// SVG text.
    pub svg: String,
}

/// Plot size in pixels.
pub const SIZE: (u32, u32) = (1100, 850);

const COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

fn plot_err(e: impl std::fmt::Display) -> Error {
    Error::Numeric(format!("cannot draw the calibration plot: {e}"))
}

/// Renders the plot of `target` as PNG and SVG.
pub fn render(outcome: &Outcome, target: Target) -> Result<Rendered> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        draw(&root, outcome, target)?;
        root.present().map_err(plot_err)?;
    }
    // The bitmap encoder picks the format from the file name, so render to a `.png` temp file.
    let tmp = tempfile::Builder::new()
        .prefix(".orchard-plot-")
        .suffix(".png")
        .tempfile()
        .map_err(|e| Error::io(std::env::temp_dir(), e))?;
    {
        let root = BitMapBackend::new(tmp.path(), SIZE).into_drawing_area();
        draw(&root, outcome, target)?;
        root.present().map_err(plot_err)?;
    }
    let png = std::fs::read(tmp.path()).map_err(|e| Error::io(tmp.path(), e))?;
    Ok(Rendered { png, svg })
}

/// The line to draw for a group: the chosen model if it is a one-variable one, else its base.
fn line_model(g: &GroupModels) -> Option<&Model> {
    let base = g.chosen.split('+').next().unwrap_or("origin");
    g.models.iter().find(|m| m.name == base)
}

fn equation(m: &Model) -> String {
    let c = &m.coefficients;
    match m.name.as_str() {
        "origin" => format!("y = {:.3}x", c[0]),
        "intercept" => format!(
            "y = {:.1} {} {:.3}x",
            c[0],
            if c[1] < 0.0 { "−" } else { "+" },
            c[1].abs()
        ),
        _ => m.name.clone(),
    }
}

/// (fitted, confidence half-width, prediction half-width) of a one-variable model at `x`.
fn bands(m: &Model, x: f64) -> Option<(f64, f64, f64)> {
    let row: Vec<f64> = match m.name.as_str() {
        "origin" => vec![x],
        "intercept" => vec![1.0, x],
        _ => return None,
    };
    let y: f64 = row.iter().zip(&m.coefficients).map(|(a, b)| a * b).sum();
    let mut q = 0.0;
    for i in 0..row.len() {
        for j in 0..row.len() {
            q += row[i] * m.xtx_inv[i][j] * row[j];
        }
    }
    let conf = m.t_quantile * (m.sigma2 * q.max(0.0)).sqrt();
    let pred = m.t_quantile * (m.sigma2 * (1.0 + q.max(0.0))).sqrt();
    Some((y, conf, pred))
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    outcome: &Outcome,
    target: Target,
) -> Result<()> {
    let tm = outcome
        .calibration
        .target(target)
        .ok_or_else(|| plot_err("no models for this target"))?;
    let unit = match target {
        Target::Mass => "kg",
        Target::Apples => "apples",
    };
    let pts: Vec<(f64, f64, Option<&str>, bool)> = outcome
        .pairs
        .iter()
        .filter_map(|r| {
            let (x, y) = super::fit::xy(&r.pair, target)?;
            Some((x, y, r.pair.cultivar.as_deref(), r.pair.excluded.is_some()))
        })
        .collect();
    let mut cultivars: Vec<String> = pts
        .iter()
        .map(|p| p.2.unwrap_or("unknown").to_string())
        .collect();
    cultivars.sort();
    cultivars.dedup();
    let colour_of = |c: Option<&str>| {
        let name = c.unwrap_or("unknown");
        let i = cultivars.iter().position(|k| k == name).unwrap_or(0);
        COLOURS[i % COLOURS.len()]
    };
    let max = pts
        .iter()
        .flat_map(|p| [p.0, p.1])
        .fold(0.0_f64, f64::max)
        .max(1e-9)
        * 1.08;

    // The legend goes in the empty corner: lower right when most blocks lie above the 1:1
    // line (the camera misses fruit), upper left otherwise.
    let above = pts.iter().filter(|p| p.1 > p.0).count();
    let legend_position = if 2 * above >= pts.len() {
        SeriesLabelPosition::LowerRight
    } else {
        SeriesLabelPosition::UpperLeft
    };
    root.fill(&WHITE).map_err(plot_err)?;
    let what = match target {
        Target::Mass => "Block mass",
        Target::Apples => "Apples per block",
    };
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!(
                "{what}: harvest vs estimate ({} blocks used)",
                outcome.calibration.settings.pairs_used
            ),
            ("sans-serif", 26),
        )
        .margin(20)
        .x_label_area_size(55)
        .y_label_area_size(75)
        .build_cartesian_2d(0.0..max, 0.0..max)
        .map_err(plot_err)?;
    let fmt_tick = move |v: &f64| {
        if max >= 20.0 {
            format!("{v:.0}")
        } else {
            format!("{v:.1}")
        }
    };
    chart
        .configure_mesh()
        .x_label_formatter(&fmt_tick)
        .y_label_formatter(&fmt_tick)
        .x_desc(format!("estimate ({unit})"))
        .y_desc(format!("harvest ({unit})"))
        .label_style(("sans-serif", 17))
        .axis_desc_style(("sans-serif", 20))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(plot_err)?;

    // 1:1 line.
    chart
        .draw_series(DashedLineSeries::new(
            vec![(0.0, 0.0), (max, max)],
            8,
            6,
            ShapeStyle::from(&RGBColor(120, 120, 120)).stroke_width(2),
        ))
        .map_err(plot_err)?
        .label("1:1")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RGBColor(120, 120, 120)));

    // Fit lines and bands per group.
    let by_cultivar = tm.groups.len() > 1;
    let steps = 100;
    for g in &tm.groups {
        let Some(m) = line_model(g) else { continue };
        // With per-cultivar models the pooled line is drawn only when some block uses it.
        if by_cultivar && g.group == "all" && !outcome.pairs.iter().any(|r| r.group == "all") {
            continue;
        }
        let colour = if g.group == "all" {
            BLACK
        } else {
            colour_of(Some(&g.group))
        };
        let xs: Vec<f64> = (0..=steps).map(|i| max * i as f64 / steps as f64).collect();
        let b: Vec<(f64, f64, f64, f64)> = xs
            .iter()
            .filter_map(|&x| bands(m, x).map(|(y, c, p)| (x, y, c, p)))
            .collect();
        // Keep everything inside the plotting area: the band is clamped to it, lines are cut
        // where they leave it (they are straight or smooth, so the kept part is one piece).
        let inside = |y: f64| (0.0..=max).contains(&y);
        let clamp = |y: f64| y.clamp(0.0, max);
        let mut poly: Vec<(f64, f64)> = b.iter().map(|&(x, y, c, _)| (x, clamp(y + c))).collect();
        poly.extend(b.iter().rev().map(|&(x, y, c, _)| (x, clamp(y - c))));
        let fill_alpha = if by_cultivar { 0.10 } else { 0.18 };
        chart
            .draw_series(std::iter::once(Polygon::new(
                poly,
                colour.mix(fill_alpha).filled(),
            )))
            .map_err(plot_err)?;
        for sign in [1.0, -1.0] {
            let s = chart
                .draw_series(DashedLineSeries::new(
                    b.iter()
                        .map(|&(x, y, _, p)| (x, y + sign * p))
                        .filter(|&(_, y)| inside(y))
                        .collect::<Vec<_>>(),
                    5,
                    5,
                    ShapeStyle::from(&colour.mix(0.6)).stroke_width(1),
                ))
                .map_err(plot_err)?;
            if sign > 0.0 && g.group == tm.groups[0].group {
                s.label("95 % prediction band (dashed); shaded: 95 % confidence band")
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.mix(0.6))
                    });
            }
        }
        let mut label = format!(
            "{}{}: R² {:.2}, RMSE {:.1} {unit}, LOOCV RMSE {}",
            if by_cultivar {
                format!("{}: ", g.group)
            } else {
                String::new()
            },
            equation(m),
            m.metrics.r2,
            m.metrics.rmse,
            m.metrics
                .loocv_rmse
                .map(|v| format!("{v:.1} {unit}"))
                .unwrap_or_else(|| "undefined".into()),
        );
        let chosen_label = g.chosen_model().ok().filter(|c| c.name != m.name).map(|c| {
            format!(
                "{}chosen {} ({}): R² {:.2}, RMSE {:.1} {unit}, LOOCV RMSE {}",
                if by_cultivar {
                    format!("{}: ", g.group)
                } else {
                    String::new()
                },
                c.name,
                c.terms.join(" + "),
                c.metrics.r2,
                c.metrics.rmse,
                c.metrics
                    .loocv_rmse
                    .map(|v| format!("{v:.1} {unit}"))
                    .unwrap_or_else(|| "undefined".into())
            )
        });
        if chosen_label.is_some() {
            label.push_str(" (line drawn)");
        }
        chart
            .draw_series(LineSeries::new(
                b.iter()
                    .map(|&(x, y, _, _)| (x, y))
                    .filter(|&(_, y)| inside(y)),
                colour.stroke_width(3),
            ))
            .map_err(plot_err)?
            .label(label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
        if let Some(l) = chosen_label {
            // The chosen multiple regression's fitted values, as crosses at each block's estimate.
            let crosses: Vec<(f64, f64)> = outcome
                .pairs
                .iter()
                .filter(|r| r.group == g.group && r.pair.excluded.is_none())
                .filter_map(|r| {
                    let (x, _) = super::fit::xy(&r.pair, target)?;
                    let f = match target {
                        Target::Mass => Some(r.mass.fitted),
                        Target::Apples => r.apples.map(|a| a.fitted),
                    }?;
                    inside(f).then_some((x, f))
                })
                .collect();
            chart
                .draw_series(
                    crosses
                        .into_iter()
                        .map(|c| Cross::new(c, 5, colour.stroke_width(2))),
                )
                .map_err(plot_err)?
                .label(l)
                .legend(move |(x, y)| Cross::new((x + 10, y), 5, colour.stroke_width(2)));
        }
    }

    // Points, one series per cultivar so each gets a legend entry.
    for c in &cultivars {
        let colour = colour_of(Some(c));
        let mine: Vec<_> = pts
            .iter()
            .filter(|p| p.2.unwrap_or("unknown") == c)
            .collect();
        chart
            .draw_series(
                mine.iter()
                    .filter(|p| !p.3)
                    .map(|p| Circle::new((p.0, p.1), 6, colour.filled())),
            )
            .map_err(plot_err)?
            .label(c.clone())
            .legend(move |(x, y)| Circle::new((x + 10, y), 6, colour.filled()));
        chart
            .draw_series(
                mine.iter()
                    .filter(|p| p.3)
                    .map(|p| Circle::new((p.0, p.1), 6, colour.stroke_width(2))),
            )
            .map_err(plot_err)?;
    }
    if pts.iter().any(|p| p.3) {
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(plot_err)?
            .label("excluded block (hollow)")
            .legend(|(x, y)| Circle::new((x + 10, y), 6, BLACK.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(legend_position)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .label_font(("sans-serif", 16))
        .draw()
        .map_err(plot_err)?;
    Ok(())
}
