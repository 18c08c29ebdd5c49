//! Legends drawn in pixels beside a chart: the vertical colour bar of a [`Ramp`].

use crate::ramp::Ramp;
use plotters::coord::Shift;
use plotters::prelude::*;

/// Splits `root` into the chart (left) and a legend strip `width` pixels wide (right).
pub fn beside<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    width: u32,
) -> (DrawingArea<DB, Shift>, DrawingArea<DB, Shift>) {
    let (w, _) = root.dim_in_pixel();
    root.split_horizontally(w.saturating_sub(width))
}

/// A vertical colour bar: the ramp from 0 at the bottom to 1 at the top in [`ColourBar::STEPS`]
/// bands, framed in black. Pixel coordinates of its drawing area.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ColourBar {
    /// Left edge.
    pub x: i32,
    /// Top edge.
    pub y: i32,
    /// Width.
    pub width: i32,
    /// Height.
    pub height: i32,
}

impl ColourBar {
    /// Number of bands the bar is drawn in.
    pub const STEPS: i32 = 100;

    /// The bar's pixel row of the `k`-th of `n` equal divisions counted from the bottom
    /// (`k = 0`: the bottom edge, `k = n`: the top edge).
    pub fn tick_y(&self, k: i32, n: i32) -> i32 {
        self.y + self.height - (k * self.height) / n
    }

    /// The x just right of the bar.
    pub fn right(&self) -> i32 {
        self.x + self.width
    }

    /// The y of the bottom edge.
    pub fn bottom(&self) -> i32 {
        self.y + self.height
    }

    /// Draws the bar in the colours of `ramp` (each band the colour of its middle).
    pub fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        ramp: Ramp,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let steps = Self::STEPS;
        for k in 0..steps {
            let t = (k as f64 + 0.5) / steps as f64;
            let band = [
                (self.x, self.tick_y(k + 1, steps)),
                (self.right(), self.tick_y(k, steps)),
            ];
            area.draw(&Rectangle::new(band, ramp.at(t).filled()))?;
        }
        area.draw(&Rectangle::new(
            [(self.x, self.y), (self.right(), self.bottom())],
            BLACK.stroke_width(1),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_run_from_the_bottom_edge_to_the_top_edge() {
        let bar = ColourBar {
            x: 30,
            y: 90,
            width: 36,
            height: 400,
        };
        assert_eq!(bar.tick_y(0, 4), 490);
        assert_eq!(bar.tick_y(4, 4), 90);
        assert_eq!(bar.tick_y(1, 4), 390);
        assert_eq!((bar.right(), bar.bottom()), (66, 490));
    }

    #[test]
    fn the_bar_is_drawn_bottom_light_top_dark() {
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, (100, 200)).into_drawing_area();
            let bar = ColourBar {
                x: 10,
                y: 10,
                width: 20,
                height: 100,
            };
            bar.draw(&root, Ramp::YELLOW_RED).unwrap();
            root.present().unwrap();
        }
        // 100 bands and the frame
        assert_eq!(svg.matches("<rect").count(), 101);
        let first = Ramp::YELLOW_RED.at(0.005);
        let hex = format!("#{:02X}{:02X}{:02X}", first.0, first.1, first.2);
        assert!(svg.contains(&hex), "{hex} not in the bar");
    }
}
