//! Anti-aliasing: the modes a renderer offers, the FXAA post-process pass, and the quality
//! measure that compares them (the mean absolute difference of a frame from a supersampled
//! reference of the same frame).

use crate::camera::Camera;
use crate::gpu::{DrawList, Frame, Renderer};
use crate::RenderError;

/// How edges are anti-aliased.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Aa {
    /// One sample a pixel, no filter.
    Off,
    /// One sample a pixel, then the FXAA edge filter on the resolved image.
    Fxaa,
    /// Four samples a pixel, resolved.
    Msaa4,
}

impl Aa {
    /// Every mode, cheapest first.
    pub const ALL: [Aa; 3] = [Aa::Off, Aa::Fxaa, Aa::Msaa4];

    /// Samples per pixel of the main pass.
    pub fn samples(self) -> u32 {
        match self {
            Aa::Msaa4 => 4,
            Aa::Off | Aa::Fxaa => 1,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Aa::Off => "off",
            Aa::Fxaa => "fxaa",
            Aa::Msaa4 => "msaa4",
        }
    }
}

impl std::fmt::Display for Aa {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Aa {
    type Err = RenderError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Aa::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| RenderError::Aa(format!("`{s}`: fix: use fxaa, msaa4 or off")))
    }
}

/// The supersampling factor per axis of [`reference_frame`].
pub const REFERENCE_SCALE: u32 = 2;

/// `draw` seen by `camera` in a `width × height` frame, rendered at [`REFERENCE_SCALE`]× the
/// size with MSAA 4× (16 samples a final pixel) and box-filtered down in linear light: the
/// reference that [`aa_error`] measures every mode against. Grid lines keep their width in
/// final pixels.
pub fn reference_frame(
    width: u32,
    height: u32,
    camera: &Camera,
    draw: &DrawList,
) -> Result<Frame, RenderError> {
    let k = REFERENCE_SCALE;
    let mut r = Renderer::with_aa(width * k, height * k, Aa::Msaa4)?;
    r.grid_line_px = k as f32;
    Ok(downsample(&r.render(camera, draw)?, k))
}

fn to_linear(v: u8) -> f32 {
    let s = v as f32 / 255.0;
    if s <= 0.040_45 {
        s / 12.92
    } else {
        ((s + 0.055) / 1.055).powf(2.4)
    }
}

/// A `k × k` box filter in linear light (alpha averaged as it is).
pub fn downsample(img: &Frame, k: u32) -> Frame {
    let lut = linear_lut();
    let (w, h) = (img.width() / k, img.height() / k);
    let n = (k * k) as f32;
    Frame::from_fn(w, h, |x, y| {
        let mut sum = [0.0f32; 4];
        for j in 0..k {
            for i in 0..k {
                let p = img.get_pixel(x * k + i, y * k + j).0;
                for c in 0..3 {
                    sum[c] += lut[p[c] as usize];
                }
                sum[3] += p[3] as f32 / 255.0;
            }
        }
        let mut c = [sum[0] / n, sum[1] / n, sum[2] / n, sum[3] / n];
        c[3] = c[3].clamp(0.0, 1.0);
        image::Rgba(crate::srgb8(c))
    })
}

/// The mean absolute difference of the RGB channels of two frames of one size, on the 0–255
/// scale of their 8-bit sRGB values (alpha left out: the video drops it).
pub fn aa_error(frame: &Frame, reference: &Frame) -> Result<f64, RenderError> {
    if frame.dimensions() != reference.dimensions() {
        return Err(RenderError::Size(format!(
            "{:?} against a {:?} reference",
            frame.dimensions(),
            reference.dimensions()
        )));
    }
    let sum: u64 = frame
        .pixels()
        .zip(reference.pixels())
        .map(|(a, b)| (0..3).map(|c| a.0[c].abs_diff(b.0[c]) as u64).sum::<u64>())
        .sum();
    Ok(sum as f64 / (3 * frame.width() as u64 * frame.height() as u64).max(1) as f64)
}

/// Below this contrast (luma, 0–1) a pixel is left alone: flat shading.
const EDGE_MIN: f32 = 0.0156;
/// ... or below this share of its brightest neighbour.
const EDGE_REL: f32 = 0.063;
/// How much of the sub-pixel blend (thin features) is applied.
const SUBPIXEL: f32 = 0.25;
/// How far each step of the search along an edge advances, pixels (FXAA 3.11's quality
/// preset 12 less its last steps: the edges here are short).
const STEPS: [f32; 10] = [1.0, 1.0, 1.0, 1.0, 1.5, 2.0, 2.0, 2.0, 4.0, 8.0];

/// Buffers the FXAA filter reuses from frame to frame.
#[derive(Debug, Default)]
pub struct FxaaScratch {
    luma: Vec<f32>,
    source: Vec<u8>,
}

/// The FXAA edge filter (after Lottes' FXAA 3.11, quality preset), in place, on the CPU: where
/// a pixel's local contrast crosses a threshold it finds the edge's direction and its ends
/// along it, and blends the pixel with its neighbour across the edge by the coverage the edge
/// would have given it; thin features get a sub-pixel blend. Pixels away from edges keep their
/// bytes. Done on the read-back frame because lavapipe runs a shader's branches for every
/// pixel: the same filter as a fragment pass cost more than MSAA 4×.
pub fn fxaa(img: &mut Frame, scratch: &mut FxaaScratch) {
    let (w, h) = (img.width() as usize, img.height() as usize);
    scratch.source.clear();
    scratch.source.extend_from_slice(img.as_raw());
    scratch.luma.clear();
    scratch.luma.extend(
        img.as_raw()
            .chunks_exact(4)
            .map(|p| (0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32) / 255.0),
    );
    let lut = linear_lut();
    let luma = Luma {
        v: &scratch.luma,
        w,
        h,
    };
    let out: &mut [u8] = img;
    for y in 0..h {
        let row = |j: usize| &scratch.luma[j * w..(j + 1) * w];
        let (up, mid, down) = (row(y.saturating_sub(1)), row(y), row((y + 1).min(h - 1)));
        for x in 0..w {
            // the cheap test first, on plain slices: most pixels are not on an edge
            let (l, r) = (mid[x.saturating_sub(1)], mid[(x + 1).min(w - 1)]);
            let lmax = mid[x].max(up[x]).max(down[x]).max(l).max(r);
            let lmin = mid[x].min(up[x]).min(down[x]).min(l).min(r);
            if lmax - lmin < EDGE_MIN.max(lmax * EDGE_REL) {
                continue;
            }
            if let Some((to, t)) = fxaa_blend(&luma, x as i64, y as i64) {
                let k = 4 * (y * w + x);
                let src = &scratch.source;
                let c: [f32; 4] = std::array::from_fn(|i| {
                    if i == 3 {
                        1.0
                    } else {
                        lut[src[k + i] as usize] * (1.0 - t) + lut[src[4 * to + i] as usize] * t
                    }
                });
                let e = crate::srgb8(c);
                out[k..k + 3].copy_from_slice(&e[..3]);
            }
        }
    }
}

fn linear_lut() -> [f32; 256] {
    std::array::from_fn(|v| to_linear(v as u8))
}

/// A frame's luma (gamma-encoded, 0–1), read with clamping at the borders.
struct Luma<'a> {
    v: &'a [f32],
    w: usize,
    h: usize,
}

impl Luma<'_> {
    fn at(&self, x: i64, y: i64) -> f32 {
        let x = x.clamp(0, self.w as i64 - 1) as usize;
        let y = y.clamp(0, self.h as i64 - 1) as usize;
        self.v[y * self.w + x]
    }

    /// Bilinear, pixel centres at whole coordinates.
    fn lerp(&self, x: f32, y: f32) -> f32 {
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let top = self.at(x0, y0) * (1.0 - fx) + self.at(x0 + 1, y0) * fx;
        let bottom = self.at(x0, y0 + 1) * (1.0 - fx) + self.at(x0 + 1, y0 + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    }
}

/// Where FXAA blends pixel (x, y): the index of its neighbour across the edge and the share of
/// it; `None` away from edges.
fn fxaa_blend(l: &Luma, x: i64, y: i64) -> Option<(usize, f32)> {
    let lc = l.at(x, y);
    let (ln, ls, le, lw) = (
        l.at(x, y - 1),
        l.at(x, y + 1),
        l.at(x + 1, y),
        l.at(x - 1, y),
    );
    let lmax = lc.max(ln).max(ls).max(le).max(lw);
    let range = lmax - lc.min(ln).min(ls).min(le).min(lw);
    if range < EDGE_MIN.max(lmax * EDGE_REL) {
        return None;
    }
    let (lne, lnw) = (l.at(x + 1, y - 1), l.at(x - 1, y - 1));
    let (lse, lsw) = (l.at(x + 1, y + 1), l.at(x - 1, y + 1));
    let edge_h = (-2.0 * lw + lnw + lsw).abs()
        + 2.0 * (-2.0 * lc + ln + ls).abs()
        + (-2.0 * le + lne + lse).abs();
    let edge_v = (-2.0 * ln + lnw + lne).abs()
        + 2.0 * (-2.0 * lc + lw + le).abs()
        + (-2.0 * ls + lsw + lse).abs();
    // a horizontal edge: the neighbours across it are north and south
    let horizontal = edge_h >= edge_v;
    let (l1, l2) = if horizontal { (ln, ls) } else { (lw, le) };
    let (g1, g2) = (l1 - lc, l2 - lc);
    let steep1 = g1.abs() >= g2.abs();
    let g_scaled = 0.25 * g1.abs().max(g2.abs());
    let (step, local_avg) = if steep1 {
        (-1i64, 0.5 * (l1 + lc))
    } else {
        (1, 0.5 * (l2 + lc))
    };
    let edge = EdgeWalk {
        l,
        horizontal,
        across: if horizontal { y } else { x } as f32 + 0.5 * step as f32,
        local_avg,
        g_scaled,
    };
    let centre = if horizontal { x } else { y } as f32;
    let pixel_offset = edge.offset(centre, lc);
    let avg = (2.0 * (ln + ls + le + lw) + lne + lnw + lse + lsw) / 12.0;
    let s1 = ((avg - lc).abs() / range).clamp(0.0, 1.0);
    let s2 = (-2.0 * s1 + 3.0) * s1 * s1;
    let t = pixel_offset.max(s2 * s2 * SUBPIXEL);
    let (tx, ty) = if horizontal {
        (x, y + step)
    } else {
        (x + step, y)
    };
    let tx = tx.clamp(0, l.w as i64 - 1) as usize;
    let ty = ty.clamp(0, l.h as i64 - 1) as usize;
    (t > 0.0).then_some((ty * l.w + tx, t))
}

/// The search along an edge, half a pixel across from the centre.
struct EdgeWalk<'a> {
    l: &'a Luma<'a>,
    horizontal: bool,
    across: f32,
    local_avg: f32,
    g_scaled: f32,
}

impl EdgeWalk<'_> {
    fn end(&self, along: f32) -> f32 {
        let v = if self.horizontal {
            self.l.lerp(along, self.across)
        } else {
            self.l.lerp(self.across, along)
        };
        v - self.local_avg
    }

    /// The share of the neighbour across the edge that the pixel at `centre` (along the
    /// edge) takes: how far it sits from the edge's middle, towards its nearer end.
    fn offset(&self, centre: f32, lc: f32) -> f32 {
        let (mut a1, mut a2) = (centre - 1.0, centre + 1.0);
        let (mut e1, mut e2) = (self.end(a1), self.end(a2));
        let (mut done1, mut done2) = (e1.abs() >= self.g_scaled, e2.abs() >= self.g_scaled);
        for q in &STEPS[1..] {
            if done1 && done2 {
                break;
            }
            if !done1 {
                a1 -= q;
                e1 = self.end(a1);
                done1 = e1.abs() >= self.g_scaled;
            }
            if !done2 {
                a2 += q;
                e2 = self.end(a2);
                done2 = e2.abs() >= self.g_scaled;
            }
        }
        let (d1, d2) = (centre - a1, a2 - centre);
        let nearer_end = if d1 < d2 { e1 } else { e2 };
        // blend only when the nearer end goes the other way from the centre
        if (nearer_end < 0.0) != (lc < self.local_avg) {
            0.5 - d1.min(d2) / (d1 + d2)
        } else {
            0.0
        }
    }
}
