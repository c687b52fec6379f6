//! The `[check]` criteria in words: each criterion beside what the run measured, its bound, the
//! unit and whether it held. `summary.json` stores the criteria as `eval::check::Criterion`
//! serialised by serde (`{"MinCorrelation": [0, 0.7]}`: an axis index into `AXES`, then the
//! bound) and only the failures with their figures; a criterion that held takes its measured
//! figure from the rest of the summary, as `eval::outcome` did.

use serde_json::Value;

use crate::{esc, num, NA};

/// The perceived-cue axes in the order of `eval::fidelity::AXES` (the index a criterion
/// stores): id, words, unit.
pub(crate) const AXES: [(&str, &str, &str); 6] = [
    ("fx", "specific force fx (surge)", "m/s²"),
    ("fy", "specific force fy (sway)", "m/s²"),
    ("fz", "specific force fz (heave)", "m/s²"),
    ("wx", "angular velocity ωx (roll)", "rad/s"),
    ("wy", "angular velocity ωy (pitch)", "rad/s"),
    ("wz", "angular velocity ωz (yaw)", "rad/s"),
];

/// How a bound compares.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Sense {
    AtMost,
    AtLeast,
}

/// How a figure is shown.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Fmt {
    Number,
    /// A whole number (events, ticks).
    Count,
    /// A fraction of a limit, shown ×100 (in %).
    Percent,
}

/// One criterion of the table.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Row {
    /// The failure id (`collisions`, `min_correlation_fx`, the prefix `breaches.`).
    pub id: String,
    pub words: String,
    pub measured: Option<f64>,
    pub bound: Option<f64>,
    sense: Sense,
    pub unit: &'static str,
    fmt: Fmt,
    /// The messages of the failures of this criterion (none: it held).
    pub failures: Vec<String>,
}

impl Row {
    fn new(
        id: String,
        words: String,
        sense: Sense,
        bound: Option<f64>,
        unit: &'static str,
    ) -> Self {
        Self {
            id,
            words,
            measured: None,
            bound,
            sense,
            unit,
            fmt: if unit == "events" || unit == "ticks" || unit == "QPs" {
                Fmt::Count
            } else {
                Fmt::Number
            },
            failures: Vec::new(),
        }
    }

    fn matches(&self, failure_id: &str) -> bool {
        match self.id.strip_suffix('.') {
            Some(prefix) => failure_id
                .strip_prefix(prefix)
                .is_some_and(|k| k.starts_with('.')),
            None => failure_id == self.id,
        }
    }

    fn figure(&self, v: Option<f64>) -> String {
        match v {
            Some(x) if !x.is_finite() => NA.into(),
            Some(x) if self.fmt == Fmt::Percent => format!("{:.1}", 100.0 * x),
            Some(x) if self.fmt == Fmt::Count && x.fract() == 0.0 => format!("{x}"),
            Some(x) => num(&Value::from(x)),
            None => NA.into(),
        }
    }

    fn bound_text(&self) -> String {
        let op = match self.sense {
            Sense::AtMost => "≤",
            Sense::AtLeast => "≥",
        };
        format!("{op} {}", self.figure(self.bound))
    }
}

fn axis(v: &Value) -> Option<(usize, &'static (&'static str, &'static str, &'static str))> {
    let a = v.as_u64()? as usize;
    AXES.get(a).map(|x| (a, x))
}

/// A fidelity figure of an axis: `pair` (`twin_vs_vehicle`, …), `field` (`rmse`, …).
fn fidelity(summary: &Value, a: usize, pairs: &[&str], field: &str) -> Option<f64> {
    let ax = &summary["fidelity"]["axes"][a];
    pairs
        .iter()
        .map(|p| &ax[*p])
        .find(|m| m.is_object())
        .and_then(|m| m[field].as_f64())
}

/// The worst peak use of a DOF or leg stroke, on the twin (or the ideal plant without one).
fn worst_peak_use(summary: &Value) -> Option<(f64, String)> {
    let ws = &summary["workspace"];
    let rows = ws["twin"].as_array().or(ws["ideal"].as_array())?;
    rows.iter()
        .filter_map(|u| {
            Some((
                u["peak_fraction"].as_f64()?,
                u["name"].as_str()?.to_string(),
            ))
        })
        .max_by(|a, b| a.0.total_cmp(&b.0))
}

/// A criterion as stored (`{"Variant": value}`), in words with its measured figure; `None`
/// for one this report does not know.
fn row_of(item: &Value, summary: &Value) -> Option<Row> {
    let (kind, v) = item.as_object().filter(|o| o.len() == 1)?.iter().next()?;
    let s = &summary["summary"];
    let (pair_v, pair_i) = (&v[0], v[1].as_f64());
    let mut row = match kind.as_str() {
        "Collisions" => {
            let mut r = Row::new(
                "collisions".into(),
                "collision events of the twin".into(),
                Sense::AtMost,
                v.as_f64(),
                "events",
            );
            r.measured = summary["collisions"].as_f64();
            r
        }
        "Breaches" => {
            let allowed: Vec<&str> = v.as_array()?.iter().filter_map(Value::as_str).collect();
            let words = if allowed.is_empty() {
                "limit breaches of any kind".to_string()
            } else {
                format!("limit breaches of kinds other than {}", allowed.join(", "))
            };
            let mut r = Row::new(
                "breaches.".into(),
                words,
                Sense::AtMost,
                Some(0.0),
                "events",
            );
            r.measured = summary["breaches"].as_object().map(|b| {
                b.iter()
                    .filter(|(k, _)| !allowed.contains(&k.as_str()))
                    .filter_map(|(_, n)| n.as_f64())
                    .fold(0.0, |a, n| a + n)
            });
            r
        }
        "SolverBudgetMisses" => {
            let mut r = Row::new(
                "solver_budget_misses".into(),
                "ticks over the solver-iteration budget".into(),
                Sense::AtMost,
                v.as_f64(),
                "ticks",
            );
            r.measured = s["solver_budget_misses"].as_f64();
            r
        }
        "WallClockDeadlineMisses" => {
            let mut r = Row::new(
                "wall_clock_deadline_misses".into(),
                "ticks over the wall-clock tick budget".into(),
                Sense::AtMost,
                v.as_f64(),
                "ticks",
            );
            r.measured = s["wall_clock_deadline_misses"].as_f64();
            r
        }
        "InfeasibleQps" => {
            let mut r = Row::new(
                "infeasible_qps".into(),
                "infeasible MPC QPs".into(),
                Sense::AtMost,
                v.as_f64(),
                "QPs",
            );
            r.measured = s["qp"]["infeasible"].as_f64();
            r
        }
        "MaxTrackingErrorM" => {
            let mut r = Row::new(
                "max_tracking_error_m".into(),
                "largest servo tracking error of the twin".into(),
                Sense::AtMost,
                v.as_f64(),
                "m",
            );
            r.measured = summary["max_tracking_error_m"].as_f64();
            r
        }
        "MaxPeakUse" => {
            let worst = worst_peak_use(summary);
            let words = match &worst {
                Some((_, name)) => format!("peak use of any DOF or leg stroke (worst: {name})"),
                None => "peak use of any DOF or leg stroke".into(),
            };
            let mut r = Row::new(
                "max_peak_use".into(),
                words,
                Sense::AtMost,
                v.as_f64(),
                "% of limit",
            );
            r.fmt = Fmt::Percent;
            r.measured = worst.map(|w| w.0);
            r
        }
        "MinCorrelation" => {
            let (a, (id, words, _)) = axis(pair_v)?;
            let mut r = Row::new(
                format!("min_correlation_{id}"),
                format!("correlation of the perceived {words} with the vehicle's"),
                Sense::AtLeast,
                pair_i,
                "–",
            );
            r.measured = fidelity(
                summary,
                a,
                &["twin_vs_vehicle", "ideal_vs_vehicle"],
                "correlation",
            );
            r
        }
        "MaxRmse" => {
            let (a, (id, words, unit)) = axis(pair_v)?;
            let mut r = Row::new(
                format!("max_rmse_{id}"),
                format!("RMSE of the perceived {words} against the vehicle's"),
                Sense::AtMost,
                pair_i,
                unit,
            );
            r.measured = fidelity(summary, a, &["twin_vs_vehicle", "ideal_vs_vehicle"], "rmse");
            r
        }
        "MaxRmseTwinVsIdeal" => {
            let (a, (id, words, unit)) = axis(pair_v)?;
            let mut r = Row::new(
                format!("max_rmse_twin_vs_ideal_{id}"),
                format!("RMSE of the perceived {words}, twin against ideal plant"),
                Sense::AtMost,
                pair_i,
                unit,
            );
            r.measured = fidelity(summary, a, &["twin_vs_ideal"], "rmse");
            r
        }
        "MaxFalseCueS" => {
            let (a, (id, words, _)) = axis(pair_v)?;
            let mut r = Row::new(
                format!("max_false_cue_s_{id}"),
                format!("duration of false cues on the perceived {words}"),
                Sense::AtMost,
                pair_i,
                "s",
            );
            r.measured = fidelity(
                summary,
                a,
                &["twin_vs_vehicle", "ideal_vs_vehicle"],
                "false_cue_duration_s",
            );
            r
        }
        "UnreachableTicks" => {
            let mut r = Row::new(
                "unreachable_ticks".into(),
                "ticks commanding a pose the mechanism cannot reach".into(),
                Sense::AtMost,
                v.as_f64(),
                "ticks",
            );
            r.measured = summary["figures"]["unreachable_ticks"].as_f64();
            r
        }
        "FilterInterventions" => {
            let mut r = Row::new(
                "filter_interventions".into(),
                "ticks the safety filter changed the MCA's command".into(),
                Sense::AtMost,
                v.as_f64(),
                "ticks",
            );
            r.measured = summary["figures"]["filter_interventions"].as_f64();
            r
        }
        "MaxLoopClosureErrorM" => {
            let mut r = Row::new(
                "max_loop_closure_error_m".into(),
                "largest loop-closure gap of a leg on the twin".into(),
                Sense::AtMost,
                v.as_f64(),
                "m",
            );
            r.measured = summary["figures"]["max_loop_closure_error_m"].as_f64();
            r
        }
        "MaxTiltAboveThresholdS" => {
            let limit = summary["figures"]["tilt_rate_limit_dps"].as_f64();
            let words = match limit {
                Some(l) => format!("time the head's roll or pitch rate is above {l:.1} °/s"),
                None => "time the head's roll or pitch rate is above the tilt threshold".into(),
            };
            let mut r = Row::new(
                "max_tilt_above_threshold_s".into(),
                words,
                Sense::AtMost,
                v.as_f64(),
                "s",
            );
            r.measured = summary["figures"]["tilt_above_threshold_s"].as_f64();
            r
        }
        _ => return None,
    };
    row.measured = row.measured.filter(|m| m.is_finite());
    Some(row)
}

/// The rows of the criteria table: every stored criterion (its failures' figures take
/// precedence over what the summary says), then any failure no criterion accounts for.
pub(crate) fn rows(check: &Value, summary: &Value) -> (Vec<Row>, Vec<String>) {
    let mut unknown = Vec::new();
    let mut rows: Vec<Row> = Vec::new();
    for item in check["criteria"].as_array().into_iter().flatten() {
        match row_of(item, summary) {
            Some(r) => rows.push(r),
            None => unknown.push(item.to_string()),
        }
    }
    for f in check["failures"].as_array().into_iter().flatten() {
        let id = f["criterion"].as_str().unwrap_or("");
        let message = f["message"].as_str().unwrap_or("").to_string();
        let measured = f["measured"].as_f64().filter(|m| m.is_finite());
        match rows.iter_mut().find(|r| r.matches(id)) {
            // a breach kind's failure counts that kind; the row sums every kind not allowed
            Some(r) if r.id.ends_with('.') => r.failures.push(message),
            Some(r) => {
                r.measured = measured;
                r.failures.push(message);
            }
            None => {
                let mut r = Row::new(
                    id.to_string(),
                    id.to_string(),
                    Sense::AtMost,
                    f["bound"].as_f64(),
                    "",
                );
                r.measured = measured;
                r.failures.push(message);
                rows.push(r);
            }
        }
    }
    (rows, unknown)
}

/// The criteria table (`expect_fail`: the criterion this run was meant to fail).
pub(crate) fn table(rows: &[Row], expect_fail: Option<&str>) -> String {
    let mut h = String::from(
        "<table class=\"criteria\"><tr><th>criterion</th><th>measured</th><th>bound</th><th>unit</th><th>result</th><th>detail</th></tr>",
    );
    for r in rows {
        let expected = expect_fail.is_some_and(|w| r.matches(w));
        let (class, verdict) = match (r.failures.is_empty(), expected) {
            (true, false) => ("pass", "pass"),
            (true, true) => ("fail", "pass (expected to fail)"),
            (false, true) => ("pass", "fail (as expected)"),
            (false, false) => ("fail", "fail"),
        };
        h += &format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"{class}\">{verdict}</td><td>{}</td></tr>",
            esc(&r.words),
            r.figure(r.measured),
            esc(&r.bound_text()),
            esc(r.unit),
            esc(&r.failures.join("; "))
        );
    }
    h + "</table>"
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn summary() -> Value {
        json!({
            "collisions": 0,
            "breaches": {"tracking_error": 2, "actuator_fault": 1},
            "max_tracking_error_m": 0.0032,
            "summary": {"solver_budget_misses": 0, "qp": {"infeasible": 0}},
            "fidelity": {"axes": [
                {"axis": "fx", "twin_vs_vehicle": {"correlation": 0.876, "rmse": 0.4455, "false_cue_duration_s": 3.35},
                 "twin_vs_ideal": {"rmse": 0.0301}},
                {"axis": "fy", "twin_vs_vehicle": {"correlation": 0.7795, "rmse": 0.3723, "false_cue_duration_s": 1.94}}
            ]},
            "workspace": {"twin": [{"name": "rail_x", "peak_fraction": 0.72}, {"name": "yaw", "peak_fraction": 0.974}]},
        })
    }

    #[test]
    fn criteria_are_named_in_words_with_the_axis_measured_figure_bound_and_unit() {
        let check = json!({"criteria": [
            {"MinCorrelation": [1, 0.7]}, {"MaxRmseTwinVsIdeal": [0, 0.1]},
            {"MaxTrackingErrorM": 0.01}, {"MaxPeakUse": 1.0}, {"MaxFalseCueS": [0, 5.0]}
        ], "failures": []});
        let (rows, unknown) = rows(&check, &summary());
        assert!(unknown.is_empty());
        let html = table(&rows, None);
        for row in [
            "<td>correlation of the perceived specific force fy (sway) with the vehicle's</td><td>0.7795</td><td>≥ 0.7000</td><td>–</td><td class=\"pass\">pass</td>",
            "<td>RMSE of the perceived specific force fx (surge), twin against ideal plant</td><td>0.0301</td><td>≤ 0.1000</td><td>m/s²</td>",
            "<td>largest servo tracking error of the twin</td><td>0.0032</td><td>≤ 0.0100</td><td>m</td>",
            "<td>peak use of any DOF or leg stroke (worst: yaw)</td><td>97.4</td><td>≤ 100.0</td><td>% of limit</td>",
            "<td>duration of false cues on the perceived specific force fx (surge)</td><td>3.3500</td><td>≤ 5.0000</td><td>s</td>",
        ] {
            assert!(html.contains(row), "{row}\nin {html}");
        }
        assert!(!html.contains("MinCorrelation") && !html.contains("[1,"));
    }

    #[test]
    fn a_failed_criterion_shows_its_failure_figure_and_message() {
        let check = json!({"criteria": [{"Breaches": ["tracking_error"]}, {"Collisions": 0}, {"MaxRmse": [0, 0.3]}],
        "failures": [
            {"criterion": "breaches.actuator_fault", "measured": 1.0, "bound": 0.0, "message": "breaches: 1 × actuator_fault"},
            {"criterion": "max_rmse_fx", "measured": 0.4455, "bound": 0.3, "message": "max_rmse_fx: 0.4455 > 0.3"}
        ]});
        let (rows, _) = rows(&check, &summary());
        let html = table(&rows, Some("breaches.actuator_fault"));
        assert!(html.contains("<td>limit breaches of kinds other than tracking_error</td><td>1</td><td>≤ 0</td><td>events</td><td class=\"pass\">fail (as expected)</td><td>breaches: 1 × actuator_fault</td>"), "{html}");
        let none = json!({"criteria": [{"Breaches": []}], "failures": []});
        let (clean, _) = super::rows(&none, &json!({"breaches": {}}));
        assert!(table(&clean, None).contains("<td>limit breaches of any kind</td><td>0</td>"));
        assert!(html.contains("<td>collision events of the twin</td><td>0</td><td>≤ 0</td><td>events</td><td class=\"pass\">pass</td>"), "{html}");
        assert!(html.contains("<td>0.4455</td><td>≤ 0.3000</td><td>m/s²</td><td class=\"fail\">fail</td><td>max_rmse_fx: 0.4455 &gt; 0.3</td>"), "{html}");
    }

    #[test]
    fn a_failure_no_known_criterion_accounts_for_gets_a_row_of_its_own() {
        let check = json!({"criteria": [{"FutureCriterion": 3}], "failures": [
            {"criterion": "future", "measured": null, "bound": 1.0, "message": "no figure"}]});
        let (rows, unknown) = rows(&check, &summary());
        assert_eq!(unknown, vec!["{\"FutureCriterion\":3}".to_string()]);
        let html = table(&rows, None);
        assert!(html.contains("<td>future</td><td>n/a</td><td>≤ 1.0000</td><td></td><td class=\"fail\">fail</td><td>no figure</td>"), "{html}");
    }

    #[test]
    fn breach_rows_match_only_their_own_prefix() {
        let r = Row::new(
            "breaches.".into(),
            String::new(),
            Sense::AtMost,
            Some(0.0),
            "",
        );
        assert!(r.matches("breaches.leg_stroke"));
        assert!(!r.matches("breaches"));
        assert!(!r.matches("breachesx.y"));
        let c = Row::new(
            "collisions".into(),
            String::new(),
            Sense::AtMost,
            Some(0.0),
            "",
        );
        assert!(c.matches("collisions") && !c.matches("collisions2"));
    }
}
