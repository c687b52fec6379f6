//! `report.html` for a run folder: one self-contained file (SVG plots inline, key frames and the
//! video as data URIs) that any browser opens. Reads what `cuetwin run` / `cuetwin check` wrote:
//! `summary.json`, `run.mcap`, `timeseries.csv` (optional), `events.json`, `review.mp4`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use base64::Engine as _;
use mechanism::Mechanism;
use plotters::prelude::*;
use serde_json::Value;

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{}: {problem}; fix: {fix}", path.display())]
    Input {
        path: PathBuf,
        problem: String,
        fix: String,
    },
    #[error("plot: {0}")]
    Plot(String),
    /// `run.mcap` could not be read or failed verification (see `record::verify`).
    #[error(transparent)]
    Record(#[from] record::RecordError),
    #[cfg(feature = "render")]
    #[error(transparent)]
    Render(#[from] render::RenderError),
}

/// What went into a report.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportStats {
    pub path: PathBuf,
    pub plots: usize,
    pub key_frames: usize,
    pub video_embedded: bool,
    pub adapter: Option<String>,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// What the report shows for a figure that is missing, `null` (how JSON writes a non-finite
/// number) or not a number: never `NaN` or `inf` as if it were a measurement.
const NA: &str = "n/a";

fn num(v: &Value) -> String {
    match v.as_f64() {
        Some(x) if !x.is_finite() => NA.into(),
        Some(x) if x.abs() >= 1e4 || (x != 0.0 && x.abs() < 1e-3) => format!("{x:.3e}"),
        Some(x) => format!("{x:.4}"),
        None => NA.into(),
    }
}

/// A count (ticks, deadline misses), or "n/a".
fn count(v: &Value) -> String {
    v.as_u64().map_or_else(|| NA.into(), |n| n.to_string())
}

/// A JSON value shown as text (criteria, thresholds), or "n/a" when absent.
fn json_text(v: &Value) -> String {
    if v.is_null() {
        NA.into()
    } else {
        v.to_string()
    }
}

/// The runs of consecutive finite points of a trace: a gap where a value is not finite, so no
/// NaN or infinity reaches the SVG.
fn finite_runs(x: &[f64], y: &[f64]) -> Vec<Vec<(f64, f64)>> {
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

/// An SVG line plot: traces of (label, x, y, colour), optional horizontal limit lines.
fn line_plot(
    title: &str,
    y_label: &str,
    x: &[f64],
    traces: &[(&str, Vec<f64>, RGBColor)],
    limits: &[f64],
) -> Result<String, ReportError> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (560, 220)).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| ReportError::Plot(e.to_string()))?;
        let (x0, x1) = x
            .iter()
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
        let (x0, x1) = if x0.is_finite() {
            (x0, x1.max(x0 + 1e-3))
        } else {
            (0.0, 1.0)
        };
        let finite = traces
            .iter()
            .flat_map(|t| t.1.iter())
            .chain(limits)
            .filter(|v| v.is_finite());
        let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
        let (lo, hi) = if lo.is_finite() {
            (lo, hi)
        } else {
            (-1.0, 1.0)
        };
        let pad = ((hi - lo) * 0.08).max(1e-6);
        let mut c = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 14))
            .margin(6)
            .x_label_area_size(28)
            .y_label_area_size(56)
            .build_cartesian_2d(x0..x1, (lo - pad)..(hi + pad))
            .map_err(|e| ReportError::Plot(e.to_string()))?;
        c.configure_mesh()
            .x_desc("t [s]")
            .y_desc(y_label)
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| ReportError::Plot(e.to_string()))?;
        for l in limits.iter().filter(|l| l.is_finite()) {
            c.draw_series(LineSeries::new(
                [(x0, *l), (x1, *l)],
                RGBColor(200, 0, 0).stroke_width(1),
            ))
            .map_err(|e| ReportError::Plot(e.to_string()))?;
        }
        for (label, y, color) in traces {
            let color = *color;
            for (k, run) in finite_runs(x, y).into_iter().enumerate() {
                let series = c
                    .draw_series(LineSeries::new(run, color.stroke_width(1)))
                    .map_err(|e| ReportError::Plot(e.to_string()))?;
                if k == 0 {
                    series
                        .label(*label)
                        .legend(move |(a, b)| PathElement::new([(a, b), (a + 16, b)], color));
                }
            }
        }
        c.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| ReportError::Plot(e.to_string()))?;
    }
    Ok(svg)
}

fn histogram(
    title: &str,
    values_ms: &[f64],
    budget_ms: Option<f64>,
) -> Result<String, ReportError> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (560, 220)).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| ReportError::Plot(e.to_string()))?;
        // log-spaced bins from 1 µs to 100 ms: solve times span decades
        let bins = 50;
        let edge = |i: usize| 10f64.powf(-3.0 + 5.0 * i as f64 / bins as f64);
        let mut counts = vec![0usize; bins];
        for v in values_ms.iter().filter(|v| v.is_finite() && **v > 0.0) {
            let i =
                (((v.log10() + 3.0) / 5.0 * bins as f64).floor().max(0.0) as usize).min(bins - 1);
            counts[i] += 1;
        }
        let top = counts.iter().copied().max().unwrap_or(1).max(1) as f64;
        let mut c = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 14))
            .margin(6)
            .x_label_area_size(28)
            .y_label_area_size(56)
            .build_cartesian_2d((1e-3f64..100f64).log_scale(), 0f64..top * 1.1)
            .map_err(|e| ReportError::Plot(e.to_string()))?;
        c.configure_mesh()
            .x_desc("tick solve time [ms], log")
            .y_desc("ticks")
            .draw()
            .map_err(|e| ReportError::Plot(e.to_string()))?;
        c.draw_series(counts.iter().enumerate().map(|(i, n)| {
            Rectangle::new(
                [(edge(i), 0.0), (edge(i + 1), *n as f64)],
                RGBColor(60, 110, 200).filled(),
            )
        }))
        .map_err(|e| ReportError::Plot(e.to_string()))?;
        // a budget the log axis cannot show is left out (the text below the plot says n/a)
        if let Some(budget_ms) = budget_ms.filter(|b| b.is_finite() && *b > 0.0) {
            c.draw_series(LineSeries::new(
                [(budget_ms, 0.0), (budget_ms, top * 1.1)],
                RGBColor(200, 0, 0).stroke_width(2),
            ))
            .map_err(|e| ReportError::Plot(e.to_string()))?
            .label(format!("budget {budget_ms} ms"))
            .legend(|(a, b)| PathElement::new([(a, b), (a + 16, b)], RGBColor(200, 0, 0)));
        }
        c.configure_series_labels()
            .border_style(BLACK)
            .draw()
            .map_err(|e| ReportError::Plot(e.to_string()))?;
    }
    Ok(svg)
}

const RERUN: &str =
    "run `cuetwin run` (or `cuetwin check --out`) again to write the run folder anew";

/// `timeseries.csv` as numeric columns, every one as long as `t_s` (non-numeric cells, such as
/// the solver status columns, become NaN). Absent: `None` (the file is optional). A row whose
/// number of fields is not the header's (a truncated file) is an error naming the line.
fn read_csv(path: &Path) -> Result<Option<(Vec<String>, Vec<Vec<f64>>)>, ReportError> {
    let err = |problem: String| ReportError::Input {
        path: path.to_path_buf(),
        problem,
        fix: RERUN.into(),
    };
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(err(e.to_string())),
    };
    let mut lines = text.lines();
    let Some(first) = lines.next() else {
        return Err(err("empty file: no header line".into()));
    };
    let header: Vec<String> = first.split(',').map(str::to_string).collect();
    if !header.iter().any(|h| h == "t_s") {
        return Err(err("line 1: the header has no `t_s` column".into()));
    }
    let mut cols = vec![Vec::new(); header.len()];
    for (k, l) in lines.enumerate() {
        let fields = l.split(',').count();
        if fields != header.len() {
            return Err(err(format!(
                "line {}: {fields} fields, the header has {} (the file is truncated or damaged)",
                k + 2,
                header.len()
            )));
        }
        for (c, v) in cols.iter_mut().zip(l.split(',')) {
            c.push(v.trim().parse().unwrap_or(f64::NAN));
        }
    }
    if !text.is_empty() && !text.ends_with('\n') {
        return Err(err(format!(
            "line {}: the last line has no line end (the file is truncated)",
            text.lines().count()
        )));
    }
    Ok(Some((header, cols)))
}

/// Writes `dir/report.html`.
pub fn write_report(dir: &Path, mech: &Mechanism) -> Result<ReportStats, ReportError> {
    let input = |p: &Path, problem: String| ReportError::Input {
        path: p.to_path_buf(),
        problem,
        fix: "report on a folder written by `cuetwin run` or `cuetwin check --out`".into(),
    };
    let sp = dir.join("summary.json");
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(&sp).map_err(|e| input(&sp, e.to_string()))?)
            .map_err(|e| input(&sp, e.to_string()))?;
    if !summary.is_object() {
        return Err(input(&sp, "not a JSON object".into()));
    }
    let mp = dir.join("run.mcap");
    // both verify the recording (record::verify); a damaged one is refused with its error
    let play = record::Playback::read(&mp)?;
    let config = match record::attachment(&mp, "cueing_config.json")? {
        Some(b) => serde_json::from_slice::<Value>(&b).map_err(|e| ReportError::Input {
            path: mp.clone(),
            problem: format!("the attachment cueing_config.json is not JSON: {e}"),
            fix: RERUN.into(),
        })?,
        None => Value::Null,
    };
    let ep = dir.join("events.json");
    let events: Vec<Value> = match std::fs::read_to_string(&ep) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        Err(e) => return Err(input(&ep, e.to_string())),
        Ok(t) => match serde_json::from_str::<Value>(&t) {
            Ok(Value::Array(a)) => a,
            Ok(_) => return Err(input(&ep, "not a JSON array of events".into())),
            Err(e) => return Err(input(&ep, e.to_string())),
        },
    };
    let scenario = summary["scenario"].as_str().unwrap_or("run");
    let mut h = String::new();
    let _ = write!(
        h,
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>cuetwin — {0}</title><style>\
body{{font-family:system-ui,sans-serif;margin:24px;max-width:1200px;color:#222}}\
table{{border-collapse:collapse;margin:8px 0 16px}}td,th{{border:1px solid #ccc;padding:3px 8px;text-align:right;font-size:13px}}\
th{{background:#f0f2f5}}td:first-child,th:first-child{{text-align:left}}.pass{{color:#070;font-weight:bold}}.fail{{color:#b00;font-weight:bold}}\
.plots{{display:flex;flex-wrap:wrap;gap:8px}}pre{{background:#f6f8fa;padding:8px;font-size:12px;max-height:320px;overflow:auto}}\
img.key{{width:480px;border:1px solid #999}}</style></head><body><h1>cuetwin run report: {0}</h1>",
        esc(scenario)
    );
    // an external MCA's replay has no cuetwin strategy: say whose commands these are
    let strategy = if summary["mca"] == "external" {
        "external MCA (replayed commands)"
    } else {
        summary["summary"]["strategy"].as_str().unwrap_or("-")
    };
    let _ = write!(
        h,
        "<p>plant <b>{}</b>, strategy <b>{}</b>, {} ticks, file <code>{}</code></p>",
        esc(summary["plant"].as_str().unwrap_or("-")),
        esc(strategy),
        count(&summary["summary"]["ticks"]),
        esc(summary["scenario_file"].as_str().unwrap_or("-"))
    );
    // verdict
    let check = &summary["check"];
    if check.is_object() {
        let passed = check["passed"].as_bool().unwrap_or(false);
        let _ = write!(
            h,
            "<h2>Check verdict: <span class=\"{}\">{}</span></h2>",
            if passed { "pass" } else { "fail" },
            if passed { "PASS" } else { "FAIL" }
        );
        if let Some(want) = check["expect_fail"].as_str() {
            let _ = write!(h, "<p>expected to fail: <code>{}</code></p>", esc(want));
        }
        let fails = check["failures"].as_array().cloned().unwrap_or_default();
        if !fails.is_empty() {
            h +=
                "<table><tr><th>criterion</th><th>measured</th><th>bound</th><th>message</th></tr>";
            for f in &fails {
                let _ = write!(
                    h,
                    "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                    esc(f["criterion"].as_str().unwrap_or("")),
                    num(&f["measured"]),
                    num(&f["bound"]),
                    esc(f["message"].as_str().unwrap_or(""))
                );
            }
            h += "</table>";
        }
        let _ = write!(
            h,
            "<p>criteria: <code>{}</code></p>",
            esc(&json_text(&check["criteria"]))
        );
    }
    // fidelity: a replay of external commands without a vehicle motion has none to judge
    if summary["fidelity_assessed"].as_bool() == Some(false) {
        h += "<h2>Cue fidelity (perceived)</h2><p><b>Not assessed</b>: the commands were replayed without a vehicle motion (<code>--vehicle</code>), so there is no reference to compare the cues with; this report shows safety only.</p>";
    } else {
        h += "<h2>Cue fidelity (perceived)</h2><table><tr><th>axis</th><th>pair</th><th>RMSE</th><th>peak error</th><th>correlation</th><th>delay [s]</th><th>false cues [s]</th></tr>";
        for a in summary["fidelity"]["axes"]
            .as_array()
            .cloned()
            .unwrap_or_default()
        {
            for pair in ["ideal_vs_vehicle", "twin_vs_vehicle", "twin_vs_ideal"] {
                let m = &a[pair];
                if m.is_null() {
                    continue;
                }
                let bound = if m["delay_at_search_bound"].as_bool() == Some(true) {
                    " (bound)"
                } else {
                    ""
                };
                let _ = write!(h, "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}{}</td><td>{}</td></tr>",
                    esc(a["axis"].as_str().unwrap_or("")), pair.replace('_', " "), num(&m["rmse"]), num(&m["peak_abs_error"]), num(&m["correlation"]), num(&m["delay_s"]), bound, num(&m["false_cue_duration_s"]));
            }
        }
        h += "</table>";
        let _ = write!(
            h,
            "<p>delay resolution {} s, searched ±{} s; thresholds {}</p>",
            num(&summary["fidelity"]["delay_resolution_s"]),
            num(&summary["fidelity"]["delay_search_s"]),
            esc(&json_text(&summary["fidelity"]["thresholds"]))
        );
    }
    // workspace
    h += "<h2>Workspace use (fraction of the limit)</h2><table><tr><th>DOF / leg</th><th>ideal peak</th><th>ideal RMS</th><th>twin peak</th><th>twin RMS</th></tr>";
    let ws = &summary["workspace"];
    let rows = ws["twin"]
        .as_array()
        .or(ws["ideal"].as_array())
        .cloned()
        .unwrap_or_default();
    for (i, u) in rows.iter().enumerate() {
        let g = |p: &str, k: &str| num(&ws[p][i][k]);
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(u["name"].as_str().unwrap_or("")),
            g("ideal", "peak_fraction"),
            g("ideal", "rms_fraction"),
            g("twin", "peak_fraction"),
            g("twin", "rms_fraction")
        );
    }
    h += "</table>";
    // plots
    let t = &play.topics;
    let times: Vec<f64> = t
        .get("/cues/vehicle_perceived")
        .map(|v| v.iter().map(|(t, _)| *t).collect())
        .unwrap_or_default();
    let mut plots = 0;
    h += "<h2>Perceived cues: vehicle, ideal, twin</h2><div class=\"plots\">";
    for (axis, unit) in [
        ("fx", "m/s²"),
        ("fy", "m/s²"),
        ("fz", "m/s²"),
        ("wx", "rad/s"),
        ("wy", "rad/s"),
        ("wz", "rad/s"),
    ] {
        let mut traces = Vec::new();
        for (topic, label, c) in [
            ("/cues/vehicle_perceived", "vehicle", RGBColor(30, 30, 30)),
            ("/cues/ideal_perceived", "ideal", RGBColor(30, 120, 220)),
            ("/cues/twin_perceived", "twin", RGBColor(230, 120, 0)),
        ] {
            if let Some(v) = play.series(topic, axis) {
                traces.push((label, v, c));
            }
        }
        h += &line_plot(&format!("perceived {axis}"), unit, &times, &traces, &[])?;
        plots += 1;
    }
    h += "</div><h2>DOFs against Table I</h2><div class=\"plots\">";
    let dof_topic = if t.contains_key("/dofs/twin") {
        "/dofs/twin"
    } else {
        "/dofs/ideal"
    };
    for dof in ["rail_x", "rail_y", "x", "y", "z", "roll", "pitch", "yaw"] {
        let Some(msgs) = t.get(dof_topic) else { break };
        let y: Vec<f64> = msgs
            .iter()
            .map(|(_, m)| m["position"][dof].as_f64().unwrap_or(f64::NAN))
            .collect();
        let lim = config["limits"][dof]["position"].as_f64();
        let limits: Vec<f64> = lim.map(|l| vec![-l, l]).unwrap_or_default();
        let unit = if ["roll", "pitch", "yaw"].contains(&dof) {
            "rad"
        } else {
            "m"
        };
        let x: Vec<f64> = msgs.iter().map(|(t, _)| *t).collect();
        h += &line_plot(
            &format!("{dof} ({})", dof_topic.trim_start_matches("/dofs/")),
            unit,
            &x,
            &[(dof, y, RGBColor(30, 120, 220))],
            &limits,
        )?;
        plots += 1;
    }
    h += "</div>";
    let csv = read_csv(&dir.join("timeseries.csv"))?;
    if let Some((header, cols)) = &csv {
        let col = |name: &str| {
            header
                .iter()
                .position(|c| c == name)
                .and_then(|i| cols.get(i))
        };
        let x = col("t_s").cloned().unwrap_or_default();
        if col("twin_leg1_length_m").is_some() {
            h += "<h2>Leg strokes against their end stops</h2><div class=\"plots\">";
            for (i, leg) in mech.legs.iter().enumerate() {
                if let Some(l) = col(&format!("twin_leg{}_length_m", i + 1)) {
                    let q: Vec<f64> = l.iter().map(|v| v - leg.fixed_length_m).collect();
                    h += &line_plot(
                        &format!("{} actuator", leg.name),
                        "m",
                        &x,
                        &[("stroke", q, RGBColor(30, 120, 220))],
                        &[leg.stroke_m.0, leg.stroke_m.1],
                    )?;
                    plots += 1;
                }
            }
            h += "</div>";
        }
        let solve: Vec<f64> = (0..x.len())
            .map(|k| {
                ["longitudinal", "lateral", "vertical", "yaw"]
                    .iter()
                    .filter_map(|c| col(&format!("{c}_solve_ms")).and_then(|v| v.get(k).copied()))
                    .filter(|v| v.is_finite())
                    .sum()
            })
            .collect();
        let budget = summary["summary"]["tick_budget_ms"]
            .as_f64()
            .filter(|b| b.is_finite() && *b > 0.0);
        h += "<h2>MPC solve time per tick</h2>";
        h += &histogram("four channel QPs per tick", &solve, budget)?;
        let _ = write!(
            h,
            "<p>solver iterations per tick: p99 {}, max {} against a budget of {} (ticks over: {}, deterministic); wall clock: tick budget {} ms, ticks over {} (varies with machine load)</p>",
            count(&summary["summary"]["tick_iterations"]["p99"]),
            count(&summary["summary"]["tick_iterations"]["max"]),
            count(&summary["summary"]["tick_iteration_budget"]),
            count(&summary["summary"]["solver_budget_misses"]),
            budget.map_or_else(|| NA.to_string(), |b| format!("{b}")),
            count(&summary["summary"]["wall_clock_deadline_misses"])
        );
        plots += 1;
    }
    // events with key frames
    #[cfg_attr(not(feature = "render"), allow(unused_mut))]
    let mut key_frames = 0;
    #[cfg_attr(not(feature = "render"), allow(unused_mut))]
    let mut adapter = std::fs::read_to_string(dir.join("adapter.txt"))
        .ok()
        .map(|s| s.trim().to_string());
    let _ = write!(h, "<h2>Events ({})</h2>", events.len());
    if !events.is_empty() {
        #[cfg(feature = "render")]
        let mut keys = KeyFrames::new(dir, mech)?;
        #[cfg(feature = "render")]
        if adapter.is_none() {
            adapter = Some(keys.renderer.adapter.to_string());
        }
        h += "<table><tr><th>kind</th><th>element</th><th>start [s]</th><th>end [s]</th><th>worst</th><th>limit</th><th>key frame</th></tr>";
        for (i, e) in events.iter().enumerate() {
            #[allow(unused_mut)]
            let mut img = String::new();
            #[cfg(feature = "render")]
            if i < 24 {
                // an event without a start time has no key frame (its start shows n/a)
                if let Some(t) = e["start_s"].as_f64().filter(|t| t.is_finite()) {
                    img = keys.frame(t, e)?;
                    key_frames += 1;
                }
            }
            if i == 24 {
                img = "(key frames for the first 24 events)".into();
            }
            let _ = write!(h, "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{img}</td></tr>",
                esc(e["kind"].as_str().unwrap_or("")), esc(e["element"].as_str().unwrap_or("")), num(&e["start_s"]), num(&e["end_s"]), num(&e["worst"]), num(&e["limit"]));
        }
        h += "</table>";
    }
    // video
    let video = dir.join("review.mp4");
    let video_embedded = video.is_file();
    if let Ok(bytes) = std::fs::read(&video) {
        let _ = write!(h, "<h2>Review video</h2><video controls width=\"960\" src=\"data:video/mp4;base64,{}\"></video>", base64::engine::general_purpose::STANDARD.encode(bytes));
    }
    let _ = write!(
        h,
        "<h2>Run configuration</h2><pre>{}</pre>",
        esc(&serde_json::to_string_pretty(&config).unwrap_or_default())
    );
    let _ = write!(
        h,
        "<p>renderer adapter: {}</p></body></html>",
        esc(adapter
            .as_deref()
            .unwrap_or("none (no render feature or nothing rendered)"))
    );
    // written whole under a temporary name, then renamed: report.html is never half a page
    // (through the output crate: registered for interrupts, a FIFO under the name refused)
    let path = dir.join("report.html");
    output::write_atomic(&path, h.as_bytes()).map_err(|e| input(&path, e.to_string()))?;
    Ok(ReportStats {
        path,
        plots,
        key_frames,
        video_embedded,
        adapter,
    })
}

#[cfg(feature = "render")]
struct KeyFrames {
    renderer: render::Renderer,
    scene: render::Scene,
    run: render::review::RunView,
}

#[cfg(feature = "render")]
impl KeyFrames {
    fn new(dir: &Path, mech: &Mechanism) -> Result<Self, ReportError> {
        Ok(Self {
            renderer: render::Renderer::new(640, 360)?,
            scene: render::Scene::from_mechanism(mech)?,
            run: render::review::load_run(dir)?,
        })
    }

    /// The frame at an event's start, the event's links highlighted, as an `<img>`.
    fn frame(&mut self, t_s: f64, e: &Value) -> Result<String, ReportError> {
        // only this event highlighted: swap it in for the run's events (no copy of the poses)
        let one = vec![render::review::EventSpan {
            kind: e["kind"].as_str().unwrap_or("").into(),
            element: e["element"].as_str().unwrap_or("").into(),
            start_s: t_s,
            end_s: e["end_s"].as_f64(),
        }];
        let all = std::mem::replace(&mut self.run.events, one);
        let o = render::review::ReviewOptions {
            camera: render::CameraSpec::Iso,
            ghost: false,
            hud: true,
        };
        let img = render::review::frame_at(&mut self.renderer, &self.scene, &self.run, t_s, &o);
        self.run.events = all;
        let img = img?;
        let mut png = Vec::new();
        image::DynamicImage::ImageRgba8(img)
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .map_err(|e| ReportError::Plot(e.to_string()))?;
        Ok(format!(
            "<img class=\"key\" src=\"data:image/png;base64,{}\">",
            base64::engine::general_purpose::STANDARD.encode(png)
        ))
    }
}
