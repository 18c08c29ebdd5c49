//! The yield map (`yield_map.png` and `yield_map.svg`, plotters): block polygons filled by their
//! seen mass (kg, a yellow–red ramp with a colour bar), each labelled with its id, its seen
//! mass and its whole-crop estimate ([`orchard_uav::unseen`]; "total —" where the block has
//! none), the title with the sums of both (the whole only when every block has one), the detected apples as dots, axes
//! in the cloud's metres (easting, northing) at equal scale, and a north arrow (the grid north of
//! the projected CRS), like Figs. 11–13 of Hobart et al. 2025.

use super::Processed;
use geo::Centroid;
use orchard_core::Result;
use orchard_plot::axes::Chart;
use orchard_plot::{draw_error, Axes, ColourBar, Extent, Figure, Ramp, FONT};
use plotters::coord::Shift;
use plotters::prelude::*;

/// Width and height of the map in pixels.
pub const SIZE: (u32, u32) = (1400, 1000);

/// Width of the legend strip right of the map, pixels.
const LEGEND_WIDTH: u32 = 190;

/// The colour of an apple dot.
const APPLE: RGBColor = RGBColor(20, 60, 20);

fn err(e: impl std::fmt::Display) -> orchard_core::Error {
    draw_error("yield map", e)
}

/// The yield map of a processed run.
struct YieldMap<'a> {
    p: &'a Processed,
    /// The largest block mass, kg (0 when no block has any).
    max_mass: f64,
}

impl<'a> YieldMap<'a> {
    fn new(p: &'a Processed) -> Self {
        let max_mass = p
            .results
            .iter()
            .map(|r| r.yields.mass_kg)
            .fold(0.0, f64::max);
        YieldMap { p, max_mass }
    }

    /// The mass that gets the darkest colour, kg.
    fn scale(&self) -> f64 {
        if self.max_mass > 0.0 {
            self.max_mass
        } else {
            1.0
        }
    }

    /// The map's extent: the blocks' bounding box, padded, at equal scale in the plot area.
    fn extent(&self) -> Result<Extent> {
        let coords = self.p.blocks.blocks.iter().flat_map(|b| {
            b.geometry
                .0
                .iter()
                .flat_map(|poly| poly.exterior().coords().map(|c| [c.x, c.y]))
        });
        let e = Extent::of(coords).unwrap_or(Extent {
            lo: [0.0, 0.0],
            hi: [1.0, 1.0],
        });
        if !e.is_drawable() {
            return Err(err(format!(
                "the block polygons span x {:e}..{:e}, y {:e}..{:e}, too wide to draw",
                e.lo[0], e.hi[0], e.lo[1], e.hi[1]
            )));
        }
        let pad = 0.05 * e.width().max(e.height()).max(1.0);
        let plot = ((SIZE.0 - LEGEND_WIDTH - 150) as f64, (SIZE.1 - 140) as f64);
        Ok(e.padded(pad).equal_scale(plot))
    }

    /// The block polygons filled by mass, holes white, outlines black.
    fn draw_blocks<DB: DrawingBackend>(&self, chart: &mut Chart<DB>) -> Result<()> {
        let outline = |pts| PathElement::new(pts, BLACK.stroke_width(1));
        for r in &self.p.results {
            let fill = Ramp::YELLOW_RED.at(r.yields.mass_kg / self.scale());
            for poly in &self.p.blocks.blocks[r.index].geometry.0 {
                let ext: Vec<(f64, f64)> = poly.exterior().coords().map(|c| (c.x, c.y)).collect();
                chart
                    .draw_series(std::iter::once(Polygon::new(ext.clone(), fill.filled())))
                    .map_err(err)?;
                for hole in poly.interiors() {
                    let pts: Vec<(f64, f64)> = hole.coords().map(|c| (c.x, c.y)).collect();
                    chart
                        .draw_series(std::iter::once(Polygon::new(pts.clone(), WHITE.filled())))
                        .map_err(err)?;
                    chart
                        .draw_series(std::iter::once(outline(pts)))
                        .map_err(err)?;
                }
                chart
                    .draw_series(std::iter::once(outline(ext)))
                    .map_err(err)?;
            }
        }
        Ok(())
    }

    /// The detected apples as dots, then each block's label at its centroid.
    fn draw_apples_and_labels<DB: DrawingBackend>(&self, chart: &mut Chart<DB>) -> Result<()> {
        for r in &self.p.results {
            chart
                .draw_series(
                    r.detection.apples.iter().map(|a| {
                        Circle::new((a.centre[0], a.centre[1]), 2, APPLE.mix(0.7).filled())
                    }),
                )
                .map_err(err)?;
        }
        for r in &self.p.results {
            let b = &self.p.blocks.blocks[r.index];
            let Some(c) = b.geometry.centroid() else {
                continue;
            };
            let text = match r.unseen.mass_total_kg {
                // seen mass, then the whole-crop estimate
                Some(t) => format!(
                    "{}: seen {:.1} kg, total {:.0} kg",
                    b.id, r.yields.mass_kg, t
                ),
                None => format!("{}: seen {:.1} kg, total —", b.id, r.yields.mass_kg),
            };
            let dark = r.yields.mass_kg / self.scale() > 0.6;
            let font = (FONT, 13)
                .into_font()
                .color(if dark { &WHITE } else { &BLACK });
            chart
                .draw_series(std::iter::once(Text::new(text, (c.x(), c.y()), font)))
                .map_err(err)?;
        }
        Ok(())
    }

    /// The colour bar in kg per block with five ticks, and the apple dot's key below it.
    fn draw_legend<DB: DrawingBackend>(&self, legend: &DrawingArea<DB, Shift>) -> Result<()> {
        let (_, lh) = legend.dim_in_pixel();
        let bar = ColourBar {
            x: 30,
            y: 90,
            width: 36,
            height: (lh as i32 - 220).max(100),
        };
        legend
            .draw(&Text::new("kg per block", (10, 50), (FONT, 18).into_font()))
            .map_err(err)?;
        bar.draw(legend, Ramp::YELLOW_RED).map_err(err)?;
        for k in 0..=4 {
            let y = bar.tick_y(k, 4);
            legend
                .draw(&PathElement::new(
                    vec![(bar.right(), y), (bar.right() + 6, y)],
                    BLACK.stroke_width(1),
                ))
                .map_err(err)?;
            let label = if self.max_mass > 0.0 {
                format!("{:.1}", self.scale() * k as f64 / 4.0)
            } else {
                "0".into()
            };
            legend
                .draw(&Text::new(
                    label,
                    (bar.right() + 10, y - 8),
                    (FONT, 15).into_font(),
                ))
                .map_err(err)?;
        }
        let key = (bar.x + 10, bar.bottom() + 40);
        legend
            .draw(&Circle::new(key, 3, APPLE.filled()))
            .map_err(err)?;
        legend
            .draw(&Text::new(
                "apple",
                (key.0 + 12, key.1 - 8),
                (FONT, 15).into_font(),
            ))
            .map_err(err)?;
        Ok(())
    }
}

/// The north arrow (grid north), top right of the map area.
fn draw_north_arrow<DB: DrawingBackend>(map: &DrawingArea<DB, Shift>) -> Result<()> {
    let (mw, _) = map.dim_in_pixel();
    let (ax, ay) = (mw as i32 - 60, 90);
    map.draw(&Polygon::new(
        vec![
            (ax, ay),
            (ax - 12, ay + 34),
            (ax, ay + 26),
            (ax + 12, ay + 34),
        ],
        BLACK.filled(),
    ))
    .map_err(err)?;
    map.draw(&Text::new(
        "N",
        (ax - 7, ay - 26),
        (FONT, 22).into_font().color(&BLACK),
    ))
    .map_err(err)?;
    Ok(())
}

impl Figure for YieldMap<'_> {
    fn name(&self) -> String {
        "yield map".into()
    }

    fn size(&self) -> (u32, u32) {
        SIZE
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let (map, legend) = orchard_plot::legend::beside(root, LEGEND_WIDTH);
        let e = self.extent()?;
        let apples: usize = self.p.results.iter().map(|r| r.yields.apples).sum();
        let total: f64 = self.p.results.iter().map(|r| r.yields.mass_kg).sum();
        let whole: Option<f64> = self.p.results.iter().map(|r| r.unseen.mass_total_kg).sum();
        let title = match whole {
            Some(w) => format!(
                "Apple mass per block: {apples} apples seen, {total:.1} kg seen, {w:.0} kg estimated in all"
            ),
            None => format!("Apple mass per block: {apples} apples seen, {total:.1} kg seen"),
        };
        let ticks = |v: &f64| format!("{v:.0}");
        let mut chart = Axes::new(&title, 26, "Easting (m)", "Northing (m)")
            .margin(20)
            .label_areas(50, 100)
            .light_lines(WHITE)
            .bold_lines(BLACK.mix(0.08))
            .tick_format(&ticks)
            .label_size(15)
            .desc_size(18)
            .build(&map, e.x(), e.y())
            .map_err(err)?;
        self.draw_blocks(&mut chart)?;
        self.draw_apples_and_labels(&mut chart)?;
        draw_north_arrow(&map)?;
        self.draw_legend(&legend)
    }
}

/// The yield map as SVG text, drawn in memory: an error here means the map cannot be drawn
/// (not that a file could not be written).
pub fn yield_map_svg(p: &Processed) -> Result<String> {
    orchard_plot::svg(&YieldMap::new(p))
}

/// Writes `yield_map.png` and `yield_map.svg` into the output folder, atomically. Both are
/// drawn before either is written, so a failure leaves neither.
pub fn write_yield_map(dir: &orchard_io::atomic::OutputDir, p: &Processed) -> Result<()> {
    orchard_plot::write_png_svg(dir, "yield_map.png", "yield_map.svg", &YieldMap::new(p))
}

/// Writes `yield_map.png` (drawn again, into the file) and the SVG `svg` from
/// [`yield_map_svg`]; errors are write errors (e.g. a full disk).
pub fn write_yield_map_files(
    dir: &orchard_io::atomic::OutputDir,
    p: &Processed,
    svg: &str,
) -> Result<()> {
    orchard_plot::write_png_with_svg(
        dir,
        "yield_map.png",
        "yield_map.svg",
        &YieldMap::new(p),
        svg,
    )
}
