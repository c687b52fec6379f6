//! SVG plots: time plots of traces with dashed limit lines, the solve-time histogram. The title
//! and the legend share a row above the chart (the legend never covers a trace), the axes leave
//! room for their tick labels and descriptions (nothing clipped at the edges, nothing
//! overlapping).

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::ReportError;

/// Size of every plot, px.
pub(crate) const WIDTH: u32 = 560;
pub(crate) const HEIGHT: u32 = 232;
/// The row above the chart holding the title (left) and the legend (right), px.
const TITLE_ROW: u32 = 22;
/// Font sizes as plotters takes them (its SVG writes `size / 1.24` px).
const TITLE_FONT: f64 = 16.0;
const LABEL_FONT: f64 = 13.0;
/// Room for the tick labels and, below or beside them, the axis description, px.
const X_LABEL_AREA: u32 = 42;
const Y_LABEL_AREA: u32 = 70;
/// Right margin: half the width of the widest time tick label ("1000") and some.
const RIGHT_MARGIN: u32 = 26;

pub(crate) const LIMIT_RED: RGBColor = RGBColor(200, 0, 0);

/// Estimated width of `text` at `px` (SVG font size): 0.64 em per character, the width of a
/// digit in DejaVu Sans, the widest of the common sans-serif faces.
pub(crate) fn text_width(text: &str, px: f64) -> f64 {
    text.chars().count() as f64 * 0.64 * px
}

fn plot_err(e: impl std::fmt::Display) -> ReportError {
    ReportError::Plot(e.to_string())
}

/// One trace: its label, its own time axis, its values and its colour.
pub(crate) struct Trace<'a> {
    pub label: &'a str,
    pub x: &'a [f64],
    pub y: Vec<f64>,
    pub color: RGBColor,
}

/// A horizontal limit drawn as a dashed line (a pair of them shares one legend entry).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Limits {
    pub lower: f64,
    pub upper: f64,
}

/// A tick value with as many decimals as the axis span needs (no "-0", no 10 digits for a
/// near-constant trace).
pub(crate) fn tick_text(v: f64, span: f64) -> String {
    let v = if v.abs() < span.abs() * 1e-9 { 0.0 } else { v };
    if span >= 1e5 || (span > 0.0 && span < 1e-3) {
        return format!("{v:.1e}");
    }
    let decimals = (-(span / 10.0).log10()).ceil().clamp(0.0, 4.0) as usize;
    format!("{v:.decimals$}")
}

/// The runs of consecutive finite points of a trace: a gap where a value is not finite, so no
/// NaN or infinity reaches the SVG.
pub(crate) fn finite_runs(x: &[f64], y: &[f64]) -> Vec<Vec<(f64, f64)>> {
    let mut runs = vec![Vec::new()];
    for (a, b) in x.iter().zip(y) {
        if a.is_finite() && b.is_finite() {
            runs.last_mut().expect("one run at least").push((*a, *b));
        } else if !runs.last().expect("one run at least").is_empty() {
            runs.push(Vec::new());
        }
    }
    runs.retain(|r| !r.is_empty());
    runs
}

fn finite_range<'a>(values: impl Iterator<Item = &'a f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
    lo.is_finite().then_some((lo, hi))
}

/// What the legend shows for an entry: a solid line or a dashed one.
enum Swatch {
    Solid(RGBColor),
    Dashed(RGBColor),
}

/// The title at the left of the title row, the legend entries right-aligned beside it.
fn title_row(
    area: &DrawingArea<SVGBackend, Shift>,
    title: &str,
    legend: &[(String, Swatch)],
) -> Result<(), ReportError> {
    area.draw(&Text::new(
        title.to_string(),
        (6, 4),
        ("sans-serif", TITLE_FONT).into_font(),
    ))
    .map_err(plot_err)?;
    let font = ("sans-serif", LABEL_FONT).into_font();
    let px = LABEL_FONT / 1.24;
    let mut right = (WIDTH - RIGHT_MARGIN) as i32;
    for (label, swatch) in legend.iter().rev() {
        let left = right - 22 - text_width(label, px).ceil() as i32;
        let y = 11;
        match swatch {
            Swatch::Solid(c) => area
                .draw(&PathElement::new(
                    [(left, y), (left + 16, y)],
                    c.stroke_width(2),
                ))
                .map_err(plot_err)?,
            Swatch::Dashed(c) => {
                for k in 0..3 {
                    area.draw(&PathElement::new(
                        [(left + 6 * k, y), (left + 6 * k + 4, y)],
                        c.stroke_width(1),
                    ))
                    .map_err(plot_err)?;
                }
            }
        }
        area.draw(&Text::new(label.clone(), (left + 20, 5), font.clone()))
            .map_err(plot_err)?;
        right = left - 12;
    }
    Ok(())
}

/// A time plot: traces (each on its own time axis), dashed limit lines, `t [s]` below.
pub(crate) fn line_plot(
    title: &str,
    y_label: &str,
    traces: &[Trace],
    limits: Option<Limits>,
) -> Result<String, ReportError> {
    let limits = limits.filter(|l| l.lower.is_finite() && l.upper.is_finite());
    let (x0, x1) = finite_range(traces.iter().flat_map(|t| t.x.iter()))
        .map_or((0.0, 1.0), |(a, b)| (a, b.max(a + 1e-3)));
    let limit_values = limits.iter().flat_map(|l| [l.lower, l.upper]);
    let all: Vec<f64> = traces
        .iter()
        .flat_map(|t| t.y.iter().copied())
        .chain(limit_values)
        .collect();
    let (lo, hi) = finite_range(all.iter()).unwrap_or((-1.0, 1.0));
    let pad = ((hi - lo) * 0.08).max(1e-6 * hi.abs().max(lo.abs()).max(1.0));
    let (lo, hi) = (lo - pad, hi + pad);
    let mut legend: Vec<(String, Swatch)> = traces
        .iter()
        .map(|t| (t.label.to_string(), Swatch::Solid(t.color)))
        .collect();
    if limits.is_some() {
        legend.push(("limit".into(), Swatch::Dashed(LIMIT_RED)));
    }
    svg_plot(title, &legend, |chart| {
        let mut c = chart.build_cartesian_2d(x0..x1, lo..hi).map_err(plot_err)?;
        let x_fmt = |v: &f64| tick_text(*v, x1 - x0);
        let y_fmt = |v: &f64| tick_text(*v, hi - lo);
        c.configure_mesh()
            .x_labels(8)
            .y_labels(6)
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .label_style(("sans-serif", LABEL_FONT))
            .axis_desc_style(("sans-serif", LABEL_FONT))
            .x_desc("t [s]")
            .y_desc(y_label)
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(plot_err)?;
        if let Some(l) = limits {
            for v in [l.lower, l.upper] {
                c.draw_series(DashedLineSeries::new(
                    [(x0, v), (x1, v)],
                    6,
                    4,
                    LIMIT_RED.stroke_width(1),
                ))
                .map_err(plot_err)?;
            }
        }
        for t in traces {
            for run in finite_runs(t.x, &t.y) {
                c.draw_series(LineSeries::new(run, t.color.stroke_width(1)))
                    .map_err(plot_err)?;
            }
        }
        Ok(())
    })
}

/// An SVG page: white, the title row with its legend, and `draw` given the chart area below it
/// with the margins and label areas every plot shares.
fn svg_plot(
    title: &str,
    legend: &[(String, Swatch)],
    draw: impl FnOnce(&mut ChartBuilder<'_, '_, SVGBackend<'_>>) -> Result<(), ReportError>,
) -> Result<String, ReportError> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let (top, body) = root.split_vertically(TITLE_ROW);
        title_row(&top, title, legend)?;
        let mut chart = ChartBuilder::on(&body);
        chart
            .margin_left(4)
            .margin_right(RIGHT_MARGIN)
            .margin_top(4)
            .margin_bottom(4)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA);
        draw(&mut chart)?;
    }
    Ok(svg)
}

/// Solve times per tick on log-spaced bins from 1 µs to 100 ms, the tick budget as a red line.
pub(crate) fn histogram(
    title: &str,
    values_ms: &[f64],
    budget_ms: Option<f64>,
) -> Result<String, ReportError> {
    let bins = 50;
    let edge = |i: usize| 10f64.powf(-3.0 + 5.0 * i as f64 / bins as f64);
    let mut counts = vec![0usize; bins];
    for v in values_ms.iter().filter(|v| v.is_finite() && **v > 0.0) {
        let i = (((v.log10() + 3.0) / 5.0 * bins as f64).floor().max(0.0) as usize).min(bins - 1);
        counts[i] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(1).max(1) as f64;
    // a budget the log axis cannot show is left out (the text below the plot says n/a)
    let budget_ms = budget_ms.filter(|b| b.is_finite() && *b > 0.0);
    let legend: Vec<(String, Swatch)> = budget_ms
        .map(|b| (format!("budget {b} ms"), Swatch::Solid(LIMIT_RED)))
        .into_iter()
        .collect();
    svg_plot(title, &legend, |chart| {
        let mut c = chart
            .build_cartesian_2d((1e-3f64..100f64).log_scale(), 0f64..top * 1.1)
            .map_err(plot_err)?;
        let y_fmt = |v: &f64| tick_text(*v, top * 1.1);
        c.configure_mesh()
            .y_label_formatter(&y_fmt)
            .label_style(("sans-serif", LABEL_FONT))
            .axis_desc_style(("sans-serif", LABEL_FONT))
            .x_desc("tick solve time [ms], log scale")
            .y_desc("ticks")
            .draw()
            .map_err(plot_err)?;
        c.draw_series(counts.iter().enumerate().map(|(i, n)| {
            Rectangle::new(
                [(edge(i), 0.0), (edge(i + 1), *n as f64)],
                RGBColor(60, 110, 200).filled(),
            )
        }))
        .map_err(plot_err)?;
        if let Some(b) = budget_ms {
            c.draw_series(LineSeries::new(
                [(b, 0.0), (b, top * 1.1)],
                LIMIT_RED.stroke_width(2),
            ))
            .map_err(plot_err)?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A text element's estimated box, `(left, top, right, bottom)` in SVG px.
    #[derive(Debug, Clone)]
    struct TextBox {
        text: String,
        b: (f64, f64, f64, f64),
    }

    fn attr(tag: &str, name: &str) -> Option<String> {
        let key = format!(" {name}=\"");
        let start = tag.find(&key)? + key.len();
        Some(tag[start..].split('"').next()?.to_string())
    }

    /// The boxes of every `<text>` plotters wrote: the width from [`text_width`], the height one
    /// font size, placed by its anchor, its `dy` (0.76em: hangs below y; 0.5ex: centred on y;
    /// -0.5ex: its descent ends at y) and a `rotate(270, x, y)` (the y-axis description).
    fn text_boxes(svg: &str) -> Vec<TextBox> {
        let mut out = Vec::new();
        for chunk in svg.split("<text").skip(1) {
            let (tag, rest) = chunk.split_once('>').expect("a closed tag");
            let text = rest.split("</text>").next().unwrap().trim().to_string();
            let num = |n: &str| attr(tag, n).and_then(|v| v.parse::<f64>().ok());
            let (x, y, px) = (
                num("x").unwrap(),
                num("y").unwrap(),
                num("font-size").unwrap(),
            );
            let w = text_width(&text, px);
            let (l, r) = match attr(tag, "text-anchor").as_deref() {
                Some("middle") => (-w / 2.0, w / 2.0),
                Some("end") => (-w, 0.0),
                _ => (0.0, w),
            };
            let (t, b) = match attr(tag, "dy").as_deref() {
                Some("0.76em") => (0.0, px),
                Some("0.5ex") => (-px / 2.0, px / 2.0),
                // the baseline half an ex (0.27 em in DejaVu Sans) above y, a descent of 0.24 em
                Some("-0.5ex") => (-px * 1.05, 0.0),
                _ => (-px * 0.8, px * 0.2),
            };
            let b = match attr(tag, "transform") {
                // rotated a quarter turn anticlockwise: along the text is up, below it is right
                Some(tr) if tr.starts_with("rotate(270") => (x + t, y - r, x + b, y - l),
                Some(tr) => panic!("unexpected transform {tr}"),
                None => (x + l, y + t, x + r, y + b),
            };
            out.push(TextBox { text, b });
        }
        out
    }

    fn overlap(a: &TextBox, b: &TextBox) -> bool {
        a.b.0 < b.b.2 && b.b.0 < a.b.2 && a.b.1 < b.b.3 && b.b.1 < a.b.3
    }

    /// Every text inside the viewBox and no two overlapping; returns the boxes.
    fn assert_layout(svg: &str) -> Vec<TextBox> {
        assert!(svg.contains(&format!("viewBox=\"0 0 {WIDTH} {HEIGHT}\"")));
        assert!(svg.matches("<text").count() >= 10, "the plot's texts");
        let boxes = text_boxes(svg);
        for t in &boxes {
            let (l, top, r, b) = t.b;
            assert!(
                l >= 0.0 && top >= 0.0 && r <= WIDTH as f64 && b <= HEIGHT as f64,
                "{:?} leaves the viewBox 0 0 {WIDTH} {HEIGHT}",
                t
            );
        }
        for (i, a) in boxes.iter().enumerate() {
            for b in &boxes[i + 1..] {
                assert!(!overlap(a, b), "{a:?} overlaps {b:?}");
            }
        }
        boxes
    }

    fn time_axis(end_s: f64, n: usize) -> Vec<f64> {
        (0..n).map(|k| end_s * k as f64 / (n - 1) as f64).collect()
    }

    #[test]
    fn time_plot_tick_labels_lie_inside_the_viewbox_and_clear_of_the_axis_labels() {
        // run lengths from a quick look to a long drive, values from micro-radians to metres
        for (end_s, scale) in [(50.0, 1.5), (7.3, 3e-4), (600.0, 0.02), (1.0, 2.6)] {
            let t = time_axis(end_s, 400);
            let y: Vec<f64> = t.iter().map(|v| scale * (v / end_s * 9.0).sin()).collect();
            let traces = [
                Trace {
                    label: "ideal",
                    x: &t,
                    y: y.clone(),
                    color: RGBColor(30, 120, 220),
                },
                Trace {
                    label: "twin",
                    x: &t,
                    y: y.iter().map(|v| v * 0.9).collect(),
                    color: RGBColor(230, 120, 0),
                },
            ];
            let limits = Limits {
                lower: -scale * 1.2,
                upper: scale * 1.2,
            };
            let svg = line_plot("pitch (Table I limit)", "rad", &traces, Some(limits)).unwrap();
            let boxes = assert_layout(&svg);
            let x_desc = boxes.iter().find(|b| b.text == "t [s]").expect("t [s]");
            let y_desc = boxes.iter().find(|b| b.text == "rad").expect("y label");
            // the time ticks: the labels under the plot area, left of the description's top
            let ticks: Vec<_> = boxes
                .iter()
                .filter(|b| {
                    b.text.parse::<f64>().is_ok()
                        && (b.b.0 + b.b.2) / 2.0 > Y_LABEL_AREA as f64
                        && b.b.1 > (HEIGHT - X_LABEL_AREA) as f64 - 8.0
                })
                .collect();
            assert!(ticks.len() >= 4, "{end_s} s: time ticks {ticks:?}");
            let last = ticks.iter().map(|b| b.b.2).fold(0.0, f64::max);
            assert!(last <= WIDTH as f64, "last tick clipped at {last}");
            for t in &ticks {
                assert!(!overlap(t, x_desc) && !overlap(t, y_desc), "{t:?}");
            }
        }
    }

    /// The texts of a time plot as the report drew them before: the last tick ("50.0" centred
    /// at x = 553 of 560) clipped, the axis label "t [s]" on top of the "25.0" tick.
    const OLD_LAYOUT: &str = concat!(
        "<svg width=\"560\" height=\"220\" viewBox=\"0 0 560 220\">",
        "<text x=\"307\" y=\"196\" dy=\"0.76em\" text-anchor=\"middle\" font-size=\"9.67741935483871\">\n25.0\n</text>",
        "<text x=\"553\" y=\"196\" dy=\"0.76em\" text-anchor=\"middle\" font-size=\"9.67741935483871\">\n50.0\n</text>",
        "<text x=\"308\" y=\"214\" dy=\"-0.5ex\" text-anchor=\"middle\" font-size=\"9.67741935483871\">\nt [s]\n</text>",
        "</svg>"
    );

    #[test]
    fn the_layout_check_finds_the_old_clipped_tick_and_the_label_over_a_tick() {
        let boxes = text_boxes(OLD_LAYOUT);
        assert_eq!(boxes.len(), 3);
        assert!(
            boxes[1].b.2 > 560.0,
            "50.0 past the right edge: {:?}",
            boxes[1]
        );
        assert!(overlap(&boxes[0], &boxes[2]), "t [s] over 25.0");
    }

    #[test]
    fn time_plot_ends_on_a_labelled_last_tick_inside_the_viewbox() {
        let t = time_axis(50.0, 5001);
        let svg = line_plot(
            "perceived fx",
            "m/s²",
            &[Trace {
                label: "twin",
                x: &t,
                y: t.iter().map(|v| v.cos()).collect(),
                color: BLACK,
            }],
            None,
        )
        .unwrap();
        let boxes = assert_layout(&svg);
        let fifty = boxes
            .iter()
            .find(|b| b.text == "50")
            .expect("a tick at 50 s");
        assert!(fifty.b.2 < WIDTH as f64 - 4.0, "{fifty:?}");
    }

    #[test]
    fn histogram_labels_lie_inside_the_viewbox_without_overlap() {
        let v: Vec<f64> = (1..2000).map(|k| 0.01 * (k as f64).sqrt()).collect();
        let svg = histogram("four channel QPs per tick", &v, Some(10.0)).unwrap();
        let boxes = assert_layout(&svg);
        assert!(boxes.iter().any(|b| b.text == "budget 10 ms"), "legend");
    }

    #[test]
    fn limits_are_dashed_lines_with_a_legend_entry() {
        let t = time_axis(10.0, 50);
        let with = |limits| {
            line_plot(
                "x",
                "m",
                &[Trace {
                    label: "twin",
                    x: &t,
                    y: t.iter().map(|v| v * 0.01).collect(),
                    color: BLACK,
                }],
                limits,
            )
            .unwrap()
        };
        let red = "stroke=\"#C80000\"";
        let plain = with(None);
        let dashed = with(Some(Limits {
            lower: -0.28,
            upper: 0.28,
        }));
        assert!(!plain.contains(red) && !plain.contains(">\nlimit\n<"));
        // a dashed line is many short red segments, one per dash (the legend's three too)
        assert!(
            dashed.matches(red).count() > 20,
            "{}",
            dashed.matches(red).count()
        );
        assert!(dashed.contains(">\nlimit\n<"));
    }

    #[test]
    fn tick_text_has_the_decimals_the_span_needs() {
        assert_eq!(tick_text(50.0, 50.0), "50");
        assert_eq!(tick_text(0.25, 0.6), "0.25");
        assert_eq!(tick_text(-1e-12, 0.6), "0.00");
        assert_eq!(tick_text(2e-4, 5e-4), "2.0e-4");
    }
}
