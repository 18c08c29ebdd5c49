//! The picture "seen vs estimated per block": for each block, the detected mass (`mass_kg`,
//! hollow circle) and the whole-crop estimate (`mass_total_kg`, filled dot with its 95 %
//! interval as a whisker) against the weighed harvest, with the 1:1 line. Points on the line
//! are right; the gap between a hollow circle and the line is the unseen crop.

use orchard_core::{Error, Result};
use orchard_plot::{draw_error, Axes, Figure, FONT};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

/// One block of the picture, kg.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockMasses {
    /// Block id.
    pub block_id: String,
    /// Weighed harvest.
    pub harvest_kg: f64,
    /// Detected (seen) mass.
    pub seen_kg: f64,
    /// Whole-crop estimate and its 95 % interval (None: the block has no estimate).
    pub total_kg: Option<(f64, f64, f64)>,
}

/// The figure; `title` names the orchard.
pub struct SeenVsTotal<'a> {
    /// The blocks.
    pub blocks: &'a [BlockMasses],
    /// The title.
    pub title: String,
}

/// Reads the blocks of a `blocks.csv` (of `orchard process`) that have a row in the harvest
/// sheet (`block_id,mass_kg`), in the harvest's order; blocks on one side only are skipped.
pub fn read_block_masses(blocks_csv: &Path, harvest_csv: &Path) -> Result<Vec<BlockMasses>> {
    let blocks = read_columns(
        blocks_csv,
        &[
            "block_id",
            "mass_kg",
            "mass_total_kg",
            "mass_total_lo_kg",
            "mass_total_hi_kg",
        ],
    )?;
    let harvest = read_columns(harvest_csv, &["block_id", "mass_kg"])?;
    let by_id: BTreeMap<&str, &Vec<String>> = blocks.iter().map(|r| (r[0].as_str(), r)).collect();
    let num = |path: &Path, s: &str| -> Result<Option<f64>> {
        if s.is_empty() {
            return Ok(None);
        }
        s.parse::<f64>()
            .map(Some)
            .map_err(|_| Error::bad_input(path, format!("`{s}` is not a number")))
    };
    let mut out = Vec::new();
    for h in &harvest {
        let Some(b) = by_id.get(h[0].as_str()) else {
            continue;
        };
        let total = match (
            num(blocks_csv, &b[2])?,
            num(blocks_csv, &b[3])?,
            num(blocks_csv, &b[4])?,
        ) {
            (Some(t), Some(lo), Some(hi)) => Some((t, lo, hi)),
            _ => None,
        };
        out.push(BlockMasses {
            block_id: h[0].clone(),
            harvest_kg: num(harvest_csv, &h[1])?.unwrap_or(0.0),
            seen_kg: num(blocks_csv, &b[1])?.unwrap_or(0.0),
            total_kg: total,
        });
    }
    Ok(out)
}

/// The named columns of a CSV file, as text, per row (an error names a missing column).
fn read_columns(path: &Path, names: &[&str]) -> Result<Vec<Vec<String>>> {
    let bad = |e: csv::Error| Error::bad_input(path, e.to_string());
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(bad)?;
    let header: Vec<String> = rdr
        .headers()
        .map_err(bad)?
        .iter()
        .map(|h| h.to_ascii_lowercase())
        .collect();
    let cols: Vec<usize> = names
        .iter()
        .map(|n| {
            header
                .iter()
                .position(|h| h == n)
                .ok_or_else(|| Error::bad_input(path, format!("no `{n}` column")))
        })
        .collect::<Result<_>>()?;
    let mut rows = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(bad)?;
        rows.push(
            cols.iter()
                .map(|&c| rec.get(c).unwrap_or("").to_string())
                .collect(),
        );
    }
    Ok(rows)
}

const SEEN: RGBColor = RGBColor(120, 120, 120);
const TOTAL: RGBColor = RGBColor(190, 40, 30);

fn err(e: impl std::fmt::Display) -> orchard_core::Error {
    draw_error("seen vs estimated figure", e)
}

impl SeenVsTotal<'_> {
    /// The largest mass drawn, kg (at least 1).
    fn top(&self) -> f64 {
        self.blocks
            .iter()
            .flat_map(|b| [b.harvest_kg, b.seen_kg, b.total_kg.map_or(0.0, |t| t.2)])
            .fold(1.0, f64::max)
            * 1.05
    }
}

impl Figure for SeenVsTotal<'_> {
    fn name(&self) -> String {
        "seen vs estimated figure".into()
    }

    fn size(&self) -> (u32, u32) {
        (800, 700)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let top = self.top();
        let ticks = |v: &f64| format!("{v:.0}");
        let mut chart = Axes::new(
            &self.title,
            22,
            "weighed harvest per block (kg)",
            "estimate per block (kg)",
        )
        .margin(20)
        .label_areas(50, 70)
        .bold_lines(BLACK.mix(0.08))
        .light_lines(WHITE)
        .tick_format(&ticks)
        .label_size(14)
        .desc_size(16)
        .build(root, 0.0..top, 0.0..top)
        .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                [(0.0, 0.0), (top, top)],
                BLACK.mix(0.5).stroke_width(1),
            ))
            .map_err(err)?
            .label("1:1")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.mix(0.5)));
        for b in self.blocks {
            if let Some((_, lo, hi)) = b.total_kg {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        [(b.harvest_kg, lo), (b.harvest_kg, hi)],
                        TOTAL.mix(0.6).stroke_width(2),
                    )))
                    .map_err(err)?;
            }
        }
        chart
            .draw_series(
                self.blocks
                    .iter()
                    .map(|b| Circle::new((b.harvest_kg, b.seen_kg), 5, SEEN.stroke_width(2))),
            )
            .map_err(err)?
            .label("seen (mass_kg)")
            .legend(|(x, y)| Circle::new((x + 10, y), 5, SEEN.stroke_width(2)));
        chart
            .draw_series(self.blocks.iter().filter_map(|b| {
                b.total_kg
                    .map(|t| Circle::new((b.harvest_kg, t.0), 5, TOTAL.filled()))
            }))
            .map_err(err)?
            .label("estimated total (mass_total_kg, 95 % interval)")
            .legend(|(x, y)| Circle::new((x + 10, y), 5, TOTAL.filled()));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK.mix(0.3))
            .label_font((FONT, 15))
            .draw()
            .map_err(err)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_blocks_with_and_without_an_estimate() {
        let blocks = vec![
            BlockMasses {
                block_id: "A".into(),
                harvest_kg: 100.0,
                seen_kg: 60.0,
                total_kg: Some((95.0, 70.0, 130.0)),
            },
            BlockMasses {
                block_id: "B".into(),
                harvest_kg: 50.0,
                seen_kg: 30.0,
                total_kg: None,
            },
        ];
        let fig = SeenVsTotal {
            blocks: &blocks,
            title: "test".into(),
        };
        assert!((fig.top() - 136.5).abs() < 1e-9);
        let svg = orchard_plot::svg(&fig).unwrap();
        // three whisker-free circles (two seen, one total) plus the legend's two
        assert_eq!(svg.matches("<circle").count(), 5, "{svg}");
    }
}
