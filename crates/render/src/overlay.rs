//! Overlays drawn on the read-back frame: text (8×8 bitmap font, scaled) and the inset strip
//! chart of perceived cues with a cursor.

use font8x8::UnicodeFonts;

use crate::Frame;

fn blend(img: &mut Frame, x: i64, y: i64, c: [u8; 4]) {
    if x < 0 || y < 0 || x >= img.width() as i64 || y >= img.height() as i64 {
        return;
    }
    let p = img.get_pixel_mut(x as u32, y as u32);
    let a = c[3] as u32;
    for k in 0..3 {
        p.0[k] = ((c[k] as u32 * a + p.0[k] as u32 * (255 - a)) / 255) as u8;
    }
    p.0[3] = 255;
}

/// A filled rectangle, alpha-blended.
pub fn rect(img: &mut Frame, x: i64, y: i64, w: i64, h: i64, c: [u8; 4]) {
    for j in y..y + h {
        for i in x..x + w {
            blend(img, i, j, c);
        }
    }
}

/// Text at (x, y) (top left), `scale` pixels per font pixel; returns the width drawn.
pub fn text(img: &mut Frame, x: i64, y: i64, s: &str, scale: i64, c: [u8; 4]) -> i64 {
    let mut cx = x;
    for ch in s.chars() {
        let glyph = font8x8::BASIC_FONTS
            .get(ch)
            .or_else(|| font8x8::LATIN_FONTS.get(ch))
            .or_else(|| font8x8::GREEK_FONTS.get(ch))
            .unwrap_or([0; 8]);
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8 {
                if bits & (1 << col) != 0 {
                    rect(
                        img,
                        cx + col * scale,
                        y + row as i64 * scale,
                        scale,
                        scale,
                        c,
                    );
                }
            }
        }
        cx += 8 * scale;
    }
    cx - x
}

fn line(img: &mut Frame, (x0, y0): (f64, f64), (x1, y1): (f64, f64), c: [u8; 4]) {
    let n = ((x1 - x0).abs().max((y1 - y0).abs()).ceil() as usize).max(1);
    for k in 0..=n {
        let t = k as f64 / n as f64;
        let (x, y) = (x0 + (x1 - x0) * t, y0 + (y1 - y0) * t);
        blend(img, x.round() as i64, y.round() as i64, c);
        blend(img, x.round() as i64, y.round() as i64 + 1, c);
    }
}

/// One trace of a strip chart.
pub struct Trace<'a> {
    pub label: &'a str,
    pub values: &'a [f64],
    pub color: [u8; 4],
}

/// A strip chart in the box (x, y, w, h): every trace over its whole length, a shared symmetric
/// scale, a zero line and a cursor at sample `cursor`.
pub fn strip_chart(
    img: &mut Frame,
    (x, y, w, h): (i64, i64, i64, i64),
    title: &str,
    traces: &[Trace],
    cursor: usize,
) {
    rect(img, x, y, w, h, [10, 12, 16, 170]);
    let n = traces.iter().map(|t| t.values.len()).max().unwrap_or(0);
    let peak = traces
        .iter()
        .flat_map(|t| t.values.iter())
        .fold(0.0f64, |a, v| a.max(v.abs()))
        .max(0.1);
    let label_h = 14;
    let (px, py, pw, ph) = (x + 6, y + label_h + 4, w - 12, h - label_h - 10);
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
        [120, 120, 120, 200],
    );
    for t in traces {
        let step = (t.values.len() / pw.max(1) as usize).max(1);
        let mut prev: Option<(f64, f64)> = None;
        for k in (0..t.values.len()).step_by(step) {
            let p = to_xy(k, t.values[k]);
            if let Some(q) = prev {
                line(img, q, p, t.color);
            }
            prev = Some(p);
        }
    }
    let (cx, _) = to_xy(cursor.min(n.saturating_sub(1)), 0.0);
    line(
        img,
        (cx, py as f64),
        (cx, (py + ph) as f64),
        [255, 255, 255, 230],
    );
    let mut lx = x + 6;
    lx += text(
        img,
        lx,
        y + 3,
        &format!("{title} ±{peak:.1}  "),
        1,
        [230, 230, 230, 255],
    );
    for t in traces {
        lx += text(img, lx, y + 3, &format!("{} ", t.label), 1, t.color);
    }
}
