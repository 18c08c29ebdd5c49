//! The sweep heatmap (`sweep.png` and `sweep.svg`, plotters), like Fig. 4 of Hobart et al.
//! 2025: the objective over the first two swept parameters (x: the first, y: the second), each
//! cell labelled with its value and the total apple count, the best cell outlined. With more than
//! two swept parameters a cell shows the best value over the others (the title says so); with
//! one parameter the map is a single row. Colours run from dark (worst) to yellow (best) whatever
//! the objective's direction; cells without a value are grey.

use super::grid::show;
use super::Swept;
use orchard_core::Result;
use orchard_plot::axes::Chart;
use orchard_plot::{draw_error, Axes, ColourBar, Figure, Ramp, FONT};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Width and height of the heatmap in pixels.
pub const SIZE: (u32, u32) = (1100, 800);

/// Width of the legend strip right of the heatmap, pixels.
const LEGEND_WIDTH: u32 = 170;

/// The outline of the chosen cell.
const CHOSEN: RGBColor = RGBColor(220, 20, 60);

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

fn err(e: impl std::fmt::Display) -> orchard_core::Error {
    draw_error("heatmap", e)
}

/// The heatmap of a sweep, with the range of its finite objective values.
struct Heatmap<'a> {
    s: &'a Swept,
    nx: usize,
    ny: usize,
    cells: Vec<Cell>,
    /// Smallest and largest finite objective value (infinite when there is none).
    lo: f64,
    hi: f64,
}

impl<'a> Heatmap<'a> {
    fn new(s: &'a Swept) -> Self {
        let (nx, ny, cells) = cells(s);
        let finite: Vec<f64> = cells
            .iter()
            .filter_map(|c| c.value)
            .filter(|v| v.is_finite())
            .collect();
        let lo = finite.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = finite.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        Heatmap {
            s,
            nx,
            ny,
            cells,
            lo,
            hi,
        }
    }

    /// Where `v` lies from the worst (0) to the best (1) value shown.
    fn goodness(&self, v: f64) -> f64 {
        let t = if self.hi > self.lo {
            (v - self.lo) / (self.hi - self.lo)
        } else {
            1.0
        };
        if self.s.plan.objective.higher_is_better() {
            t
        } else {
            1.0 - t
        }
    }

    /// Tick labels at the cell centres, drawn in pixels (plotters' automatic ticks would fall
    /// between cells).
    fn draw_ticks<DB: DrawingBackend>(
        &self,
        map: &DrawingArea<DB, Shift>,
        chart: &Chart<DB>,
    ) -> Result<()> {
        let params = &self.s.plan.grid.params;
        let xlabels: Vec<String> = params
            .first()
            .map(|p| p.values.iter().map(show).collect())
            .unwrap_or_default();
        let ylabels: Vec<String> = params
            .get(1)
            .map(|p| p.values.iter().map(show).collect())
            .unwrap_or_else(|| vec![String::new()]);
        let tick = |h: HPos, v: VPos| (FONT, 16).into_font().color(&BLACK).pos(Pos::new(h, v));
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
        Ok(())
    }

    /// The cells, each filled by its value and labelled with it and its apple count, then the
    /// chosen cell's outline.
    fn draw_cells<DB: DrawingBackend>(&self, chart: &mut Chart<DB>) -> Result<()> {
        let corners = |c: &Cell| {
            [
                (c.x as f64, c.y as f64),
                ((c.x + 1) as f64, (c.y + 1) as f64),
            ]
        };
        for c in &self.cells {
            let finite = c.value.filter(|v| v.is_finite());
            let fill = match finite {
                Some(v) => Ramp::VIRIDIS.at(self.goodness(v)),
                None => RGBColor(200, 200, 200),
            };
            chart
                .draw_series(std::iter::once(Rectangle::new(corners(c), fill.filled())))
                .map_err(err)?;
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    corners(c),
                    WHITE.stroke_width(1),
                )))
                .map_err(err)?;
            let dark = matches!(finite, Some(v) if self.goodness(v) < 0.55);
            let colour = if dark { WHITE } else { BLACK };
            let value = finite.map(fmt_value).unwrap_or_else(|| "n/a".into());
            let apples = self.s.results[c.setting].total_apples;
            let font = |size: u32| {
                (FONT, size)
                    .into_font()
                    .color(&colour)
                    .pos(Pos::new(HPos::Center, VPos::Center))
            };
            let centre = (c.x as f64 + 0.5, c.y as f64 + 0.5);
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at(centre)
                        + Text::new(value, (0, -10), font(22))
                        + Text::new(format!("{apples} apples"), (0, 16), font(14)),
                ))
                .map_err(err)?;
        }
        let chosen = self
            .s
            .best
            .and_then(|b| self.cells.iter().find(|c| c.setting == b));
        if let Some(c) = chosen {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    corners(c),
                    CHOSEN.stroke_width(5),
                )))
                .map_err(err)?;
        }
        Ok(())
    }

    /// The colour bar (best at the top, the extreme values beside it) and the chosen cell's key.
    fn draw_legend<DB: DrawingBackend>(&self, legend: &DrawingArea<DB, Shift>) -> Result<()> {
        let o = self.s.plan.objective;
        let (_, lh) = legend.dim_in_pixel();
        let bar = ColourBar {
            x: 30,
            y: 110,
            width: 36,
            height: (lh as i32 - 260).max(100),
        };
        legend
            .draw(&Text::new(
                o.name().to_string(),
                (10, 60),
                (FONT, 18).into_font(),
            ))
            .map_err(err)?;
        bar.draw(legend, Ramp::VIRIDIS).map_err(err)?;
        if self.lo.is_finite() && self.hi.is_finite() {
            let (best, worst) = if o.higher_is_better() {
                (self.hi, self.lo)
            } else {
                (self.lo, self.hi)
            };
            for (v, y, what) in [(best, bar.y, "best"), (worst, bar.bottom(), "worst")] {
                legend
                    .draw(&Text::new(
                        format!("{} {what}", fmt_value(v)),
                        (bar.right() + 8, y - 8),
                        (FONT, 15).into_font(),
                    ))
                    .map_err(err)?;
            }
        }
        let key = [(bar.x, bar.bottom() + 40), (bar.right(), bar.bottom() + 64)];
        legend
            .draw(&Rectangle::new(key, CHOSEN.stroke_width(3)))
            .map_err(err)?;
        legend
            .draw(&Text::new(
                "chosen",
                (bar.right() + 8, bar.bottom() + 44),
                (FONT, 15).into_font(),
            ))
            .map_err(err)?;
        Ok(())
    }
}

impl Figure for Heatmap<'_> {
    fn name(&self) -> String {
        "heatmap".into()
    }

    fn size(&self) -> (u32, u32) {
        SIZE
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let (map, legend) = orchard_plot::legend::beside(root, LEGEND_WIDTH);
        let params = &self.s.plan.grid.params;
        let mut title = format!(
            "{} vs {}",
            self.s.plan.objective.label(),
            reference_name(self.s)
        );
        if params.len() > 2 {
            title.push_str(" (best over the other parameters)");
        }
        let xname = params.first().map(|p| p.name.clone()).unwrap_or_default();
        let yname = params.get(1).map(|p| p.name.clone()).unwrap_or_default();
        let mut chart = Axes::new(&title, 22, &xname, &yname)
            .margin(20)
            .label_areas(60, 90)
            .bare()
            .desc_size(18)
            .build(&map, 0f64..self.nx as f64, 0f64..self.ny as f64)
            .map_err(err)?;
        self.draw_ticks(&map, &chart)?;
        self.draw_cells(&mut chart)?;
        self.draw_legend(&legend)
    }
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
    orchard_plot::write_png_svg(dir, "sweep.png", "sweep.svg", &Heatmap::new(s))
}
