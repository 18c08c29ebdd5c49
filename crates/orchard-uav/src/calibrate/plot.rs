//! The calibration scatter plot: harvest against estimate, one colour per cultivar (hollow
//! markers for excluded blocks), the 1:1 line, each group's fitted line with its 95 %
//! confidence band (shaded) and 95 % prediction band (dashed), and R², RMSE and LOOCV RMSE in
//! the legend. When a group's chosen model has covariates, the line drawn is its one-variable
//! base model (a multiple regression is no line in this plane); the chosen model's fitted values
//! are drawn as crosses and its figures are given in the legend too.
//!
//! Both axes share one range starting at 0, so the 1:1 line is the diagonal.

use super::model::{GroupModels, Model, Target, TargetModels};
use super::stats::Metrics;
use super::Outcome;
use orchard_core::{Error, Result};
use orchard_plot::axes::Chart;
pub use orchard_plot::Rendered;
use orchard_plot::{draw_error, Axes, Figure, FONT};
use plotters::coord::Shift;
use plotters::prelude::*;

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

/// The colour of the 1:1 line.
const ONE_TO_ONE: RGBColor = RGBColor(120, 120, 120);

/// Points along each fitted line and its bands.
const LINE_STEPS: usize = 100;

fn plot_err(e: impl std::fmt::Display) -> Error {
    draw_error("calibration plot", e)
}

/// Renders the plot of `target` as PNG and SVG.
pub fn render(outcome: &Outcome, target: Target) -> Result<Rendered> {
    orchard_plot::render(&CalibrationPlot::new(outcome, target)?)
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

/// One block in the plane: estimate `x`, harvest `y`.
struct Point<'a> {
    x: f64,
    y: f64,
    cultivar: Option<&'a str>,
    excluded: bool,
}

/// The plot of one target, with what every part of it needs.
struct CalibrationPlot<'a> {
    outcome: &'a Outcome,
    target: Target,
    models: &'a TargetModels,
    points: Vec<Point<'a>>,
    /// Cultivar names, sorted; a point without one is `unknown`.
    cultivars: Vec<String>,
    /// The upper end of both axes.
    max: f64,
}

impl<'a> CalibrationPlot<'a> {
    fn new(outcome: &'a Outcome, target: Target) -> Result<Self> {
        let models = outcome
            .calibration
            .target(target)
            .ok_or_else(|| plot_err("no models for this target"))?;
        let points: Vec<Point> = outcome
            .pairs
            .iter()
            .filter_map(|r| {
                let (x, y) = super::fit::xy(&r.pair, target)?;
                Some(Point {
                    x,
                    y,
                    cultivar: r.pair.cultivar.as_deref(),
                    excluded: r.pair.excluded.is_some(),
                })
            })
            .collect();
        let mut cultivars: Vec<String> = points
            .iter()
            .map(|p| p.cultivar.unwrap_or("unknown").to_string())
            .collect();
        cultivars.sort();
        cultivars.dedup();
        let max = points
            .iter()
            .flat_map(|p| [p.x, p.y])
            .fold(0.0_f64, f64::max)
            .max(1e-9)
            * 1.08;
        Ok(CalibrationPlot {
            outcome,
            target,
            models,
            points,
            cultivars,
            max,
        })
    }

    fn unit(&self) -> &'static str {
        match self.target {
            Target::Mass => "kg",
            Target::Apples => "apples",
        }
    }

    fn colour_of(&self, cultivar: Option<&str>) -> RGBColor {
        let name = cultivar.unwrap_or("unknown");
        let i = self.cultivars.iter().position(|k| k == name).unwrap_or(0);
        COLOURS[i % COLOURS.len()]
    }

    /// With per-cultivar models, each group's name leads its legend entries.
    fn by_cultivar(&self) -> bool {
        self.models.groups.len() > 1
    }

    /// The legend goes in the empty corner: lower right when most blocks lie above the 1:1
    /// line (the camera misses fruit), upper left otherwise.
    fn legend_position(&self) -> SeriesLabelPosition {
        let above = self.points.iter().filter(|p| p.y > p.x).count();
        if 2 * above >= self.points.len() {
            SeriesLabelPosition::LowerRight
        } else {
            SeriesLabelPosition::UpperLeft
        }
    }

    /// A model's legend figures: "R² …, RMSE … unit, LOOCV RMSE …".
    fn figures(&self, m: &Metrics) -> String {
        let unit = self.unit();
        format!(
            "R² {:.2}, RMSE {:.1} {unit}, LOOCV RMSE {}",
            m.r2,
            m.rmse,
            m.loocv_rmse
                .map(|v| format!("{v:.1} {unit}"))
                .unwrap_or_else(|| "undefined".into()),
        )
    }

    /// The legend entries of group `g` drawn with line model `m`: the line's, and the chosen
    /// model's when that is another (a multiple regression).
    fn group_labels(&self, g: &GroupModels, m: &Model) -> (String, Option<String>) {
        let group = if self.by_cultivar() {
            format!("{}: ", g.group)
        } else {
            String::new()
        };
        let mut line = format!("{group}{}: {}", equation(m), self.figures(&m.metrics));
        let chosen = g.chosen_model().ok().filter(|c| c.name != m.name).map(|c| {
            format!(
                "{group}chosen {} ({}): {}",
                c.name,
                c.terms.join(" + "),
                self.figures(&c.metrics)
            )
        });
        if chosen.is_some() {
            line.push_str(" (line drawn)");
        }
        (line, chosen)
    }

    fn inside(&self, y: f64) -> bool {
        (0.0..=self.max).contains(&y)
    }

    /// The 1:1 line, dashed grey.
    fn draw_one_to_one<DB: DrawingBackend>(&self, chart: &mut Chart<DB>) -> Result<()> {
        chart
            .draw_series(DashedLineSeries::new(
                vec![(0.0, 0.0), (self.max, self.max)],
                8,
                6,
                ShapeStyle::from(&ONE_TO_ONE).stroke_width(2),
            ))
            .map_err(plot_err)?
            .label("1:1")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], ONE_TO_ONE));
        Ok(())
    }

    /// Group `g`'s fitted line (model `m`), its confidence band (shaded) and prediction band
    /// (dashed), and the chosen model's fitted values as crosses when it is not `m`.
    fn draw_group<DB: DrawingBackend>(
        &self,
        chart: &mut Chart<DB>,
        g: &GroupModels,
        m: &Model,
    ) -> Result<()> {
        let colour = if g.group == "all" {
            BLACK
        } else {
            self.colour_of(Some(&g.group))
        };
        let max = self.max;
        let b: Vec<(f64, f64, f64, f64)> = (0..=LINE_STEPS)
            .map(|i| max * i as f64 / LINE_STEPS as f64)
            .filter_map(|x| bands(m, x).map(|(y, c, p)| (x, y, c, p)))
            .collect();
        let first = g.group == self.models.groups[0].group;
        self.draw_bands(chart, &b, colour, first)?;
        let (label, chosen_label) = self.group_labels(g, m);
        // Lines are cut where they leave the plotting area (they are straight or smooth, so
        // the kept part is one piece).
        chart
            .draw_series(LineSeries::new(
                b.iter()
                    .map(|&(x, y, _, _)| (x, y))
                    .filter(|&(_, y)| self.inside(y)),
                colour.stroke_width(3),
            ))
            .map_err(plot_err)?
            .label(label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
        if let Some(l) = chosen_label {
            self.draw_chosen_fits(chart, g, colour, l)?;
        }
        Ok(())
    }

    /// The confidence band (clamped to the plotting area) and the prediction band's two
    /// dashed lines of the samples `b` = (x, fitted, confidence, prediction half-widths); the
    /// `first` group's upper line carries the bands' legend entry.
    fn draw_bands<DB: DrawingBackend>(
        &self,
        chart: &mut Chart<DB>,
        b: &[(f64, f64, f64, f64)],
        colour: RGBColor,
        first: bool,
    ) -> Result<()> {
        let clamp = |y: f64| y.clamp(0.0, self.max);
        let mut poly: Vec<(f64, f64)> = b.iter().map(|&(x, y, c, _)| (x, clamp(y + c))).collect();
        poly.extend(b.iter().rev().map(|&(x, y, c, _)| (x, clamp(y - c))));
        let fill_alpha = if self.by_cultivar() { 0.10 } else { 0.18 };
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
                        .filter(|&(_, y)| self.inside(y))
                        .collect::<Vec<_>>(),
                    5,
                    5,
                    ShapeStyle::from(&colour.mix(0.6)).stroke_width(1),
                ))
                .map_err(plot_err)?;
            if sign > 0.0 && first {
                s.label("95 % prediction band (dashed); shaded: 95 % confidence band")
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.mix(0.6))
                    });
            }
        }
        Ok(())
    }

    /// The chosen multiple regression's fitted values of group `g`, as crosses at each
    /// block's estimate, with the legend entry `label`.
    fn draw_chosen_fits<DB: DrawingBackend>(
        &self,
        chart: &mut Chart<DB>,
        g: &GroupModels,
        colour: RGBColor,
        label: String,
    ) -> Result<()> {
        let crosses: Vec<(f64, f64)> = self
            .outcome
            .pairs
            .iter()
            .filter(|r| r.group == g.group && r.pair.excluded.is_none())
            .filter_map(|r| {
                let (x, _) = super::fit::xy(&r.pair, self.target)?;
                let f = match self.target {
                    Target::Mass => Some(r.mass.fitted),
                    Target::Apples => r.apples.map(|a| a.fitted),
                }?;
                self.inside(f).then_some((x, f))
            })
            .collect();
        chart
            .draw_series(
                crosses
                    .into_iter()
                    .map(|c| Cross::new(c, 5, colour.stroke_width(2))),
            )
            .map_err(plot_err)?
            .label(label)
            .legend(move |(x, y)| Cross::new((x + 10, y), 5, colour.stroke_width(2)));
        Ok(())
    }

    /// The blocks, one series per cultivar so each gets a legend entry; excluded ones hollow.
    fn draw_points<DB: DrawingBackend>(&self, chart: &mut Chart<DB>) -> Result<()> {
        for c in &self.cultivars {
            let colour = self.colour_of(Some(c));
            let mine: Vec<&Point> = self
                .points
                .iter()
                .filter(|p| p.cultivar.unwrap_or("unknown") == c)
                .collect();
            chart
                .draw_series(
                    mine.iter()
                        .filter(|p| !p.excluded)
                        .map(|p| Circle::new((p.x, p.y), 6, colour.filled())),
                )
                .map_err(plot_err)?
                .label(c.clone())
                .legend(move |(x, y)| Circle::new((x + 10, y), 6, colour.filled()));
            chart
                .draw_series(
                    mine.iter()
                        .filter(|p| p.excluded)
                        .map(|p| Circle::new((p.x, p.y), 6, colour.stroke_width(2))),
                )
                .map_err(plot_err)?;
        }
        if self.points.iter().any(|p| p.excluded) {
            chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                .map_err(plot_err)?
                .label("excluded block (hollow)")
                .legend(|(x, y)| Circle::new((x + 10, y), 6, BLACK.stroke_width(2)));
        }
        Ok(())
    }
}

impl Figure for CalibrationPlot<'_> {
    fn name(&self) -> String {
        "calibration plot".into()
    }

    fn size(&self) -> (u32, u32) {
        SIZE
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let what = match self.target {
            Target::Mass => "Block mass",
            Target::Apples => "Apples per block",
        };
        let title = format!(
            "{what}: harvest vs estimate ({} blocks used)",
            self.outcome.calibration.settings.pairs_used
        );
        let max = self.max;
        let ticks = move |v: &f64| {
            if max >= 20.0 {
                format!("{v:.0}")
            } else {
                format!("{v:.1}")
            }
        };
        let (x_desc, y_desc) = (
            format!("estimate ({})", self.unit()),
            format!("harvest ({})", self.unit()),
        );
        let mut chart = Axes::new(&title, 26, &x_desc, &y_desc)
            .margin(20)
            .label_areas(55, 75)
            .tick_format(&ticks)
            .label_size(17)
            .desc_size(20)
            .light_lines(RGBColor(235, 235, 235))
            .build(root, 0.0..max, 0.0..max)
            .map_err(plot_err)?;
        self.draw_one_to_one(&mut chart)?;
        for g in &self.models.groups {
            let Some(m) = line_model(g) else { continue };
            // With per-cultivar models the pooled line is drawn only when some block uses it.
            let unused = !self.outcome.pairs.iter().any(|r| r.group == "all");
            if self.by_cultivar() && g.group == "all" && unused {
                continue;
            }
            self.draw_group(&mut chart, g, m)?;
        }
        self.draw_points(&mut chart)?;
        chart
            .configure_series_labels()
            .position(self.legend_position())
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .label_font((FONT, 16))
            .draw()
            .map_err(plot_err)?;
        Ok(())
    }
}
