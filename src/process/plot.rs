//! The yield map (`yield_map.png` and `yield_map.svg`, plotters): block polygons filled by their
//! estimated mass (kg, a yellow–red ramp with a colour bar), each labelled with its id, its seen
//! mass and its whole-crop estimate ([`orchard_uav::unseen`]), the detected apples as dots, axes in the cloud's metres (easting, northing) at equal scale, and
//! a north arrow (the grid north of the projected CRS), like Figs. 11–13 of Hobart et al. 2025.

use super::Processed;
use geo::Centroid;
use orchard_core::{Error, Result};
use plotters::coord::Shift;
use plotters::prelude::*;

/// Width and height of the map in pixels.
pub const SIZE: (u32, u32) = (1400, 1000);

const RAMP: [(u8, u8, u8); 5] = [
    (255, 255, 204),
    (254, 217, 118),
    (253, 141, 60),
    (227, 26, 28),
    (128, 0, 38),
];

/// The ramp colour of `t` in [0, 1].
pub fn ramp(t: f64) -> RGBColor {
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

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, p: &Processed) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| Error::Numeric(format!("yield map: {e}"));
    root.fill(&WHITE).map_err(err)?;
    let (map, legend) = root.split_horizontally(SIZE.0 - 190);

    // Extent of the blocks, expanded to equal scale on both axes.
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for b in &p.blocks.blocks {
        for poly in &b.geometry.0 {
            for c in poly.exterior().coords() {
                lo[0] = lo[0].min(c.x);
                lo[1] = lo[1].min(c.y);
                hi[0] = hi[0].max(c.x);
                hi[1] = hi[1].max(c.y);
            }
        }
    }
    if !(lo[0].is_finite() && hi[0].is_finite()) {
        lo = [0.0, 0.0];
        hi = [1.0, 1.0];
    }
    if !drawable_extent(lo, hi) {
        return Err(Error::Numeric(format!(
            "yield map: the block polygons span x {:e}..{:e}, y {:e}..{:e}, too wide to draw",
            lo[0], hi[0], lo[1], hi[1]
        )));
    }
    let pad = 0.05 * (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1.0);
    let (mut x0, mut x1, mut y0, mut y1) = (lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad);
    let (pw, ph) = ((SIZE.0 - 190 - 150) as f64, (SIZE.1 - 140) as f64);
    let (w, h) = (x1 - x0, y1 - y0);
    if w / h > pw / ph {
        let nh = w * ph / pw;
        y0 -= (nh - h) / 2.0;
        y1 += (nh - h) / 2.0;
    } else {
        let nw = h * pw / ph;
        x0 -= (nw - w) / 2.0;
        x1 += (nw - w) / 2.0;
    }

    let masses: Vec<f64> = p.results.iter().map(|r| r.yields.mass_kg).collect();
    let max_mass = masses.iter().cloned().fold(0.0, f64::max);
    let scale = if max_mass > 0.0 { max_mass } else { 1.0 };
    let apples: usize = p.results.iter().map(|r| r.yields.apples).sum();
    let total: f64 = masses.iter().sum();

    let mut chart = ChartBuilder::on(&map)
        .caption(
            format!("Estimated apple mass per block: {apples} apples, {total:.1} kg"),
            ("sans-serif", 26),
        )
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(100)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .light_line_style(WHITE)
        .bold_line_style(BLACK.mix(0.08))
        .x_desc("Easting (m)")
        .y_desc("Northing (m)")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 18))
        .draw()
        .map_err(err)?;

    for r in &p.results {
        let b = &p.blocks.blocks[r.index];
        let fill = ramp(r.yields.mass_kg / scale);
        for poly in &b.geometry.0 {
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
                    .draw_series(std::iter::once(PathElement::new(
                        pts,
                        BLACK.stroke_width(1),
                    )))
                    .map_err(err)?;
            }
            chart
                .draw_series(std::iter::once(PathElement::new(
                    ext,
                    BLACK.stroke_width(1),
                )))
                .map_err(err)?;
        }
    }
    for r in &p.results {
        chart
            .draw_series(r.detection.apples.iter().map(|a| {
                Circle::new(
                    (a.centre[0], a.centre[1]),
                    2,
                    RGBColor(20, 60, 20).mix(0.7).filled(),
                )
            }))
            .map_err(err)?;
    }
    for r in &p.results {
        let b = &p.blocks.blocks[r.index];
        if let Some(c) = b.geometry.centroid() {
            chart
                .draw_series(std::iter::once(Text::new(
                    match r.unseen.mass_total_kg {
                        // seen mass, then the whole-crop estimate
                        Some(t) => format!("{} {:.1} kg (all {:.0} kg)", b.id, r.yields.mass_kg, t),
                        None => format!("{} {:.1} kg", b.id, r.yields.mass_kg),
                    },
                    (c.x(), c.y()),
                    ("sans-serif", 13)
                        .into_font()
                        .color(if r.yields.mass_kg / scale > 0.6 {
                            &WHITE
                        } else {
                            &BLACK
                        }),
                )))
                .map_err(err)?;
        }
    }

    // North arrow (grid north), top right of the plot.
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
        ("sans-serif", 22).into_font().color(&BLACK),
    ))
    .map_err(err)?;

    // Colour bar.
    let (_, lh) = legend.dim_in_pixel();
    let (bx, by, bw, bh) = (30i32, 90i32, 36i32, (lh as i32 - 220).max(100));
    legend
        .draw(&Text::new(
            "kg per block",
            (10, 50),
            ("sans-serif", 18).into_font(),
        ))
        .map_err(err)?;
    let steps = 100;
    for s in 0..steps {
        let t0 = s as f64 / steps as f64;
        let yb = by + bh - ((s + 1) * bh) / steps;
        let yt = by + bh - (s * bh) / steps;
        legend
            .draw(&Rectangle::new(
                [(bx, yb), (bx + bw, yt)],
                ramp(t0 + 0.5 / steps as f64).filled(),
            ))
            .map_err(err)?;
    }
    legend
        .draw(&Rectangle::new(
            [(bx, by), (bx + bw, by + bh)],
            BLACK.stroke_width(1),
        ))
        .map_err(err)?;
    for k in 0..=4 {
        let v = scale * k as f64 / 4.0;
        let y = by + bh - (k * bh) / 4;
        legend
            .draw(&PathElement::new(
                vec![(bx + bw, y), (bx + bw + 6, y)],
                BLACK.stroke_width(1),
            ))
            .map_err(err)?;
        let label = if max_mass > 0.0 {
            format!("{v:.1}")
        } else {
            "0".into()
        };
        legend
            .draw(&Text::new(
                label,
                (bx + bw + 10, y - 8),
                ("sans-serif", 15).into_font(),
            ))
            .map_err(err)?;
    }
    legend
        .draw(&Circle::new(
            (bx + 10, by + bh + 40),
            3,
            RGBColor(20, 60, 20).filled(),
        ))
        .map_err(err)?;
    legend
        .draw(&Text::new(
            "apple",
            (bx + 22, by + bh + 32),
            ("sans-serif", 15).into_font(),
        ))
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// True when an extent of block polygons can be drawn: finite, and its width, height and
/// the padding around it finite too (plotters asserts on infinite ranges).
fn drawable_extent(lo: [f64; 2], hi: [f64; 2]) -> bool {
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    // 1e15 m is far beyond any orchard; the bound keeps padding and scaling finite.
    lo.iter()
        .chain(&hi)
        .all(|v| v.is_finite() && v.abs() < 1e15)
        && span.is_finite()
}

/// Draws with `draw`, turning a panic inside the plotting library into an error.
fn draw_contained<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, p: &Processed) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let _quiet = orchard_io::QuietPanics::new();
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| draw(root, p))).unwrap_or_else(|_| {
        Err(Error::Numeric(
            "yield map: the plotting library failed on these polygons".into(),
        ))
    })
}

/// The yield map as SVG text, drawn in memory: an error here means the map cannot be drawn
/// (not that a file could not be written).
pub fn yield_map_svg(p: &Processed) -> Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        draw_contained(root, p)?;
    }
    Ok(svg)
}

/// Writes `yield_map.png` and `yield_map.svg` into the output folder, atomically. Both are
/// drawn before either is written, so a failure leaves neither.
pub fn write_yield_map(dir: &orchard_io::atomic::OutputDir, p: &Processed) -> Result<()> {
    let svg = yield_map_svg(p)?;
    write_yield_map_files(dir, p, &svg)
}

/// Writes `yield_map.png` (drawn again, into the file) and the SVG `svg` from
/// [`yield_map_svg`]; errors are write errors (e.g. a full disk).
pub fn write_yield_map_files(
    dir: &orchard_io::atomic::OutputDir,
    p: &Processed,
    svg: &str,
) -> Result<()> {
    let png = dir.file("yield_map.png")?;
    {
        let root = BitMapBackend::new(png.temp_path(), SIZE).into_drawing_area();
        draw_contained(root, p)?;
    }
    png.commit()?;
    dir.write_with("yield_map.svg", |w| w.write_all(svg.as_bytes()))?;
    Ok(())
}
