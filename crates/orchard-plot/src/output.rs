//! Figure output: a [`Figure`] drawn as SVG text, as PNG bytes, or into PNG and SVG files
//! through the atomic writer (a temporary file renamed into place, no overwrite without
//! `force`). A panic inside plotters (it asserts on degenerate ranges) becomes an error.

use orchard_core::{Error, Result};
use orchard_io::atomic::OutputDir;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// The error of a figure `what` that cannot be drawn (`e` says why).
pub fn draw_error(what: &str, e: impl std::fmt::Display) -> Error {
    Error::Numeric(format!("cannot draw the {what}: {e}"))
}

/// A figure that can be drawn on any plotters backend.
pub trait Figure {
    /// What the figure is, for error messages ("yield map").
    fn name(&self) -> String;

    /// Width and height in pixels.
    fn size(&self) -> (u32, u32);

    /// Draws the whole figure on `root`, which covers [`Figure::size`] and is already filled
    /// white; the caller presents it.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>;
}

/// A figure rendered in memory, both ways.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// PNG bytes.
    pub png: Vec<u8>,
    /// SVG text.
    pub svg: String,
}

/// Fills `root` white, draws `fig` on it and presents it; a panic inside plotters becomes an
/// error.
fn draw_contained<F: Figure, DB: DrawingBackend>(
    fig: &F,
    root: DrawingArea<DB, Shift>,
) -> Result<()> {
    let _quiet = orchard_io::QuietPanics::new();
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        root.fill(&WHITE).map_err(|e| draw_error(&fig.name(), e))?;
        fig.draw(&root)?;
        root.present().map_err(|e| draw_error(&fig.name(), e))
    }))
    .unwrap_or_else(|_| {
        Err(draw_error(
            &fig.name(),
            "the plotting library failed on these data",
        ))
    })
}

/// The figure as SVG text, drawn in memory: an error here means it cannot be drawn.
pub fn svg(fig: &impl Figure) -> Result<String> {
    let mut svg = String::new();
    draw_contained(
        fig,
        SVGBackend::with_string(&mut svg, fig.size()).into_drawing_area(),
    )?;
    Ok(svg)
}

/// The figure as PNG bytes, drawn and encoded in memory (no file is written: a run killed
/// here leaves nothing behind). Every PNG file is written from these bytes: plotters' own file
/// backend writes the PNG's last chunk when its encoder is dropped and loses an error there (a
/// full disk left a truncated `yield_map.png` and exit 0).
pub fn png_bytes(fig: &impl Figure) -> Result<Vec<u8>> {
    let (w, h) = fig.size();
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    draw_contained(
        fig,
        BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area(),
    )?;
    let mut png = Vec::new();
    image::ImageEncoder::write_image(
        image::codecs::png::PngEncoder::new(&mut png),
        &rgb,
        w,
        h,
        image::ColorType::Rgb8,
    )
    .map_err(|e| draw_error(&fig.name(), e))?;
    Ok(png)
}

/// The figure as PNG bytes and SVG text, so that files can be written only once every figure
/// of a run is drawn.
pub fn render(fig: &impl Figure) -> Result<Rendered> {
    let svg = svg(fig)?;
    let png = png_bytes(fig)?;
    Ok(Rendered { png, svg })
}

/// Draws the figure as a PNG file at `target` (a `.png` name), atomically; refuses to
/// overwrite an existing file without `force`.
pub fn write_png(fig: &impl Figure, target: &Path, force: bool) -> Result<()> {
    let png = png_bytes(fig)?;
    orchard_io::atomic::write_bytes(target, &png, force)
}

/// Writes `png_name` (drawn in memory, then written) and `svg_name` holding `svg`, the figure's SVG
/// text from [`svg`], into `dir`, each atomically; errors here are drawing or write errors.
pub fn write_png_with_svg(
    dir: &OutputDir,
    png_name: &str,
    svg_name: &str,
    fig: &impl Figure,
    svg: &str,
) -> Result<()> {
    let png = png_bytes(fig)?;
    dir.write_with(png_name, |w| w.write_all(&png))?;
    dir.write_with(svg_name, |w| w.write_all(svg.as_bytes()))
}

/// Writes the figure as `png_name` and `svg_name` into `dir`, each atomically. The SVG is
/// drawn first, in memory, so a figure that cannot be drawn leaves neither file.
pub fn write_png_svg(
    dir: &OutputDir,
    png_name: &str,
    svg_name: &str,
    fig: &impl Figure,
) -> Result<()> {
    let svg = svg(fig)?;
    write_png_with_svg(dir, png_name, svg_name, fig, &svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A grey square on white; `panic` makes it fail inside drawing as plotters would.
    struct Square {
        panic: bool,
    }

    impl Figure for Square {
        fn name(&self) -> String {
            "square".into()
        }
        fn size(&self) -> (u32, u32) {
            (40, 30)
        }
        fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
            assert!(!self.panic, "degenerate range");
            root.draw(&Rectangle::new(
                [(5, 5), (20, 20)],
                RGBColor(128, 128, 128).filled(),
            ))
            .map_err(|e| draw_error("square", e))
        }
    }

    #[test]
    fn png_and_svg_are_written_atomically_and_match_the_in_memory_rendering() {
        let d = tempfile::tempdir().unwrap();
        let dir = OutputDir::create(d.path(), false).unwrap();
        let fig = Square { panic: false };
        write_png_svg(&dir, "sq.png", "sq.svg", &fig).unwrap();
        let r = render(&fig).unwrap();
        assert!(r.png.starts_with(b"\x89PNG\r\n\x1a\n"));
        assert_eq!(std::fs::read(d.path().join("sq.png")).unwrap(), r.png);
        assert_eq!(
            std::fs::read_to_string(d.path().join("sq.svg")).unwrap(),
            r.svg
        );
        assert!(r.svg.contains("#808080"), "{}", r.svg);
        // no overwrite without force, and no temporary file left behind
        assert!(matches!(
            write_png(&fig, &d.path().join("sq.png"), false),
            Err(Error::OutputExists { .. })
        ));
        let mut names: Vec<String> = std::fs::read_dir(d.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(names, ["sq.png", "sq.svg"]);
    }

    #[test]
    fn a_panic_while_drawing_is_an_error_and_writes_nothing() {
        let d = tempfile::tempdir().unwrap();
        let dir = OutputDir::create(d.path(), false).unwrap();
        let e = write_png_svg(&dir, "sq.png", "sq.svg", &Square { panic: true }).unwrap_err();
        assert!(e.to_string().contains("square"), "{e}");
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0);
    }
}
