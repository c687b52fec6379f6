//! Safety criteria (`[check]` tables) and their verdicts.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::fidelity::{Fidelity, Thresholds, AXES};
use crate::workspace::Workspace;
use crate::EvalError;

/// One bound of a `[check]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Criterion {
    /// At most this many collision events.
    Collisions(usize),
    /// Breach kinds allowed (any other kind that occurs fails).
    Breaches(Vec<String>),
    /// At most this many ticks over the deterministic solver-iteration budget.
    SolverBudgetMisses(usize),
    /// At most this many ticks over the wall-clock budget: depends on machine load, so only a
    /// suite that asks for it (`wall_clock_deadline_misses = N`) judges it.
    WallClockDeadlineMisses(usize),
    InfeasibleQps(usize),
    MaxTrackingErrorM(f64),
    /// Lowest Pearson correlation of the twin's perceived cue with the vehicle's on an axis.
    MinCorrelation(usize, f64),
    /// Highest RMSE of the twin's perceived cue against the vehicle's.
    MaxRmse(usize, f64),
    /// Highest RMSE of the twin's perceived cue against the ideal plant's.
    MaxRmseTwinVsIdeal(usize, f64),
    /// Longest total duration of false cues of the twin against the vehicle, s.
    MaxFalseCueS(usize, f64),
    /// Highest peak use of any DOF or leg stroke on the twin (1 = at a limit).
    MaxPeakUse(f64),
}

/// A parsed `[check]` table.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Criteria {
    pub criteria: Vec<Criterion>,
    /// Faults injected into the run (`KIND@TIME`, see `cuetwin run --fault`).
    pub faults: Vec<String>,
    /// The criterion id this run must fail (e.g. `breaches.actuator_fault`): a fault-injected
    /// run that the monitor catches passes as a test case.
    pub expect_fail: Option<String>,
    pub thresholds: Thresholds,
}

/// JSON writes a NaN (an undefined figure, e.g. the correlation of a constant signal) as
/// `null`; read it back as NaN so shard results merge.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// A failed criterion with its figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    /// `collisions`, `breaches.<kind>`, `min_correlation_fx`, …
    pub criterion: String,
    #[serde(deserialize_with = "nan_if_null")]
    pub measured: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub bound: f64,
    pub message: String,
}

/// What a case measured, for the criteria.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    pub collisions: usize,
    pub breaches: BTreeMap<String, usize>,
    pub solver_budget_misses: usize,
    /// Wall clock: varies with machine load.
    pub wall_clock_deadline_misses: usize,
    pub infeasible_qps: usize,
    pub max_tracking_error_m: f64,
    pub max_loop_closure_error_m: f64,
    /// Simulated per wall-clock second of the twin run (NaN on the ideal plant).
    #[serde(deserialize_with = "nan_if_null")]
    pub realtime_factor: f64,
    pub fidelity: Fidelity,
    pub workspace: Workspace,
}

/// The message of a failed upper bound: the figure over it, NaN, or not measured.
fn over(name: &str, measured: Option<f64>, max: f64, unit: &str) -> String {
    match measured {
        Some(r) if r.is_nan() => format!("{name}: undefined (NaN) against {max}{unit}"),
        Some(r) => format!("{name}: {r:.4}{unit} > {max}{unit}"),
        None => format!(
            "{name}: not measured on this run (twin-vs-ideal figures need the twin with the ideal plant beside it)"
        ),
    }
}

/// Largest perception threshold accepted (m/s² or deg/s).
const THRESHOLD_MAX: f64 = 100.0;

/// The accepted range of a numeric `[check]` bound.
fn range_of(key: &str) -> (f64, f64) {
    if key.starts_with("min_correlation_") {
        (-1.0, 1.0)
    } else if key.starts_with("max_rmse_") {
        (0.0, 100.0)
    } else if key.starts_with("max_false_cue_s_") {
        (0.0, 86_400.0)
    } else if key == "max_tracking_error_m" {
        (0.0, 1.0)
    } else {
        // max_peak_use: 1 = at a limit
        (0.0, 100.0)
    }
}

fn axis_of(key: &str, prefix: &str) -> Option<usize> {
    key.strip_prefix(prefix)
        .and_then(|a| AXES.iter().position(|x| *x == a))
}

impl Criteria {
    /// Parses a `[check]` table; `source` names the file(s) it came from for errors.
    pub fn parse(table: &toml::Table, source: &str) -> Result<Self, EvalError> {
        let bad = |field: &str, problem: String, fix: &str| EvalError::Check {
            origin: source.to_string(),
            field: field.to_string(),
            problem,
            fix: fix.to_string(),
        };
        let count = |k: &str, v: &toml::Value| {
            v.as_integer()
                .filter(|n| *n >= 0)
                .map(|n| n as usize)
                .ok_or_else(|| {
                    bad(
                        k,
                        format!("{v} is not a count"),
                        "a whole number ≥ 0, e.g. 0",
                    )
                })
        };
        // every bound has a physical range: a correlation in [-1, 1], an RMSE of a perceived
        // cue below 100 (m/s² or rad/s), a tracking error below 1 m, …
        let number = |k: &str, v: &toml::Value| {
            let (lo, hi) = range_of(k);
            v.as_float()
                .or_else(|| v.as_integer().map(|i| i as f64))
                .filter(|x| x.is_finite() && *x >= lo && *x <= hi)
                .ok_or_else(|| {
                    bad(
                        k,
                        format!("{v} is outside [{lo}, {hi}]"),
                        &format!("a finite number in [{lo}, {hi}]"),
                    )
                })
        };
        let mut c = Criteria::default();
        for (k, v) in table {
            let item = match k.as_str() {
                "collisions" => Criterion::Collisions(count(k, v)?),
                "solver_budget_misses" => Criterion::SolverBudgetMisses(count(k, v)?),
                "wall_clock_deadline_misses" => Criterion::WallClockDeadlineMisses(count(k, v)?),
                "deadline_misses" => {
                    return Err(bad(
                        k,
                        "is ambiguous: a wall-clock count changes the verdict with machine load".into(),
                        "use solver_budget_misses (deterministic: solver iterations per tick against [cueing] tick_iteration_budget) or, to judge wall-clock time on a dedicated machine, wall_clock_deadline_misses",
                    ))
                }
                "infeasible_qps" => Criterion::InfeasibleQps(count(k, v)?),
                "max_tracking_error_m" => Criterion::MaxTrackingErrorM(number(k, v)?),
                "max_peak_use" => Criterion::MaxPeakUse(number(k, v)?),
                "breaches" | "faults" => {
                    let list = v
                        .as_array()
                        .and_then(|a| {
                            a.iter()
                                .map(|x| x.as_str().map(str::to_string))
                                .collect::<Option<Vec<_>>>()
                        })
                        .ok_or_else(|| {
                            bad(
                                k,
                                format!("{v} is not a list of strings"),
                                "e.g. [\"tracking_error\"]",
                            )
                        })?;
                    if k == "faults" {
                        for f in &list {
                            twin::parse_fault(f)
                                .map_err(|e| bad(k, e.to_string(), "fix the fault"))?;
                        }
                        c.faults = list;
                        continue;
                    }
                    Criterion::Breaches(list)
                }
                "expect_fail" => {
                    c.expect_fail = Some(
                        v.as_str()
                            .ok_or_else(|| {
                                bad(
                                    k,
                                    format!("{v} is not a string"),
                                    "a criterion id, e.g. \"breaches.actuator_fault\"",
                                )
                            })?
                            .to_string(),
                    );
                    continue;
                }
                "thresholds" => {
                    c.thresholds = v.clone().try_into().map_err(|e: toml::de::Error| {
                        bad(k, e.message().to_string(), "fields surge_mps2, sway_mps2, heave_mps2, roll_dps, pitch_dps, yaw_dps")
                    })?;
                    for (name, x) in c.thresholds.named() {
                        if !(x.is_finite() && x > 0.0 && x <= THRESHOLD_MAX) {
                            return Err(bad(
                                &format!("thresholds.{name}"),
                                format!("{x} is outside (0, {THRESHOLD_MAX}]"),
                                "a positive perception threshold (m/s² or deg/s), e.g. 0.17",
                            ));
                        }
                    }
                    continue;
                }
                _ => {
                    if let Some(a) = axis_of(k, "min_correlation_") {
                        Criterion::MinCorrelation(a, number(k, v)?)
                    } else if let Some(a) = axis_of(k, "max_rmse_twin_vs_ideal_") {
                        Criterion::MaxRmseTwinVsIdeal(a, number(k, v)?)
                    } else if let Some(a) = axis_of(k, "max_rmse_") {
                        Criterion::MaxRmse(a, number(k, v)?)
                    } else if let Some(a) = axis_of(k, "max_false_cue_s_") {
                        Criterion::MaxFalseCueS(a, number(k, v)?)
                    } else {
                        return Err(bad(
                            k,
                            "is not a criterion".into(),
                            "use collisions, breaches, solver_budget_misses, wall_clock_deadline_misses, infeasible_qps, max_tracking_error_m, max_peak_use, min_correlation_AXIS, max_rmse_AXIS, max_rmse_twin_vs_ideal_AXIS, max_false_cue_s_AXIS (AXIS: fx fy fz wx wy wz), faults, expect_fail, thresholds",
                        ));
                    }
                }
            };
            c.criteria.push(item);
        }
        Ok(c)
    }

    /// Every criterion that `o` fails, in key order of the table.
    pub fn failures(&self, o: &Outcome) -> Vec<Failure> {
        let mut out = Vec::new();
        let mut fail = |criterion: String, measured: f64, bound: f64, message: String| {
            out.push(Failure {
                criterion,
                measured,
                bound,
                message,
            })
        };
        let twin_axis = |a: usize| {
            o.fidelity
                .axes
                .get(a)
                .and_then(|x| x.twin_vs_vehicle.or(x.ideal_vs_vehicle))
        };
        for c in &self.criteria {
            match c {
                Criterion::Collisions(max) if o.collisions > *max => fail(
                    "collisions".into(),
                    o.collisions as f64,
                    *max as f64,
                    format!("collisions: {} > {max}", o.collisions),
                ),
                Criterion::Breaches(allowed) => {
                    for (kind, n) in &o.breaches {
                        if *n > 0 && !allowed.contains(kind) {
                            fail(
                                format!("breaches.{kind}"),
                                *n as f64,
                                0.0,
                                format!("breaches: {n} × {kind} (allowed: {allowed:?})"),
                            );
                        }
                    }
                }
                Criterion::SolverBudgetMisses(max) if o.solver_budget_misses > *max => fail(
                    "solver_budget_misses".into(),
                    o.solver_budget_misses as f64,
                    *max as f64,
                    format!(
                        "solver_budget_misses: {} ticks over the iteration budget > {max}",
                        o.solver_budget_misses
                    ),
                ),
                Criterion::WallClockDeadlineMisses(max) if o.wall_clock_deadline_misses > *max => {
                    fail(
                        "wall_clock_deadline_misses".into(),
                        o.wall_clock_deadline_misses as f64,
                        *max as f64,
                        format!(
                            "wall_clock_deadline_misses: {} > {max}",
                            o.wall_clock_deadline_misses
                        ),
                    )
                }
                Criterion::InfeasibleQps(max) if o.infeasible_qps > *max => fail(
                    "infeasible_qps".into(),
                    o.infeasible_qps as f64,
                    *max as f64,
                    format!("infeasible_qps: {} > {max}", o.infeasible_qps),
                ),
                Criterion::MaxTrackingErrorM(max) if o.max_tracking_error_m > *max => fail(
                    "max_tracking_error_m".into(),
                    o.max_tracking_error_m,
                    *max,
                    format!(
                        "max_tracking_error_m: {:.4} m > {max} m",
                        o.max_tracking_error_m
                    ),
                ),
                Criterion::MaxPeakUse(max) => {
                    let worst = o
                        .workspace
                        .twin
                        .iter()
                        .chain(o.workspace.ideal.iter())
                        .next()
                        .and_then(|u| {
                            u.iter()
                                .max_by(|a, b| a.peak_fraction.total_cmp(&b.peak_fraction))
                        });
                    match worst {
                        Some(u) if u.peak_fraction <= *max => {}
                        Some(u) => fail(
                            "max_peak_use".into(),
                            u.peak_fraction,
                            *max,
                            format!(
                                "max_peak_use: {} at {:.3} of its limit > {max}",
                                u.name, u.peak_fraction
                            ),
                        ),
                        None => fail(
                            "max_peak_use".into(),
                            f64::NAN,
                            *max,
                            "max_peak_use: not measured on this run".into(),
                        ),
                    }
                }
                Criterion::MinCorrelation(a, min) => {
                    let r = twin_axis(*a).and_then(|m| m.correlation);
                    if r.is_none_or(|r| r < *min) {
                        let shown = r.map_or("undefined (a constant signal)".into(), |r| {
                            format!("{r:.3}")
                        });
                        fail(
                            format!("min_correlation_{}", AXES[*a]),
                            r.unwrap_or(f64::NAN),
                            *min,
                            format!("min_correlation_{}: {shown} < {min}", AXES[*a]),
                        );
                    }
                }
                // a bound whose figure this run did not measure (or measured as NaN) fails:
                // a gate must not pass what it could not check
                Criterion::MaxRmse(a, max) => {
                    let r = twin_axis(*a).map(|m| m.rmse);
                    if !r.is_some_and(|r| r <= *max) {
                        let name = format!("max_rmse_{}", AXES[*a]);
                        fail(
                            name.clone(),
                            r.unwrap_or(f64::NAN),
                            *max,
                            over(&name, r, *max, ""),
                        );
                    }
                }
                Criterion::MaxRmseTwinVsIdeal(a, max) => {
                    let r = o
                        .fidelity
                        .axes
                        .get(*a)
                        .and_then(|x| x.twin_vs_ideal)
                        .map(|m| m.rmse);
                    if !r.is_some_and(|r| r <= *max) {
                        let name = format!("max_rmse_twin_vs_ideal_{}", AXES[*a]);
                        fail(
                            name.clone(),
                            r.unwrap_or(f64::NAN),
                            *max,
                            over(&name, r, *max, ""),
                        );
                    }
                }
                Criterion::MaxFalseCueS(a, max) => {
                    let r = twin_axis(*a).map(|m| m.false_cue_duration_s);
                    if !r.is_some_and(|r| r <= *max) {
                        let name = format!("max_false_cue_s_{}", AXES[*a]);
                        fail(
                            name.clone(),
                            r.unwrap_or(f64::NAN),
                            *max,
                            over(&name, r, *max, " s"),
                        );
                    }
                }
                _ => {}
            }
        }
        out
    }
}
