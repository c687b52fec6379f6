//! `report.html` for a run folder: one self-contained file (SVG plots inline, key frames and the
//! video as data URIs) that any browser opens. Reads what `cuetwin run` / `cuetwin check` wrote:
//! `summary.json`, `run.mcap`, `timeseries.csv` (optional), `events.json`, `review.mp4`.
//!
//! The page is built section by section, one function each, in page order: [`head`],
//! [`overview`], [`verdict`], [`fidelity`], [`workspace`], [`cue_plots`], [`dof_plots`],
//! [`leg_plots`], [`solve_times`], [`events`], [`video`], [`configuration`].

mod criteria;
mod plot;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use base64::Engine as _;
use mechanism::{Mechanism, Pose6};
use plotters::style::RGBColor;
use serde_json::Value;

use plot::{line_plot, Limits, Trace};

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

pub(crate) fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// What the report shows for a figure that is missing, `null` (how JSON writes a non-finite
/// number) or not a number: never `NaN` or `inf` as if it were a measurement.
pub(crate) const NA: &str = "n/a";

pub(crate) fn num(v: &Value) -> String {
    match v.as_f64() {
        Some(x) if !x.is_finite() => NA.into(),
        Some(x) if x.abs() >= 1e4 || (x != 0.0 && x.abs() < 1e-3) => format!("{x:.3e}"),
        Some(x) => format!("{x:.4}"),
        None => NA.into(),
    }
}

/// A figure scaled (`×1000`: s to ms, `×100`: a fraction in %), or "n/a".
fn scaled(v: &Value, factor: f64, decimals: usize) -> String {
    match v.as_f64() {
        Some(x) if x.is_finite() => format!("{:.decimals$}", x * factor),
        _ => NA.into(),
    }
}

/// A count (ticks, deadline misses), or "n/a".
fn count(v: &Value) -> String {
    v.as_u64().map_or_else(|| NA.into(), |n| n.to_string())
}

const RERUN: &str =
    "run `cuetwin run` (or `cuetwin check --out`) again to write the run folder anew";

/// The colours of the three sources, the same on every plot.
const VEHICLE: RGBColor = RGBColor(30, 30, 30);
const IDEAL: RGBColor = RGBColor(30, 120, 220);
const TWIN: RGBColor = RGBColor(230, 120, 0);

/// The eight DOFs in `/dofs/*` order, what they are and their unit.
const DOFS: [(&str, &str, &str); 8] = [
    ("rail_x", "longitudinal rail", "m"),
    ("rail_y", "lateral rail", "m"),
    ("x", "hexapod surge", "m"),
    ("y", "hexapod sway", "m"),
    ("z", "hexapod heave", "m"),
    ("roll", "hexapod roll", "rad"),
    ("pitch", "hexapod pitch", "rad"),
    ("yaw", "hexapod yaw", "rad"),
];

/// `timeseries.csv` as numeric columns.
struct Csv {
    header: Vec<String>,
    cols: Vec<Vec<f64>>,
}

impl Csv {
    fn col(&self, name: &str) -> Option<&Vec<f64>> {
        let i = self.header.iter().position(|c| c == name)?;
        self.cols.get(i)
    }
}

/// What a run folder holds, read and checked before any of the page is written.
struct Run {
    summary: Value,
    play: record::Playback,
    /// The `cueing_config.json` attachment (`null` without one).
    config: Value,
    events: Vec<Value>,
    csv: Option<Csv>,
}

/// The page as it grows, and how many plots it has.
#[derive(Default)]
struct Page {
    h: String,
    plots: usize,
}

impl Page {
    fn plot(&mut self, svg: Result<String, ReportError>) -> Result<(), ReportError> {
        self.h += &svg?;
        self.plots += 1;
        Ok(())
    }
}

fn input(p: &Path, problem: String) -> ReportError {
    ReportError::Input {
        path: p.to_path_buf(),
        problem,
        fix: "report on a folder written by `cuetwin run` or `cuetwin check --out`".into(),
    }
}

/// `timeseries.csv` as numeric columns, every one as long as `t_s` (non-numeric cells, such as
/// the solver status columns, become NaN). Absent: `None` (the file is optional). A row whose
/// number of fields is not the header's (a truncated file) is an error naming the line.
fn read_csv(path: &Path) -> Result<Option<Csv>, ReportError> {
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
    Ok(Some(Csv { header, cols }))
}

fn read_summary(dir: &Path) -> Result<Value, ReportError> {
    let sp = dir.join("summary.json");
    let text = std::fs::read_to_string(&sp).map_err(|e| input(&sp, e.to_string()))?;
    let summary: Value = serde_json::from_str(&text).map_err(|e| input(&sp, e.to_string()))?;
    if !summary.is_object() {
        return Err(input(&sp, "not a JSON object".into()));
    }
    Ok(summary)
}

/// The `cueing_config.json` attachment of `run.mcap`, `null` without one.
fn read_config(mp: &Path) -> Result<Value, ReportError> {
    match record::attachment(mp, "cueing_config.json")? {
        Some(b) => serde_json::from_slice::<Value>(&b).map_err(|e| ReportError::Input {
            path: mp.to_path_buf(),
            problem: format!("the attachment cueing_config.json is not JSON: {e}"),
            fix: RERUN.into(),
        }),
        None => Ok(Value::Null),
    }
}

/// `events.json`: absent is no events.
fn read_events(dir: &Path) -> Result<Vec<Value>, ReportError> {
    let ep = dir.join("events.json");
    match std::fs::read_to_string(&ep) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Vec::new()),
        Err(e) => Err(input(&ep, e.to_string())),
        Ok(t) => match serde_json::from_str::<Value>(&t) {
            Ok(Value::Array(a)) => Ok(a),
            Ok(_) => Err(input(&ep, "not a JSON array of events".into())),
            Err(e) => Err(input(&ep, e.to_string())),
        },
    }
}

fn read_run(dir: &Path) -> Result<Run, ReportError> {
    let summary = read_summary(dir)?;
    let mp = dir.join("run.mcap");
    // both verify the recording (record::verify); a damaged one is refused with its error
    let play = record::Playback::read(&mp)?;
    let config = read_config(&mp)?;
    Ok(Run {
        summary,
        play,
        config,
        events: read_events(dir)?,
        csv: read_csv(&dir.join("timeseries.csv"))?,
    })
}

/// Writes `dir/report.html`.
pub fn write_report(dir: &Path, mech: &Mechanism) -> Result<ReportStats, ReportError> {
    let run = read_run(dir)?;
    let s = &run.summary;
    let mut p = Page::default();
    head(&mut p.h, s);
    overview(&mut p.h, s);
    verdict(&mut p.h, s);
    fidelity(&mut p.h, s);
    workspace(&mut p.h, s);
    cue_plots(&mut p, &run.play)?;
    dof_plots(&mut p, &run, mech)?;
    leg_plots(&mut p, &run, mech)?;
    tilt_plots(&mut p, &run)?;
    solve_times(&mut p, &run)?;
    let (key_frames, adapter) = events(&mut p.h, &run.events, dir, mech)?;
    let video_embedded = video(&mut p.h, dir);
    configuration(&mut p.h, &run.config, adapter.as_deref());
    // written whole under a temporary name, then renamed: report.html is never half a page
    // (through the output crate: registered for interrupts, a FIFO under the name refused)
    let path = dir.join("report.html");
    output::write_atomic(&path, p.h.as_bytes()).map_err(|e| input(&path, e.to_string()))?;
    Ok(ReportStats {
        path,
        plots: p.plots,
        key_frames,
        video_embedded,
        adapter,
    })
}

const STYLE: &str = "body{font-family:system-ui,sans-serif;margin:24px;max-width:1200px;color:#222}\
table{border-collapse:collapse;margin:8px 0 16px}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right;font-size:13px}\
th{background:#f0f2f5}td:first-child,th:first-child{text-align:left}table.criteria td:first-child{max-width:420px}\
.pass{color:#070;font-weight:bold}.fail{color:#b00;font-weight:bold}\
.plots{display:flex;flex-wrap:wrap;gap:8px}pre{background:#f6f8fa;padding:8px;font-size:12px;max-height:320px;overflow:auto}\
img.key{width:480px;border:1px solid #999}";

/// The document head and the title.
fn head(h: &mut String, s: &Value) {
    let scenario = esc(s["scenario"].as_str().unwrap_or("run"));
    let _ = write!(
        h,
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>cuetwin — {scenario}</title><style>{STYLE}</style></head><body><h1>cuetwin run report: {scenario}</h1>"
    );
}

/// Plant, strategy, ticks, scenario file.
fn overview(h: &mut String, s: &Value) {
    // an external MCA's replay has no cuetwin strategy: say whose commands these are
    let strategy = if s["mca"] == "external" {
        "external MCA (replayed commands)"
    } else {
        s["summary"]["strategy"].as_str().unwrap_or("-")
    };
    let _ = write!(
        h,
        "<p>plant <b>{}</b>, strategy <b>{}</b>, {} ticks, file <code>{}</code></p>",
        esc(s["plant"].as_str().unwrap_or("-")),
        esc(strategy),
        count(&s["summary"]["ticks"]),
        esc(s["scenario_file"].as_str().unwrap_or("-"))
    );
    let _ = write!(
        h,
        "<p>MCA <b>{}</b>, knowing of the drive: <b>{}</b>; {}</p>",
        esc(s["summary"]["mca"].as_str().unwrap_or("-")),
        esc(s["summary"]["knowledge"].as_str().unwrap_or("-")),
        filter_line(&s["summary"]["safety_filter"])
    );
}

/// What the safety filter did, in words.
fn filter_line(f: &Value) -> String {
    if !f.is_object() {
        return "no safety filter judged the commands".into();
    }
    match f["interventions"].as_u64() {
        Some(0) => "the safety filter passed every command".into(),
        Some(n) => format!(
            "the safety filter changed <b>{n}</b> commands ({} from outside the workspace), the first at {} s",
            count(&f["recovering"]),
            f["first_t_s"]
                .as_f64()
                .map_or("-".into(), |t| format!("{t:.2}"))
        ),
        None => "the safety filter's counts are missing".into(),
    }
}

/// The check verdict and its criteria table (nothing without a `check` in the summary).
fn verdict(h: &mut String, s: &Value) {
    let check = &s["check"];
    if !check.is_object() {
        return;
    }
    let passed = check["passed"].as_bool().unwrap_or(false);
    let expect_fail = check["expect_fail"].as_str();
    // a fault-injected case passes as a test case when the criterion it must fail did fail
    let failed_as_expected = expect_fail.is_some_and(|want| {
        check["failures"]
            .as_array()
            .into_iter()
            .flatten()
            .any(|f| f["criterion"].as_str() == Some(want))
    });
    // `passed` is the test case's verdict: an expected failure (and no other) passes it
    let (class, word) = match (passed, failed_as_expected) {
        (true, false) => ("pass", "PASS"),
        (true, true) => ("pass", "FAIL, as expected: the test case passes"),
        (false, _) => ("fail", "FAIL"),
    };
    let _ = write!(
        h,
        "<h2>Check verdict: <span class=\"{class}\">{word}</span></h2>"
    );
    if let Some(want) = expect_fail {
        let _ = write!(h, "<p>expected to fail: <code>{}</code></p>", esc(want));
    }
    let dropped: Vec<&str> = check["dropped_faults"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(Value::as_str)
        .collect();
    if let Some(faults) = check["faults"].as_array().filter(|f| !f.is_empty()) {
        let list: Vec<&str> = faults
            .iter()
            .filter_map(Value::as_str)
            .filter(|f| !dropped.contains(f))
            .collect();
        let _ = write!(
            h,
            "<p>injected faults: <code>{}</code></p>",
            esc(&list.join(", "))
        );
    }
    if let Some(faults) = check["dropped_faults"].as_array().filter(|f| !f.is_empty()) {
        let list: Vec<&str> = faults.iter().filter_map(Value::as_str).collect();
        let _ = write!(
            h,
            "<p>faults <b>not</b> injected: <code>{}</code></p>",
            esc(&list.join(", "))
        );
    }
    let (rows, unknown) = criteria::rows(check, s);
    if rows.is_empty() {
        h.push_str("<p>no criteria</p>");
    } else {
        h.push_str(&criteria::table(&rows, expect_fail));
    }
    for u in unknown {
        let _ = write!(
            h,
            "<p>criterion this report does not know: <code>{}</code></p>",
            esc(&u)
        );
    }
    not_assessed(h, check);
}

/// The criteria a run could not judge, with why (never shown as passed).
fn not_assessed(h: &mut String, check: &Value) {
    let Some(list) = check["not_assessed"].as_array().filter(|l| !l.is_empty()) else {
        return;
    };
    let _ = write!(
        h,
        "<h3>Not assessed ({})</h3><table class=\"criteria\"><tr><th>criterion</th><th>why</th></tr>",
        list.len()
    );
    for n in list {
        let _ = write!(
            h,
            "<tr><td><code>{}</code></td><td>{}</td></tr>",
            esc(n["criterion"].as_str().unwrap_or("-")),
            esc(n["reason"].as_str().unwrap_or("-"))
        );
    }
    h.push_str("</table>");
}

/// Perception thresholds in words: `surge 0.17 m/s², …, yaw 2.6 °/s`.
fn thresholds_text(t: &Value) -> String {
    let Some(o) = t.as_object() else {
        return NA.into();
    };
    let parts: Vec<String> = o
        .iter()
        .map(|(k, v)| {
            let (name, unit) = if let Some(n) = k.strip_suffix("_mps2") {
                (n, "m/s²")
            } else if let Some(n) = k.strip_suffix("_dps") {
                (n, "°/s")
            } else {
                (k.as_str(), "")
            };
            format!(
                "{name} {} {unit}",
                v.as_f64().map_or(NA.into(), |x| format!("{x}"))
            )
        })
        .collect();
    parts.join(", ").trim_end().to_string()
}

/// The perceived-cue fidelity table, every column with its unit.
fn fidelity(h: &mut String, s: &Value) {
    h.push_str("<h2>Cue fidelity (perceived)</h2>");
    // a replay of external commands without a vehicle motion has none to judge
    if s["fidelity_assessed"].as_bool() == Some(false) {
        h.push_str("<p><b>Not assessed</b>: the commands were replayed without a vehicle motion (<code>--vehicle</code>), so there is no reference to compare the cues with; this report shows safety only.</p>");
        return;
    }
    h.push_str("<table><tr><th>axis</th><th>pair</th><th>unit of RMSE and peak error</th><th>RMSE</th><th>peak error</th><th>correlation [–]</th><th>delay [ms]</th><th>false cues [s]</th></tr>");
    for a in s["fidelity"]["axes"].as_array().into_iter().flatten() {
        let name = a["axis"].as_str().unwrap_or("");
        let unit = criteria::AXES
            .iter()
            .find(|x| x.0 == name)
            .map_or(NA, |x| x.2);
        for pair in ["ideal_vs_vehicle", "twin_vs_vehicle", "twin_vs_ideal"] {
            let m = &a[pair];
            if m.is_null() {
                continue;
            }
            let at_bound = if m["delay_at_search_bound"].as_bool() == Some(true) {
                " (search bound)"
            } else {
                ""
            };
            let _ = write!(h, "<tr><td>{}</td><td>{}</td><td>{unit}</td><td>{}</td><td>{}</td><td>{}</td><td>{}{at_bound}</td><td>{}</td></tr>",
                esc(name), pair.replace('_', " "), num(&m["rmse"]), num(&m["peak_abs_error"]), num(&m["correlation"]), scaled(&m["delay_s"], 1e3, 0), num(&m["false_cue_duration_s"]));
        }
    }
    h.push_str("</table>");
    let f = &s["fidelity"];
    let _ = write!(
        h,
        "<p>delay resolution {} ms, searched ±{} ms; perception thresholds: {}</p>",
        scaled(&f["delay_resolution_s"], 1e3, 0),
        scaled(&f["delay_search_s"], 1e3, 0),
        esc(&thresholds_text(&f["thresholds"]))
    );
}

/// Peak and RMS use of every DOF and leg stroke, in % of its limit.
fn workspace(h: &mut String, s: &Value) {
    h.push_str("<h2>Workspace use</h2><table><tr><th>DOF / leg</th><th>ideal peak [% of limit]</th><th>ideal RMS [% of limit]</th><th>twin peak [% of limit]</th><th>twin RMS [% of limit]</th></tr>");
    let ws = &s["workspace"];
    let rows = ws["twin"].as_array().or(ws["ideal"].as_array());
    for (i, u) in rows.into_iter().flatten().enumerate() {
        let g = |p: &str, k: &str| scaled(&ws[p][i][k], 100.0, 1);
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
    h.push_str("</table>");
}

/// The times of a topic's messages.
fn topic_times(play: &record::Playback, topic: &str) -> Option<Vec<f64>> {
    play.topics
        .get(topic)
        .map(|v| v.iter().map(|(t, _)| *t).collect())
}

/// The perceived cues of the vehicle and of both plants, one plot per axis.
fn cue_plots(p: &mut Page, play: &record::Playback) -> Result<(), ReportError> {
    let sources = [
        ("/cues/vehicle_perceived", "vehicle", VEHICLE),
        ("/cues/ideal_perceived", "ideal", IDEAL),
        ("/cues/twin_perceived", "twin", TWIN),
    ];
    let times = sources.map(|(topic, ..)| topic_times(play, topic));
    p.h += "<h2>Perceived cues: vehicle, ideal, twin</h2><div class=\"plots\">";
    for (axis, words, unit) in criteria::AXES {
        let traces: Vec<Trace> = sources
            .iter()
            .zip(&times)
            .filter_map(|((topic, label, color), x)| {
                Some(Trace {
                    label,
                    x: x.as_deref()?,
                    y: play.series(topic, axis)?,
                    color: *color,
                })
            })
            .collect();
        p.plot(line_plot(
            &format!("perceived {words}"),
            unit,
            &traces,
            None,
        ))?;
    }
    p.h += "</div>";
    Ok(())
}

/// The positions of a `/dofs/*` topic (one `[f64; 8]` per message, DOF order) and their times.
fn dof_positions(play: &record::Playback, topic: &str) -> Option<(Vec<f64>, Vec<[f64; 8]>)> {
    let msgs = play.topics.get(topic)?;
    let pos = msgs
        .iter()
        .map(|(_, m)| DOFS.map(|(d, ..)| m["position"][d].as_f64().unwrap_or(f64::NAN)))
        .collect();
    Some((msgs.iter().map(|(t, _)| *t).collect(), pos))
}

/// A DOF's position limits: Table I as the run's cueing configuration had it, the
/// mechanism's rail travel where the configuration has none.
fn dof_limits(config: &Value, mech: &Mechanism, dof: &str) -> Option<Limits> {
    let symmetric = config["limits"][dof]["position"].as_f64().map(|l| Limits {
        lower: -l,
        upper: l,
    });
    let rail = |r: &mechanism::RailLimits| Limits {
        lower: r.lower_m,
        upper: r.upper_m,
    };
    symmetric.or(match dof {
        "rail_x" => Some(rail(&mech.rail_x)),
        "rail_y" => Some(rail(&mech.rail_y)),
        _ => None,
    })
}

/// Every DOF of both plants against its Table I limits (dashed).
fn dof_plots(p: &mut Page, run: &Run, mech: &Mechanism) -> Result<(), ReportError> {
    let plants: Vec<_> = [
        ("/dofs/ideal", "ideal", IDEAL),
        ("/dofs/twin", "twin", TWIN),
    ]
    .into_iter()
    .filter_map(|(topic, label, color)| Some((label, color, dof_positions(&run.play, topic)?)))
    .collect();
    if plants.is_empty() {
        return Ok(());
    }
    p.h += "<h2>DOFs against Table I (limits dashed)</h2><div class=\"plots\">";
    for (k, (dof, words, unit)) in DOFS.iter().enumerate() {
        let traces: Vec<Trace> = plants
            .iter()
            .map(|(label, color, (t, pos))| Trace {
                label,
                x: t,
                y: pos.iter().map(|q| q[k]).collect(),
                color: *color,
            })
            .collect();
        let limits = dof_limits(&run.config, mech, dof);
        p.plot(line_plot(&format!("{dof}: {words}"), unit, &traces, limits))?;
    }
    p.h += "</div>";
    Ok(())
}

/// Actuator strokes (length − fixed length) of the hexapod poses by inverse kinematics.
fn ik_strokes(mech: &Mechanism, pos: &[[f64; 8]]) -> Vec<Vec<f64>> {
    let mut legs = vec![Vec::with_capacity(pos.len()); mech.legs.len()];
    for q in pos {
        let pose = Pose6::from_array(&[q[2], q[3], q[4], q[5], q[6], q[7]]);
        let s = mech.inverse(&pose);
        for (i, leg) in legs.iter_mut().enumerate() {
            leg.push(s.actuator_m.get(i).copied().unwrap_or(f64::NAN));
        }
    }
    legs
}

/// The twin's measured strokes from `timeseries.csv` (`twin_legN_length_m`), if it has them.
fn csv_strokes(csv: &Csv, mech: &Mechanism) -> Option<(Vec<f64>, Vec<Vec<f64>>)> {
    let mut legs = Vec::new();
    for (i, leg) in mech.legs.iter().enumerate() {
        let l = csv.col(&format!("twin_leg{}_length_m", i + 1))?;
        legs.push(l.iter().map(|v| v - leg.fixed_length_m).collect());
    }
    Some((csv.col("t_s")?.clone(), legs))
}

/// Every leg's stroke on both plants against its end stops (dashed): the twin's as measured
/// (`timeseries.csv`, else the inverse kinematics of its DOFs), the ideal plant's from the
/// inverse kinematics of its DOFs.
fn leg_plots(p: &mut Page, run: &Run, mech: &Mechanism) -> Result<(), ReportError> {
    let ik = |topic| dof_positions(&run.play, topic).map(|(t, pos)| (t, ik_strokes(mech, &pos)));
    let ideal = ik("/dofs/ideal");
    let twin = run
        .csv
        .as_ref()
        .and_then(|c| csv_strokes(c, mech))
        .or_else(|| ik("/dofs/twin"));
    let plants: Vec<_> = [("ideal", IDEAL, ideal), ("twin", TWIN, twin)]
        .into_iter()
        .filter_map(|(label, color, s)| Some((label, color, s?)))
        .collect();
    if plants.is_empty() {
        return Ok(());
    }
    p.h += "<h2>Leg strokes against their end stops (dashed)</h2><div class=\"plots\">";
    for (i, leg) in mech.legs.iter().enumerate() {
        let traces: Vec<Trace> = plants
            .iter()
            .map(|(label, color, (t, legs))| Trace {
                label,
                x: t,
                y: legs[i].clone(),
                color: *color,
            })
            .collect();
        let stops = Limits {
            lower: leg.stroke_m.0,
            upper: leg.stroke_m.1,
        };
        p.plot(line_plot(
            &format!("{} actuator stroke", leg.name),
            "m",
            &traces,
            Some(stops),
        ))?;
    }
    p.h += "</div>";
    Ok(())
}

/// The head's roll and pitch rates (°/s, from `timeseries.csv`) against the perceptible-tilt
/// limit the `max_tilt_above_threshold_s` criterion judges (dashed, ±).
fn tilt_plots(p: &mut Page, run: &Run) -> Result<(), ReportError> {
    let Some(csv) = &run.csv else {
        return Ok(());
    };
    let Some(t) = csv.col("t_s") else {
        return Ok(());
    };
    let limit = run.summary["figures"]["tilt_rate_limit_dps"].as_f64();
    let above = run.summary["figures"]["tilt_above_threshold_s"].as_f64();
    let head = match (limit, above) {
        (Some(l), Some(a)) => format!(
            "<h2>Tilt rates at the head against the perceptible-tilt limit ±{l:.2} °/s (dashed): {a:.2} s above</h2>"
        ),
        _ => "<h2>Tilt rates at the head</h2>".into(),
    };
    let mut plots = Vec::new();
    for (col, words) in [
        ("sim_wx_radps", "roll rate"),
        ("sim_wy_radps", "pitch rate"),
    ] {
        let Some(w) = csv.col(col) else {
            continue;
        };
        let trace = Trace {
            label: "head",
            x: t,
            y: w.iter().map(|r| r.to_degrees()).collect(),
            color: TWIN,
        };
        let limits = limit.map(|l| Limits {
            lower: -l,
            upper: l,
        });
        plots.push(line_plot(&format!("head {words}"), "°/s", &[trace], limits));
    }
    if plots.is_empty() {
        return Ok(());
    }
    p.h += &head;
    p.h += "<div class=\"plots\">";
    for svg in plots {
        p.plot(svg)?;
    }
    p.h += "</div>";
    Ok(())
}

/// The histogram of the four channel QPs' solve time per tick, the iteration budget in words.
fn solve_times(p: &mut Page, run: &Run) -> Result<(), ReportError> {
    let Some(csv) = &run.csv else {
        return Ok(());
    };
    let n = csv.col("t_s").map_or(0, Vec::len);
    let channels: Vec<&Vec<f64>> = ["longitudinal", "lateral", "vertical", "yaw"]
        .iter()
        .filter_map(|c| csv.col(&format!("{c}_solve_ms")))
        .collect();
    let solve: Vec<f64> = (0..n)
        .map(|k| {
            channels
                .iter()
                .filter_map(|v| v.get(k).copied())
                .filter(|v| v.is_finite())
                .sum()
        })
        .collect();
    let s = &run.summary["summary"];
    let budget = s["tick_budget_ms"]
        .as_f64()
        .filter(|b| b.is_finite() && *b > 0.0);
    p.h += "<h2>MPC solve time per tick</h2>";
    p.plot(plot::histogram("four channel QPs per tick", &solve, budget))?;
    let _ = write!(
        p.h,
        "<p>solver iterations per tick: p99 {}, max {} against a budget of {} (ticks over: {}, deterministic); wall clock: tick budget {} ms, ticks over {} (varies with machine load)</p>",
        count(&s["tick_iterations"]["p99"]),
        count(&s["tick_iterations"]["max"]),
        count(&s["tick_iteration_budget"]),
        count(&s["solver_budget_misses"]),
        budget.map_or_else(|| NA.to_string(), |b| format!("{b}")),
        count(&s["wall_clock_deadline_misses"])
    );
    Ok(())
}

/// The events table with a key frame for each of the first 24; returns the key frames drawn
/// and the renderer's adapter (`adapter.txt` beside the run, else the one that drew them).
fn events(
    h: &mut String,
    events: &[Value],
    dir: &Path,
    mech: &Mechanism,
) -> Result<(usize, Option<String>), ReportError> {
    #[cfg_attr(not(feature = "render"), allow(unused_mut))]
    let mut key_frames = 0;
    #[cfg_attr(not(feature = "render"), allow(unused_mut))]
    let mut adapter = std::fs::read_to_string(dir.join("adapter.txt"))
        .ok()
        .map(|s| s.trim().to_string());
    let _ = write!(h, "<h2>Events ({})</h2>", events.len());
    if events.is_empty() {
        return Ok((key_frames, adapter));
    }
    #[cfg(feature = "render")]
    let mut keys = KeyFrames::new(dir, mech)?;
    #[cfg(not(feature = "render"))]
    let _ = mech;
    #[cfg(feature = "render")]
    if adapter.is_none() {
        adapter = Some(keys.renderer.adapter.to_string());
    }
    h.push_str("<table><tr><th>kind</th><th>element</th><th>start [s]</th><th>end [s]</th><th>worst</th><th>limit</th><th>unit</th><th>key frame</th></tr>");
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
        let _ = write!(h, "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{img}</td></tr>",
            esc(e["kind"].as_str().unwrap_or("")), esc(e["element"].as_str().unwrap_or("")), num(&e["start_s"]), num(&e["end_s"]), num(&e["worst"]), num(&e["limit"]), esc(e["unit"].as_str().unwrap_or("–")));
    }
    h.push_str("</table>");
    Ok((key_frames, adapter))
}

/// `review.mp4` embedded, if the run has one; says whether it did.
fn video(h: &mut String, dir: &Path) -> bool {
    let Ok(bytes) = std::fs::read(dir.join("review.mp4")) else {
        return false;
    };
    let _ = write!(h, "<h2>Review video</h2><video controls width=\"960\" src=\"data:video/mp4;base64,{}\"></video>", base64::engine::general_purpose::STANDARD.encode(bytes));
    true
}

/// The cueing configuration as recorded, the renderer adapter, the end of the page.
fn configuration(h: &mut String, config: &Value, adapter: Option<&str>) {
    let _ = write!(
        h,
        "<h2>Run configuration</h2><pre>{}</pre>",
        esc(&serde_json::to_string_pretty(config).unwrap_or_default())
    );
    let _ = write!(
        h,
        "<p>renderer adapter: {}</p></body></html>",
        esc(adapter.unwrap_or("none (no render feature or nothing rendered)"))
    );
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The overview says whether a safety filter ran and what it did, never a count it lacks.
    #[test]
    fn the_overview_names_the_safety_filters_interventions_or_its_absence() {
        let f = |v: Value| filter_line(&v);
        assert_eq!(f(Value::Null), "no safety filter judged the commands");
        assert_eq!(
            f(serde_json::json!({"interventions": 0, "recovering": 0, "first_t_s": null})),
            "the safety filter passed every command"
        );
        let some = f(serde_json::json!({"interventions": 8, "recovering": 1, "first_t_s": 43.86}));
        assert!(
            some.contains("<b>8</b>")
                && some.contains("1 from outside")
                && some.contains("43.86 s"),
            "{some}"
        );
        assert!(f(serde_json::json!({})).contains("missing"));
    }
}
