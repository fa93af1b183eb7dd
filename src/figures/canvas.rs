//! Rendering one figure twice, into an SVG document and into an RGB bitmap encoded as PNG, and
//! writing each file whole or not at all. Text is set in DejaVu Sans, which the `dejavu` crate
//! embeds: plotters' `ab_glyph` feature measures it and `typeset.rs` rasterises it, so no system
//! font library (fontconfig, freetype) is involved and a fresh machine builds and draws the same
//! pixels. The SVG names the family `sans-serif` and leaves the choice of glyphs to its viewer.
//!
//! Also the title block every figure starts with, so that all of them read alike.

use std::path::{Path, PathBuf};

use plotters::backend::RGBPixel;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::register_font;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::Written;
use super::typeset::Typeset;
use crate::error::{Error, Result};

/// What drawing returns: plotters' backend errors, boxed (the caller names the file).
pub(super) type Drawn<T = ()> = std::result::Result<T, Box<dyn std::error::Error>>;

/// A plotters backend whose errors can be boxed (both the SVG and the bitmap backend).
pub(super) trait Backend: DrawingBackend<ErrorType: 'static> {}

impl<B: DrawingBackend<ErrorType: 'static>> Backend for B {}

/// One figure: its file stem, its size and how to draw it on any backend.
pub(super) trait Figure {
    /// The paper's figure it regenerates, for example `Fig. 2`.
    fn figure(&self) -> &'static str;
    /// The file name without extension.
    fn stem(&self) -> &'static str;
    /// Width and height in pixels.
    fn size(&self) -> (u32, u32);
    /// Draws the figure on a white area of [`Figure::size`].
    fn draw<DB: Backend>(&self, root: &DrawingArea<DB, Shift>) -> Drawn;
}

/// The font family every text uses.
pub(super) const FAMILY: &str = "sans-serif";

/// Registers DejaVu Sans (regular and bold) as `sans-serif` for the bitmap's text.
pub(super) fn register_fonts() -> Result<()> {
    let fail = |style: &str| Error::Figure {
        file: PathBuf::from("DejaVuSans"),
        message: format!("the embedded {style} font does not load"),
    };
    register_font(FAMILY, FontStyle::Normal, dejavu::sans::regular()).map_err(|_| fail("regular"))?;
    register_font(FAMILY, FontStyle::Bold, dejavu::sans::bold()).map_err(|_| fail("bold"))
}

/// A text style of the figures' family.
pub(super) fn font(size: f64) -> TextStyle<'static> {
    (FAMILY, size).into_font().color(&BLACK)
}

/// A bold text style.
pub(super) fn bold(size: f64) -> TextStyle<'static> {
    (FAMILY, size, FontStyle::Bold).into_font().color(&BLACK)
}

/// Draws the title (bold) and lines of explanation under it; returns the area below.
pub(super) fn titled<DB: Backend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    lines: &[&str],
) -> Drawn<DrawingArea<DB, Shift>> {
    let (top, rest) = root.split_vertically(52 + 22 * lines.len() as i32);
    let (w, _) = top.dim_in_pixel();
    let centred = |style: TextStyle<'static>| style.pos(Pos::new(HPos::Center, VPos::Top));
    top.draw_text(title, &centred(bold(24.0)), (w as i32 / 2, 12))?;
    let grey = centred(font(16.0).color(&RGBColor(60, 60, 60)));
    for (i, line) in lines.iter().enumerate() {
        top.draw_text(line, &grey, (w as i32 / 2, 46 + 22 * i as i32))?;
    }
    Ok(rest)
}

/// Renders `fig` as `<stem>.svg` and `<stem>.png` in `out` and appends both to `files`.
pub(super) fn write<F: Figure>(out: &Path, fig: &F, files: &mut Vec<Written>) -> Result<()> {
    let (width, height) = fig.size();
    let svg_path = out.join(format!("{}.svg", fig.stem()));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        draw_on(&root, fig).map_err(|e| failed(&svg_path, &*e))?;
    }
    files.push(write_file(fig, svg_path, "svg", svg.as_bytes())?);

    let png_path = out.join(format!("{}.png", fig.stem()));
    let mut rgb = vec![0u8; width as usize * height as usize * 3];
    {
        let bitmap = BitMapBackend::<RGBPixel>::with_buffer_and_format(&mut rgb, (width, height))
            .map_err(|e| failed(&png_path, &e))?;
        let root = Typeset::new(bitmap).map_err(|e| failed(&png_path, &e))?.into_drawing_area();
        draw_on(&root, fig).map_err(|e| failed(&png_path, &*e))?;
    }
    let png = encode_png(&rgb, (width, height)).map_err(|e| failed(&png_path, &e))?;
    files.push(write_file(fig, png_path, "png", &png)?);
    Ok(())
}

fn draw_on<DB: Backend, F: Figure>(root: &DrawingArea<DB, Shift>, fig: &F) -> Drawn {
    root.fill(&WHITE)?;
    fig.draw(root)?;
    root.present()?;
    Ok(())
}

fn failed(file: &Path, e: &dyn std::error::Error) -> Error {
    Error::Figure { file: file.to_path_buf(), message: e.to_string() }
}

/// An 8-bit RGB PNG of the bitmap.
fn encode_png(rgb: &[u8], (width, height): (u32, u32)) -> std::result::Result<Vec<u8>, png::EncodingError> {
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::High);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    Ok(bytes)
}

fn write_file<F: Figure>(fig: &F, path: PathBuf, format: &'static str, bytes: &[u8]) -> Result<Written> {
    crate::output::write_atomically(&path, |w| w.write_all(bytes))?;
    let (width, height) = fig.size();
    Ok(Written { figure: fig.figure(), path, format, bytes: bytes.len() as u64, width, height })
}
