//! Axes: the data extent a map shows ([`Extent`]: bounding box, padding, equal scale) and the
//! chart frame ([`Axes`]: caption, margins, label areas, axis descriptions, tick labels and
//! grid lines) on plotters' two-dimensional `f64` charts.

use crate::FONT;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;

/// A chart on `f64` axes, as [`Axes::build`] returns it.
pub type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// An axis-aligned extent in data units (metres on maps).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extent {
    /// Smallest x and y.
    pub lo: [f64; 2],
    /// Largest x and y.
    pub hi: [f64; 2],
}

/// Beyond 1e15 (metres: far beyond any orchard) padding and scaling may overflow.
const DRAWABLE_LIMIT: f64 = 1e15;

impl Extent {
    /// The bounding box of `points`, or `None` when there are none or the x range is not
    /// finite. NaN coordinates are skipped.
    pub fn of(points: impl IntoIterator<Item = [f64; 2]>) -> Option<Extent> {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in points {
            lo[0] = lo[0].min(p[0]);
            lo[1] = lo[1].min(p[1]);
            hi[0] = hi[0].max(p[0]);
            hi[1] = hi[1].max(p[1]);
        }
        (lo[0].is_finite() && hi[0].is_finite()).then_some(Extent { lo, hi })
    }

    /// Width (x span).
    pub fn width(&self) -> f64 {
        self.hi[0] - self.lo[0]
    }

    /// Height (y span).
    pub fn height(&self) -> f64 {
        self.hi[1] - self.lo[1]
    }

    /// True when the extent can be drawn: its corners finite and below 1e15 in magnitude, and
    /// its spans finite (plotters asserts on infinite ranges).
    pub fn is_drawable(&self) -> bool {
        let span = self.width().max(self.height());
        self.lo
            .iter()
            .chain(&self.hi)
            .all(|v| v.is_finite() && v.abs() < DRAWABLE_LIMIT)
            && span.is_finite()
    }

    /// The extent grown by `pad` on every side.
    pub fn padded(&self, pad: f64) -> Extent {
        Extent {
            lo: [self.lo[0] - pad, self.lo[1] - pad],
            hi: [self.hi[0] + pad, self.hi[1] + pad],
        }
    }

    /// The extent grown symmetrically along one axis so that it fills a plot of `pixels`
    /// (width, height) at equal scale on both axes.
    pub fn equal_scale(&self, pixels: (f64, f64)) -> Extent {
        let (pw, ph) = pixels;
        let (w, h) = (self.width(), self.height());
        let mut e = *self;
        if w / h > pw / ph {
            let grow = (w * ph / pw - h) / 2.0;
            e.lo[1] -= grow;
            e.hi[1] += grow;
        } else {
            let grow = (h * pw / ph - w) / 2.0;
            e.lo[0] -= grow;
            e.hi[0] += grow;
        }
        e
    }

    /// The x range.
    pub fn x(&self) -> Range<f64> {
        self.lo[0]..self.hi[0]
    }

    /// The y range.
    pub fn y(&self) -> Range<f64> {
        self.lo[1]..self.hi[1]
    }
}

/// The frame of a chart: caption, margin and label areas, then the axes drawn on it. Sizes in
/// pixels; the margin and label areas are 0 unless set, fonts and grid lines keep plotters'
/// defaults unless set.
pub struct Axes<'a> {
    caption: &'a str,
    caption_size: u32,
    margin: u32,
    label_areas: (u32, u32),
    desc: (&'a str, &'a str),
    label_size: Option<u32>,
    desc_size: Option<u32>,
    light_lines: Option<ShapeStyle>,
    bold_lines: Option<ShapeStyle>,
    tick_format: Option<&'a dyn Fn(&f64) -> String>,
    grid: bool,
    ticks: bool,
}

impl<'a> Axes<'a> {
    /// A chart titled `caption` in a font of `caption_size` pixels, with the axis
    /// descriptions `x_desc` and `y_desc`.
    pub fn new(caption: &'a str, caption_size: u32, x_desc: &'a str, y_desc: &'a str) -> Self {
        Axes {
            caption,
            caption_size,
            margin: 0,
            label_areas: (0, 0),
            desc: (x_desc, y_desc),
            label_size: None,
            desc_size: None,
            light_lines: None,
            bold_lines: None,
            tick_format: None,
            grid: true,
            ticks: true,
        }
    }

    /// The margin around the chart.
    pub fn margin(mut self, px: u32) -> Self {
        self.margin = px;
        self
    }

    /// The height of the x label area (below) and the width of the y label area (left).
    pub fn label_areas(mut self, x: u32, y: u32) -> Self {
        self.label_areas = (x, y);
        self
    }

    /// The font size of the tick labels.
    pub fn label_size(mut self, px: u32) -> Self {
        self.label_size = Some(px);
        self
    }

    /// The font size of the axis descriptions.
    pub fn desc_size(mut self, px: u32) -> Self {
        self.desc_size = Some(px);
        self
    }

    /// The style of the fine grid lines.
    pub fn light_lines(mut self, style: impl Into<ShapeStyle>) -> Self {
        self.light_lines = Some(style.into());
        self
    }

    /// The style of the coarse grid lines.
    pub fn bold_lines(mut self, style: impl Into<ShapeStyle>) -> Self {
        self.bold_lines = Some(style.into());
        self
    }

    /// The tick label text of a value, on both axes.
    pub fn tick_format(mut self, f: &'a dyn Fn(&f64) -> String) -> Self {
        self.tick_format = Some(f);
        self
    }

    /// No grid lines and no tick labels: the caller labels the axes itself.
    pub fn bare(mut self) -> Self {
        self.grid = false;
        self.ticks = false;
        self
    }

    /// Builds the chart over `x` × `y` on `area` and draws its axes.
    pub fn build<'b, DB: DrawingBackend>(
        &self,
        area: &'b DrawingArea<DB, Shift>,
        x: Range<f64>,
        y: Range<f64>,
    ) -> Result<Chart<'b, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
        let mut chart = ChartBuilder::on(area)
            .caption(self.caption, (FONT, self.caption_size))
            .margin(self.margin)
            .x_label_area_size(self.label_areas.0)
            .y_label_area_size(self.label_areas.1)
            .build_cartesian_2d(x, y)?;
        let mut mesh = chart.configure_mesh();
        if !self.grid {
            mesh.disable_mesh();
        }
        if !self.ticks {
            mesh.x_labels(0).y_labels(0);
        }
        if let Some(s) = self.light_lines {
            mesh.light_line_style(s);
        }
        if let Some(s) = self.bold_lines {
            mesh.bold_line_style(s);
        }
        mesh.x_desc(self.desc.0).y_desc(self.desc.1);
        if let Some(f) = self.tick_format {
            mesh.x_label_formatter(f).y_label_formatter(f);
        }
        if let Some(px) = self.label_size {
            mesh.label_style((FONT, px));
        }
        if let Some(px) = self.desc_size {
            mesh.axis_desc_style((FONT, px));
        }
        mesh.draw()?;
        Ok(chart)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extent_is_the_bounding_box_and_empty_input_has_none() {
        let e = Extent::of([[1.0, 5.0], [3.0, -2.0], [f64::NAN, 0.0]]).unwrap();
        assert_eq!(e.lo, [1.0, -2.0]);
        assert_eq!(e.hi, [3.0, 5.0]);
        assert_eq!((e.width(), e.height()), (2.0, 7.0));
        assert!(Extent::of(std::iter::empty()).is_none());
        assert!(Extent::of([[f64::INFINITY, 0.0]]).is_none());
    }

    #[test]
    fn equal_scale_fills_the_pixel_box_and_keeps_the_centre() {
        let e = Extent {
            lo: [0.0, 0.0],
            hi: [10.0, 2.0],
        };
        let s = e.equal_scale((200.0, 100.0));
        assert_eq!(s.x(), 0.0..10.0);
        assert_eq!(s.y(), -1.5..3.5);
        let tall = Extent {
            lo: [0.0, 0.0],
            hi: [1.0, 10.0],
        }
        .equal_scale((200.0, 100.0));
        assert_eq!(tall.x(), -9.5..10.5);
        assert_eq!(tall.padded(1.0).y(), -1.0..11.0);
    }

    #[test]
    fn huge_or_infinite_extents_are_not_drawable() {
        let ok = Extent {
            lo: [0.0, 0.0],
            hi: [1.0, 1.0],
        };
        assert!(ok.is_drawable());
        let far = Extent {
            lo: [-1e300, 0.0],
            hi: [1e300, 1.0],
        };
        assert!(!far.is_drawable());
        let inf = Extent {
            lo: [0.0, f64::NEG_INFINITY],
            hi: [1.0, 1.0],
        };
        assert!(!inf.is_drawable());
    }
}
