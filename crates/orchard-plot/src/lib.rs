//! The figures of orchard, drawn with plotters: every PNG and SVG the tool writes goes through
//! this crate.
//!
//! - [`ramp`]: colour ramps for values in [0, 1] (yellow–red for masses, viridis for scores).
//! - [`axes`]: the data extent of a map (padding, equal scale) and the chart frame with its
//!   caption, axis descriptions, tick labels and grid.
//! - [`legend`]: the vertical colour bar beside a map.
//! - [`output`]: the [`Figure`] trait and its output: SVG text, PNG bytes, and PNG + SVG files
//!   written through the atomic writer of `orchard-io`, with a panic inside plotters turned
//!   into an error.

pub mod axes;
pub mod legend;
pub mod output;
pub mod ramp;

pub use axes::{Axes, Extent};
pub use legend::ColourBar;
pub use output::{
    draw_error, png_bytes, render, svg, write_png, write_png_svg, write_png_with_svg, Figure,
    Rendered,
};
pub use ramp::Ramp;

/// The font family of every text in the figures.
pub const FONT: &str = "sans-serif";
