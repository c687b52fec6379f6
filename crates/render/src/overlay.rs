//! Overlays drawn on the read-back frame: text (8×8 bitmap font, drawn at any whole glyph size
//! by nearest sampling) and the inset strip chart of perceived cues with a cursor. Sizes are
//! the caller's: the review scales them with the frame (see `review::overlay_layout`). Nothing
//! here allocates: text is drawn from chars as they come, numbers formatted on the stack.

use font8x8::UnicodeFonts;

use crate::Frame;

fn blend(img: &mut Frame, x: i64, y: i64, c: [u8; 4]) {
    if x < 0 || y < 0 || x >= img.width() as i64 || y >= img.height() as i64 {
        return;
    }
    let p = img.get_pixel_mut(x as u32, y as u32);
    let a = c[3] as u32;
    for (d, s) in p.0.iter_mut().zip(c).take(3) {
        *d = ((s as u32 * a + *d as u32 * (255 - a)) / 255) as u8;
    }
    p.0[3] = 255;
}

/// A filled rectangle, alpha-blended.
pub fn rect(img: &mut Frame, x: i64, y: i64, w: i64, h: i64, c: [u8; 4]) {
    let (x0, y0) = (x.max(0), y.max(0));
    let (x1, y1) = (
        (x + w).min(img.width() as i64),
        (y + h).min(img.height() as i64),
    );
    for j in y0..y1 {
        for i in x0..x1 {
            blend(img, i, j, c);
        }
    }
}

/// The width of `s` in glyphs of `px` pixels.
pub fn text_width(s: &str, px: i64) -> i64 {
    s.chars().count() as i64 * px
}

/// Text at (x, y) (top left) in glyphs `px` pixels square (8: the font's own size); returns the
/// width drawn.
pub fn text(img: &mut Frame, x: i64, y: i64, s: &str, px: i64, c: [u8; 4]) -> i64 {
    text_chars(img, x, y, s.chars(), px, c)
}

/// [`text`] of the chars `chars` yields.
pub fn text_chars(
    img: &mut Frame,
    x: i64,
    y: i64,
    chars: impl Iterator<Item = char>,
    px: i64,
    c: [u8; 4],
) -> i64 {
    if px <= 0 {
        return 0;
    }
    let mut cx = x;
    for ch in chars {
        let glyph = font8x8::BASIC_FONTS
            .get(ch)
            .or_else(|| font8x8::LATIN_FONTS.get(ch))
            .or_else(|| font8x8::GREEK_FONTS.get(ch))
            .unwrap_or([0; 8]);
        for j in 0..px {
            let bits = glyph[(j * 8 / px) as usize];
            for i in 0..px {
                if bits & (1 << (i * 8 / px)) != 0 {
                    blend(img, cx + i, y + j, c);
                }
            }
        }
        cx += px;
    }
    cx - x
}

fn line(img: &mut Frame, (x0, y0): (f64, f64), (x1, y1): (f64, f64), thick: i64, c: [u8; 4]) {
    let n = ((x1 - x0).abs().max((y1 - y0).abs()).ceil() as usize).max(1);
    for k in 0..=n {
        let t = k as f64 / n as f64;
        let (x, y) = (x0 + (x1 - x0) * t, y0 + (y1 - y0) * t);
        for d in 0..thick.max(1) {
            blend(img, x.round() as i64, y.round() as i64 + d, c);
        }
    }
}

/// One trace of a strip chart.
pub struct Trace<'a> {
    pub label: &'a str,
    pub values: &'a [f64],
    pub color: [u8; 4],
}

/// Text formatted into `N` bytes on the stack (cut at a char boundary when longer).
pub struct StackStr<const N: usize> {
    buf: [u8; N],
    len: usize,
}

impl<const N: usize> StackStr<N> {
    pub fn format(args: std::fmt::Arguments) -> Self {
        let mut s = Self {
            buf: [0; N],
            len: 0,
        };
        // a cut is the only error, and the text up to it stays
        let _ = std::fmt::Write::write_fmt(&mut s, args);
        s
    }

    pub fn as_str(&self) -> &str {
        std::str::from_utf8(&self.buf[..self.len]).unwrap_or("")
    }
}

impl<const N: usize> std::fmt::Write for StackStr<N> {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        let room = N - self.len;
        let mut take = s.len().min(room);
        while !s.is_char_boundary(take) {
            take -= 1;
        }
        self.buf[self.len..self.len + take].copy_from_slice(&s.as_bytes()[..take]);
        self.len += take;
        if take < s.len() {
            return Err(std::fmt::Error);
        }
        Ok(())
    }
}

/// Sizes inside a strip chart, pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChartStyle {
    /// Glyph size of the title line; 0 draws none.
    pub label_px: i64,
    /// Trace thickness.
    pub line_px: i64,
    /// Padding inside the box.
    pub pad: i64,
}

impl Default for ChartStyle {
    /// The 1280×720 sizes.
    fn default() -> Self {
        Self {
            label_px: 8,
            line_px: 2,
            pad: 6,
        }
    }
}

/// A strip chart in the box (x, y, w, h), nothing drawn outside it: every trace over its whole
/// length, a shared symmetric scale, a zero line and a cursor at sample `cursor`.
pub fn strip_chart<'a>(
    img: &mut Frame,
    (x, y, w, h): (i64, i64, i64, i64),
    title: &str,
    traces: impl Iterator<Item = Trace<'a>> + Clone,
    cursor: usize,
    style: ChartStyle,
) {
    rect(img, x, y, w, h, [10, 12, 16, 170]);
    let n = traces.clone().map(|t| t.values.len()).max().unwrap_or(0);
    let peak = traces
        .clone()
        .flat_map(|t| t.values.iter())
        .fold(0.0f64, |a, v| a.max(v.abs()))
        .max(0.1);
    let pad = style.pad.max(1);
    let label_h = if style.label_px > 0 {
        style.label_px + pad
    } else {
        0
    };
    let thick = style.line_px.max(1);
    let (px, py, pw, ph) = (
        x + pad,
        y + pad + label_h,
        (w - 2 * pad).max(1),
        (h - 2 * pad - label_h - thick).max(1),
    );
    let to_xy = |k: usize, v: f64| {
        (
            px as f64 + k as f64 / (n.max(2) - 1) as f64 * pw as f64,
            py as f64 + ph as f64 * (0.5 - 0.5 * v / peak),
        )
    };
    line(
        img,
        (px as f64, py as f64 + ph as f64 / 2.0),
        ((px + pw) as f64, py as f64 + ph as f64 / 2.0),
        1,
        [120, 120, 120, 200],
    );
    for t in traces.clone() {
        let step = (t.values.len() / pw.max(1) as usize).max(1);
        let mut prev: Option<(f64, f64)> = None;
        for k in (0..t.values.len()).step_by(step) {
            let p = to_xy(k, t.values[k]);
            if let Some(q) = prev {
                line(img, q, p, thick, t.color);
            }
            prev = Some(p);
        }
    }
    let (cx, _) = to_xy(cursor.min(n.saturating_sub(1)), 0.0);
    line(
        img,
        (cx, py as f64),
        (cx, (py + ph) as f64),
        1,
        [255, 255, 255, 230],
    );
    if style.label_px > 0 {
        // the title line, cut at the box's right edge
        let mut lx = x + pad;
        let room = |lx: i64| ((x + w - pad - lx) / style.label_px).max(0) as usize;
        // room for any finite f64 at one decimal (309 digits)
        let scale = StackStr::<330>::format(format_args!(" ±{peak:.1}  "));
        let head = title.chars().chain(scale.as_str().chars());
        let white = [230, 230, 230, 255];
        lx += text_chars(img, lx, y + pad, head.take(room(lx)), style.label_px, white);
        for t in traces {
            let label = t.label.chars().chain([' ']).take(room(lx));
            lx += text_chars(img, lx, y + pad, label, style.label_px, t.color);
        }
    }
}
