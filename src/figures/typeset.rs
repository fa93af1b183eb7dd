//! The bitmap backend with its text set properly. plotters 0.3.7's `ab_glyph` text drops each
//! glyph's left side bearing (it places the glyph's pixel box at the pen position), so letters
//! with a bearing crowd their left neighbour ("claim" reads "daim"). This wrapper delegates every
//! drawing call to the inner backend except `draw_text`, which rasterises the same glyphs with
//! ab_glyph at their true positions, in the same layout box as plotters' estimate (advance widths
//! and kerning; the baseline half the size below the box's top), so anchors, rotations and label
//! areas are unchanged. The SVG backend leaves glyphs to the viewer and needs none of this.

use ab_glyph::{Font, FontRef, ScaleFont, point};
use plotters::backend::{BitMapBackend, DrawingBackend};
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind, FontStyle,
};

type Failed<E> = DrawingErrorKind<E>;

/// A bitmap backend whose text is set with the embedded DejaVu Sans.
pub(super) struct Typeset<'a> {
    inner: BitMapBackend<'a>,
    regular: FontRef<'static>,
    bold: FontRef<'static>,
}

impl<'a> Typeset<'a> {
    /// Wraps `inner`; fails if an embedded font does not parse.
    pub fn new(inner: BitMapBackend<'a>) -> Result<Self, ab_glyph::InvalidFont> {
        let regular = FontRef::try_from_slice(dejavu::sans::regular())?;
        let bold = FontRef::try_from_slice(dejavu::sans::bold())?;
        Ok(Typeset { inner, regular, bold })
    }
}

impl DrawingBackend for Typeset<'_> {
    type ErrorType = <BitMapBackend<'static> as DrawingBackend>::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }

    fn ensure_prepared(&mut self) -> Result<(), Failed<Self::ErrorType>> {
        self.inner.ensure_prepared()
    }

    fn present(&mut self) -> Result<(), Failed<Self::ErrorType>> {
        self.inner.present()
    }

    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), Failed<Self::ErrorType>> {
        self.inner.draw_pixel(point, color)
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), Failed<Self::ErrorType>> {
        self.inner.draw_line(from, to, style)
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), Failed<Self::ErrorType>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), Failed<Self::ErrorType>> {
        self.inner.draw_path(path, style)
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), Failed<Self::ErrorType>> {
        self.inner.draw_circle(center, radius, style, fill)
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), Failed<Self::ErrorType>> {
        self.inner.fill_polygon(vert, style)
    }

    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), Failed<Self::ErrorType>> {
        self.inner.blit_bitmap(pos, size, src)
    }

    /// The text in plotters' layout box, each glyph at its pen position plus its bearing.
    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), Failed<Self::ErrorType>> {
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        let ((min_x, min_y), (max_x, max_y)) =
            style.layout_box(text).map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
        let dx = match style.anchor().h_pos {
            HPos::Left => 0,
            HPos::Right => min_x - max_x,
            HPos::Center => (min_x - max_x) / 2,
        };
        let dy = match style.anchor().v_pos {
            VPos::Top => 0,
            VPos::Center => (min_y - max_y) / 2,
            VPos::Bottom => min_y - max_y,
        };
        let font = if matches!(style.style(), FontStyle::Bold) { &self.bold } else { &self.regular };
        let size = style.size() as f32;
        let scaled = font.as_scaled(size);
        let (transform, (w, h)) = (style.transform(), self.get_size());
        let (mut caret, mut previous) = (0.0f32, None);
        let mut pixels = Vec::new();
        for c in text.chars() {
            let id = scaled.glyph_id(c);
            if let Some(p) = previous {
                caret += scaled.kern(p, id);
            }
            previous = Some(id);
            let glyph = id.with_scale_and_position(size, point(caret, 0.0));
            caret += scaled.h_advance(id);
            let Some(outline) = font.outline_glyph(glyph) else { continue };
            // The pixel box's corner is whole; one offset per glyph keeps its rows contiguous.
            let b = outline.px_bounds();
            let (left, top) = (b.min.x.floor() as i32, (size / 2.0 + b.min.y).floor() as i32);
            outline.draw(|x, y, coverage| pixels.push((left + x as i32, top + y as i32, coverage)));
        }
        for (gx, gy, coverage) in pixels {
            let (x, y) = transform.transform(gx + dx - min_x, gy + dy - min_y);
            let (x, y) = (pos.0 + x, pos.1 + y);
            if x >= 0 && y >= 0 && x < w as i32 && y < h as i32 {
                self.inner.draw_pixel(
                    (x, y),
                    BackendColor { alpha: color.alpha * f64::from(coverage), rgb: color.rgb },
                )?;
            }
        }
        Ok(())
    }
}
