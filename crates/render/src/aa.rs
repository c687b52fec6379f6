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
    /// Two 1× passes, jittered by (∓⅛, ∓¼) of a pixel, averaged in linear light: 2×
    /// supersampling, of edges and of shading (grid lines, shadow edges, highlights) alike.
    /// The samples lie apart in x and y both, mostly in y: the iso and follow views' edges (the
    /// ground, its grid, the rails) run within 30° of the horizontal.
    Ssaa2,
    /// Four samples a pixel, resolved.
    Msaa4,
}

impl Aa {
    /// Every mode, cheapest first.
    pub const ALL: [Aa; 4] = [Aa::Off, Aa::Fxaa, Aa::Ssaa2, Aa::Msaa4];

    /// The sub-pixel offsets (x right, y down, pixels) of the passes a frame averages.
    pub fn jitter(self) -> &'static [[f32; 2]] {
        match self {
            Aa::Ssaa2 => &[[-0.125, -0.25], [0.125, 0.25]],
            Aa::Off | Aa::Fxaa | Aa::Msaa4 => &[[0.0, 0.0]],
        }
    }

    /// Samples per pixel of the main pass.
    pub fn samples(self) -> u32 {
        match self {
            Aa::Msaa4 => 4,
            Aa::Off | Aa::Fxaa | Aa::Ssaa2 => 1,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Aa::Off => "off",
            Aa::Fxaa => "fxaa",
            Aa::Ssaa2 => "ssaa2",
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
            .ok_or_else(|| RenderError::Aa(format!("`{s}`: fix: use fxaa, ssaa2, msaa4 or off")))
    }
}

/// For each pair of 8-bit sRGB codes `(a, b)`, at `a << 8 | b`: the code of their mean in
/// linear light.
pub(crate) fn average_table() -> Vec<u8> {
    let lut = linear_lut();
    let enc = SrgbEncoder::new();
    (0..1usize << 16)
        .map(|i| enc.encode(0.5 * (lut[i >> 8] + lut[i & 0xff])))
        .collect()
}

/// `dst`'s RGB replaced by its mean with `src`'s in linear light, by `table`
/// ([`average_table`]); alpha stays `dst`'s.
pub(crate) fn average_into(dst: &mut [u8], src: &[u8], table: &[u8]) {
    for (d, s) in dst.chunks_exact_mut(4).zip(src.chunks_exact(4)) {
        for c in 0..3 {
            d[c] = table[(d[c] as usize) << 8 | s[c] as usize];
        }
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

/// FXAA's thresholds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FxaaTuning {
    /// Below this contrast (luma, 0–1) a pixel is left alone: flat shading.
    pub edge_min: f32,
    /// ... or below this share of its brightest neighbour.
    pub edge_rel: f32,
    /// How much of the sub-pixel blend (thin features) is applied.
    pub subpixel: f32,
}

impl FxaaTuning {
    pub const DEFAULT: FxaaTuning = FxaaTuning {
        edge_min: 0.0156,
        edge_rel: 0.031,
        subpixel: 0.25,
    };
}
/// How far each step of the search along an edge advances, pixels (FXAA 3.11's quality
/// preset 12 less its last steps: the edges here are short).
const STEPS: [f32; 10] = [1.0, 1.0, 1.0, 1.0, 1.5, 2.0, 2.0, 2.0, 4.0, 8.0];

/// Buffers the FXAA filter reuses from frame to frame.
#[derive(Debug, Default)]
pub struct FxaaScratch {
    luma: Vec<f32>,
    source: Vec<u8>,
    candidates: Vec<u32>,
}

/// The FXAA edge filter (after Lottes' FXAA 3.11, quality preset), in place, on the CPU: where
/// a pixel's local contrast crosses a threshold it finds the edge's direction and its ends
/// along it, and blends the pixel with its neighbour across the edge by the coverage the edge
/// would have given it; thin features get a sub-pixel blend. Pixels away from edges keep their
/// bytes. Done on the read-back frame because lavapipe runs a shader's branches for every
/// pixel: the same filter as a fragment pass cost more than MSAA 4×.
pub fn fxaa(img: &mut Frame, scratch: &mut FxaaScratch) {
    fxaa_tuned(img, scratch, &FxaaTuning::DEFAULT)
}

/// [`fxaa`] with thresholds `tune`.
pub fn fxaa_tuned(img: &mut Frame, scratch: &mut FxaaScratch, tune: &FxaaTuning) {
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
    let enc = SrgbEncoder::new();
    let luma = Luma {
        v: &scratch.luma,
        w,
        h,
    };
    let out: &mut [u8] = img;
    for y in 0..h {
        let row = |j: usize| &scratch.luma[j * w..(j + 1) * w];
        let (up, mid, down) = (row(y.saturating_sub(1)), row(y), row((y + 1).min(h - 1)));
        edge_candidates(up, mid, down, tune, &mut scratch.candidates);
        for &x in &scratch.candidates {
            let x = x as usize;
            if let Some((to, t)) = fxaa_blend(&luma, x as i64, y as i64, tune) {
                let k = 4 * (y * w + x);
                let src = &scratch.source;
                for i in 0..3 {
                    let v =
                        lut[src[k + i] as usize] * (1.0 - t) + lut[src[4 * to + i] as usize] * t;
                    out[k + i] = enc.encode(v);
                }
            }
        }
    }
}

/// The pixels of a row whose contrast with their 4 neighbours crosses FXAA's threshold (the
/// cheap test first, on plain slices and without branches: most pixels are not on an edge).
fn edge_candidates(up: &[f32], mid: &[f32], down: &[f32], tune: &FxaaTuning, out: &mut Vec<u32>) {
    let w = mid.len();
    out.clear();
    let max = |a: f32, b: f32| if a > b { a } else { b };
    let min = |a: f32, b: f32| if a < b { a } else { b };
    let crosses = |x: usize, l: f32, r: f32| {
        let lmax = max(max(max(mid[x], up[x]), max(down[x], l)), r);
        let lmin = min(min(min(mid[x], up[x]), min(down[x], l)), r);
        lmax - lmin >= max(tune.edge_min, lmax * tune.edge_rel)
    };
    if w < 3 {
        out.extend((0..w as u32).filter(|&x| {
            let x = x as usize;
            crosses(x, mid[x.saturating_sub(1)], mid[(x + 1).min(w - 1)])
        }));
        return;
    }
    if crosses(0, mid[0], mid[1]) {
        out.push(0);
    }
    // 32 pixels at a time into a bit mask, so that the test vectorises
    let mut x0 = 1;
    while x0 < w - 1 {
        let n = (w - 1 - x0).min(32);
        let mut mask = 0u32;
        for i in 0..n {
            let x = x0 + i;
            mask |= (crosses(x, mid[x - 1], mid[x + 1]) as u32) << i;
        }
        while mask != 0 {
            out.push((x0 + mask.trailing_zeros() as usize) as u32);
            mask &= mask - 1;
        }
        x0 += n;
    }
    if crosses(w - 1, mid[w - 2], mid[w - 1]) {
        out.push(w as u32 - 1);
    }
}

fn linear_lut() -> [f32; 256] {
    std::array::from_fn(|v| to_linear(v as u8))
}

/// Linear light (0–1) to 8-bit sRGB without a `powf` a pixel: the code whose interval holds
/// the value, by bisection over the linear values half-way between neighbouring codes.
struct SrgbEncoder {
    /// `mids[k]`: linear light half-way (in sRGB) between codes k and k + 1.
    mids: [f32; 255],
}

impl SrgbEncoder {
    fn new() -> Self {
        Self {
            mids: std::array::from_fn(|k| {
                let s = (k as f64 + 0.5) / 255.0;
                let v = if s <= 0.040_45 {
                    s / 12.92
                } else {
                    ((s + 0.055) / 1.055).powf(2.4)
                };
                v as f32
            }),
        }
    }

    fn encode(&self, v: f32) -> u8 {
        self.mids.partition_point(|&m| m < v) as u8
    }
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
fn fxaa_blend(l: &Luma, x: i64, y: i64, tune: &FxaaTuning) -> Option<(usize, f32)> {
    let lc = l.at(x, y);
    let (ln, ls, le, lw) = (
        l.at(x, y - 1),
        l.at(x, y + 1),
        l.at(x + 1, y),
        l.at(x - 1, y),
    );
    let lmax = lc.max(ln).max(ls).max(le).max(lw);
    let range = lmax - lc.min(ln).min(ls).min(le).min(lw);
    if range < tune.edge_min.max(lmax * tune.edge_rel) {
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
    let t = pixel_offset.max(s2 * s2 * tune.subpixel);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_srgb_encoder_inverts_the_decoding_and_agrees_with_srgb8() {
        let enc = SrgbEncoder::new();
        for k in 0..=255u8 {
            assert_eq!(enc.encode(to_linear(k)), k);
        }
        for i in 0..=1000 {
            let v = i as f32 / 1000.0;
            let want = crate::srgb8([v, 0.0, 0.0, 1.0])[0];
            assert!(enc.encode(v).abs_diff(want) <= 1, "{v}");
        }
    }

    #[test]
    fn the_average_table_gives_the_mean_of_two_codes_in_linear_light() {
        let table = average_table();
        for (a, b) in [
            (0u8, 255u8),
            (255, 0),
            (30, 220),
            (128, 128),
            (1, 2),
            (200, 10),
        ] {
            let mean = 0.5 * (to_linear(a) + to_linear(b));
            let want = crate::srgb8([mean, 0.0, 0.0, 1.0])[0];
            let got = table[(a as usize) << 8 | b as usize];
            assert!(got.abs_diff(want) <= 1, "{a} {b}: {got} against {want}");
        }
        let mut dst = [0u8, 255, 30, 77, 128, 1, 200, 9];
        average_into(&mut dst, &[255, 0, 220, 3, 128, 2, 10, 250], &table);
        // alpha stays the first image's
        assert_eq!((dst[3], dst[7]), (77, 9));
        assert_eq!(dst[0], dst[1]);
        assert_eq!(dst[4], 128);
    }

    #[test]
    fn the_row_test_finds_the_pixels_the_per_pixel_contrast_test_finds() {
        let (w, h) = (77usize, 5usize);
        // flat runs of 8 pixels with steps between them, and ripples below the threshold
        let luma: Vec<f32> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                let step = if (x / 8 + y / 3) % 3 == 0 { 0.6 } else { 0.2 };
                step + if x % 5 == 0 { 0.005 } else { 0.0 }
            })
            .collect();
        let t = FxaaTuning::DEFAULT;
        let mut got = Vec::new();
        let mut found = 0;
        for y in 1..h - 1 {
            let row = |j: usize| &luma[j * w..(j + 1) * w];
            edge_candidates(row(y - 1), row(y), row(y + 1), &t, &mut got);
            let want: Vec<u32> = (0..w)
                .filter(|&x| {
                    let n = [
                        luma[y * w + x],
                        luma[(y - 1) * w + x],
                        luma[(y + 1) * w + x],
                        luma[y * w + x.saturating_sub(1)],
                        luma[y * w + (x + 1).min(w - 1)],
                    ];
                    let hi = n.iter().cloned().fold(f32::MIN, f32::max);
                    let lo = n.iter().cloned().fold(f32::MAX, f32::min);
                    hi - lo >= t.edge_min.max(hi * t.edge_rel)
                })
                .map(|x| x as u32)
                .collect();
            assert_eq!(got, want, "row {y}");
            found += want.len();
        }
        // the field has edges and flat pixels both
        assert!(found > 0 && found < w * (h - 2), "{found}");
    }

    /// A dark half-plane under a light one, the edge through (0, 40) rising 1 in 7: each
    /// pixel's exact share of the dark side (by 64 × 64 samples), and the aliased frame (the
    /// colour at the pixel's centre).
    fn slanted_edge() -> (Frame, Vec<f32>) {
        let (w, h) = (96u32, 64u32);
        let dark = |x: f32, y: f32| y > 40.0 - x / 7.0;
        let n = 64;
        let cover: Vec<f32> = (0..w * h)
            .map(|i| {
                let (px, py) = ((i % w) as f32, (i / w) as f32);
                let inside = (0..n * n)
                    .filter(|k| {
                        let sx = px + ((k % n) as f32 + 0.5) / n as f32;
                        let sy = py + ((k / n) as f32 + 0.5) / n as f32;
                        dark(sx, sy)
                    })
                    .count();
                inside as f32 / (n * n) as f32
            })
            .collect();
        let img = Frame::from_fn(w, h, |x, y| {
            let v = if dark(x as f32 + 0.5, y as f32 + 0.5) {
                30
            } else {
                220
            };
            image::Rgba([v, v, v, 255])
        });
        (img, cover)
    }

    #[test]
    fn fxaa_brings_a_slanted_edge_closer_to_its_exact_coverage_and_leaves_flat_pixels() {
        let (aliased, cover) = slanted_edge();
        let (lo, hi) = (to_linear(30), to_linear(220));
        let exact = Frame::from_fn(aliased.width(), aliased.height(), |x, y| {
            let c = cover[(y * aliased.width() + x) as usize];
            let v = lo * c + hi * (1.0 - c);
            image::Rgba(crate::srgb8([v, v, v, 1.0]))
        });
        let mut f = aliased.clone();
        fxaa(&mut f, &mut FxaaScratch::default());
        let (e_off, e_fxaa) = (
            aa_error(&aliased, &exact).unwrap(),
            aa_error(&f, &exact).unwrap(),
        );
        assert!(
            e_fxaa < 0.6 * e_off,
            "fxaa {e_fxaa:.3} against off {e_off:.3}"
        );
        // two pixels or more from the edge, nothing changes
        for (x, y, p) in f.enumerate_pixels() {
            let d = (y as f32 + 0.5 - (40.0 - (x as f32 + 0.5) / 7.0)).abs();
            if d > 2.0 {
                assert_eq!(p, aliased.get_pixel(x, y), "({x}, {y})");
            }
        }
    }
}
