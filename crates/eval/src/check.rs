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
    /// At most this many ticks whose commanded 8-DOF pose the mechanism cannot reach.
    UnreachableTicks(usize),
    /// At most this many ticks whose MCA command the safety filter changed.
    FilterInterventions(usize),
    /// Largest gap of a leg's loop closure on the twin, m.
    MaxLoopClosureErrorM(f64),
    /// Longest time the head's roll or pitch rate spends above the tilt-rate threshold
    /// ([`TILT_RATE_THRESHOLD_DPS`] plus the servo-ripple tolerance), s.
    MaxTiltAboveThresholdS(f64),
}

/// The rate of tilt the MCA plans with and the threshold of perceived rotation, deg/s: above
/// it the driver feels the cabin tilt instead of a sustained acceleration.
pub const TILT_RATE_THRESHOLD_DPS: f64 = 3.0;

/// What a tilt rate may exceed [`TILT_RATE_THRESHOLD_DPS`] by before it counts, deg/s: room
/// for the twin's servo ripple at the head. On slalom (the bundled scenario with the fastest
/// tilt) the head's roll rate on the twin differs from the body rate of the commanded motion by
/// 0.0038 deg/s RMS, 0.017 at most, all of it below 5 Hz; above 10 Hz (the servo ripple) it is
/// 0.00012 RMS, 0.0013 at most. 0.05 is three times the worst difference and forty times the
/// worst ripple, and a hundredth of what a driver notices.
pub const TILT_RATE_RIPPLE_DPS: f64 = 0.05;

/// The built-in criteria every case is judged by (`allow_breaches = []`: none allowed): a
/// `suite.toml` or a scenario's `[check]` changes one only by naming its key.
pub const BUILTIN: &str = "collisions = 0\nallow_breaches = []\ninfeasible_qps = 0\nunreachable_ticks = 0\nfilter_interventions = 0\nmax_tilt_above_threshold_s = 0.0\nmax_loop_closure_error_m = 0.0001\n";

/// The built-in criteria as a `[check]` table.
pub fn builtin() -> toml::Table {
    toml::from_str(BUILTIN).expect("the built-in criteria parse")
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
    /// Criterion ids that may fail too as consequences of the expected failure (a stalled leg
    /// also leaves the twin off its setpoint: `breaches.tracking_error`). Every other
    /// criterion must still pass.
    #[serde(default)]
    pub also_fails: Vec<String>,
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

/// A criterion this run could not judge, and why (never a pass, never a failure).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct NotAssessed {
    pub criterion: String,
    pub reason: String,
}

/// Every criterion of a run sorted into failed and not assessed (the rest held).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Assessment {
    pub failures: Vec<Failure>,
    pub not_assessed: Vec<NotAssessed>,
}

/// What a case measured, for the criteria.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// The twin ran (collisions, breaches, tracking and loop closure are measured).
    #[serde(default)]
    pub twin: bool,
    pub collisions: usize,
    pub breaches: BTreeMap<String, usize>,
    pub solver_budget_misses: usize,
    /// Wall clock: varies with machine load.
    pub wall_clock_deadline_misses: usize,
    pub infeasible_qps: usize,
    /// Ticks whose commanded 8-DOF pose the mechanism cannot reach.
    #[serde(default)]
    pub unreachable_ticks: usize,
    /// Ticks whose MCA command the safety filter changed (`None`: no filter judged the
    /// commands, e.g. an external MCA's).
    #[serde(default)]
    pub filter_interventions: Option<usize>,
    pub max_tracking_error_m: f64,
    pub max_loop_closure_error_m: f64,
    /// Time the head's roll or pitch rate spent above the tilt-rate threshold plus ripple, s.
    #[serde(default)]
    pub tilt_above_threshold_s: f64,
    /// Largest |roll rate| or |pitch rate| at the head, deg/s.
    #[serde(default)]
    pub max_tilt_rate_dps: f64,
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
    } else if key.starts_with("max_false_cue_s_") || key == "max_tilt_above_threshold_s" {
        (0.0, 86_400.0)
    } else if key == "max_tracking_error_m" || key == "max_loop_closure_error_m" {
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

/// Every breach kind's name (`leg_stroke`, …), in the monitor's order.
pub fn breach_kinds() -> Vec<&'static str> {
    twin::BreachKind::ALL.iter().map(|k| k.name()).collect()
}

/// The `[check]` keys, for errors that name the accepted ones.
pub const KEYS: &str = "collisions, allow_breaches, solver_budget_misses, wall_clock_deadline_misses, infeasible_qps, unreachable_ticks, filter_interventions, max_tracking_error_m, max_loop_closure_error_m, max_tilt_above_threshold_s, max_peak_use, min_correlation_AXIS, max_rmse_AXIS, max_rmse_twin_vs_ideal_AXIS, max_false_cue_s_AXIS (AXIS: fx fy fz wx wy wz), faults, expect_fail, also_fails, thresholds";

impl Criterion {
    /// The failure ids this criterion can produce.
    pub fn ids(&self) -> Vec<String> {
        let axis = |prefix: &str, a: &usize| vec![format!("{prefix}{}", AXES[*a])];
        match self {
            Criterion::Collisions(_) => vec!["collisions".into()],
            Criterion::Breaches(allowed) => breach_kinds()
                .into_iter()
                .filter(|k| !allowed.iter().any(|a| a == k))
                .map(|k| format!("breaches.{k}"))
                .collect(),
            Criterion::SolverBudgetMisses(_) => vec!["solver_budget_misses".into()],
            Criterion::WallClockDeadlineMisses(_) => vec!["wall_clock_deadline_misses".into()],
            Criterion::InfeasibleQps(_) => vec!["infeasible_qps".into()],
            Criterion::MaxTrackingErrorM(_) => vec!["max_tracking_error_m".into()],
            Criterion::MinCorrelation(a, _) => axis("min_correlation_", a),
            Criterion::MaxRmse(a, _) => axis("max_rmse_", a),
            Criterion::MaxRmseTwinVsIdeal(a, _) => axis("max_rmse_twin_vs_ideal_", a),
            Criterion::MaxFalseCueS(a, _) => axis("max_false_cue_s_", a),
            Criterion::MaxPeakUse(_) => vec!["max_peak_use".into()],
            Criterion::UnreachableTicks(_) => vec!["unreachable_ticks".into()],
            Criterion::FilterInterventions(_) => vec!["filter_interventions".into()],
            Criterion::MaxLoopClosureErrorM(_) => vec!["max_loop_closure_error_m".into()],
            Criterion::MaxTiltAboveThresholdS(_) => vec!["max_tilt_above_threshold_s".into()],
        }
    }

    /// A bound on the cue fidelity of the whole drive (a correlation or an RMSE over all of
    /// it): a run cut short cannot be compared with it.
    fn whole_drive(&self) -> bool {
        matches!(
            self,
            Criterion::MinCorrelation(..)
                | Criterion::MaxRmse(..)
                | Criterion::MaxRmseTwinVsIdeal(..)
        )
    }

    /// Judged by figures only the twin measures.
    fn needs_twin(&self) -> bool {
        matches!(
            self,
            Criterion::Collisions(_)
                | Criterion::Breaches(_)
                | Criterion::MaxTrackingErrorM(_)
                | Criterion::MaxLoopClosureErrorM(_)
        )
    }
}

type Bad<'a> = dyn Fn(&str, String, &str) -> EvalError + 'a;

/// A list of strings, or an error naming the key.
fn strings(k: &str, v: &toml::Value, bad: &Bad) -> Result<Vec<String>, EvalError> {
    v.as_array()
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
        })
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
        let mut c = Criteria::default();
        for (k, v) in table {
            if let Some(item) = c.parse_key(k, v, &bad)? {
                c.criteria.push(item);
            }
        }
        c.validate_ids(&bad)?;
        Ok(c)
    }

    /// One key: a criterion, or a setting of the table (`None`).
    fn parse_key(
        &mut self,
        k: &str,
        v: &toml::Value,
        bad: &Bad,
    ) -> Result<Option<Criterion>, EvalError> {
        let count = |v: &toml::Value| {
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
        let number = |v: &toml::Value| {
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
        Ok(Some(match k {
            "collisions" => Criterion::Collisions(count(v)?),
            "solver_budget_misses" => Criterion::SolverBudgetMisses(count(v)?),
            "wall_clock_deadline_misses" => Criterion::WallClockDeadlineMisses(count(v)?),
            "deadline_misses" => {
                return Err(bad(
                    k,
                    "is ambiguous: a wall-clock count changes the verdict with machine load".into(),
                    "use solver_budget_misses (deterministic: solver iterations per tick against [cueing] tick_iteration_budget) or, to judge wall-clock time on a dedicated machine, wall_clock_deadline_misses",
                ))
            }
            "breaches" => {
                return Err(bad(
                    k,
                    "is not a criterion: no breach is allowed unless named".into(),
                    "list the breach kinds this case may show as allow_breaches = [\"tracking_error\"]",
                ))
            }
            "infeasible_qps" => Criterion::InfeasibleQps(count(v)?),
            "unreachable_ticks" => Criterion::UnreachableTicks(count(v)?),
            "filter_interventions" => Criterion::FilterInterventions(count(v)?),
            "max_tracking_error_m" => Criterion::MaxTrackingErrorM(number(v)?),
            "max_loop_closure_error_m" => Criterion::MaxLoopClosureErrorM(number(v)?),
            "max_tilt_above_threshold_s" => Criterion::MaxTiltAboveThresholdS(number(v)?),
            "max_peak_use" => Criterion::MaxPeakUse(number(v)?),
            "allow_breaches" => {
                let list = strings(k, v, bad)?;
                let kinds = breach_kinds();
                if let Some(u) = list.iter().find(|x| !kinds.contains(&x.as_str())) {
                    return Err(bad(
                        k,
                        format!("`{u}` is not a breach kind"),
                        &format!("use breach kinds: {}", kinds.join(", ")),
                    ));
                }
                Criterion::Breaches(list)
            }
            "faults" => {
                let list = strings(k, v, bad)?;
                for f in &list {
                    twin::parse_fault(f).map_err(|e| bad(k, e.to_string(), "fix the fault"))?;
                }
                self.faults = list;
                return Ok(None);
            }
            "also_fails" => {
                self.also_fails = strings(k, v, bad)?;
                return Ok(None);
            }
            "expect_fail" => {
                let id = v.as_str().ok_or_else(|| {
                    bad(
                        k,
                        format!("{v} is not a string"),
                        "a criterion id, e.g. \"breaches.actuator_fault\"",
                    )
                })?;
                self.expect_fail = Some(id.to_string());
                return Ok(None);
            }
            "thresholds" => {
                self.thresholds = v.clone().try_into().map_err(|e: toml::de::Error| {
                    bad(k, e.message().to_string(), "fields surge_mps2, sway_mps2, heave_mps2, roll_dps, pitch_dps, yaw_dps")
                })?;
                for (name, x) in self.thresholds.named() {
                    if !(x.is_finite() && x > 0.0 && x <= THRESHOLD_MAX) {
                        return Err(bad(
                            &format!("thresholds.{name}"),
                            format!("{x} is outside (0, {THRESHOLD_MAX}]"),
                            "a positive perception threshold (m/s² or deg/s), e.g. 0.17",
                        ));
                    }
                }
                return Ok(None);
            }
            _ => {
                if let Some(a) = axis_of(k, "min_correlation_") {
                    Criterion::MinCorrelation(a, number(v)?)
                } else if let Some(a) = axis_of(k, "max_rmse_twin_vs_ideal_") {
                    Criterion::MaxRmseTwinVsIdeal(a, number(v)?)
                } else if let Some(a) = axis_of(k, "max_rmse_") {
                    Criterion::MaxRmse(a, number(v)?)
                } else if let Some(a) = axis_of(k, "max_false_cue_s_") {
                    Criterion::MaxFalseCueS(a, number(v)?)
                } else {
                    return Err(bad(k, "is not a criterion".into(), &format!("use {KEYS}")));
                }
            }
        }))
    }

    /// Every failure id the criteria can produce.
    pub fn ids(&self) -> Vec<String> {
        self.criteria.iter().flat_map(Criterion::ids).collect()
    }

    /// A case judged by nothing, or expecting a failure no criterion of it can produce, is a
    /// mistake in the table, never a pass.
    fn validate_ids(&self, bad: &Bad) -> Result<(), EvalError> {
        if self.criteria.is_empty() {
            return Err(bad(
                "criteria",
                "leaves the case with no criterion at all".into(),
                "keep the built-in criteria (see `cuetwin check --help`) or name a bound",
            ));
        }
        let ids = self.ids();
        let named = self
            .expect_fail
            .iter()
            .map(|e| ("expect_fail", e))
            .chain(self.also_fails.iter().map(|e| ("also_fails", e)));
        for (key, id) in named {
            if !ids.contains(id) {
                return Err(bad(
                    key,
                    format!("`{id}` is not a criterion id of this case"),
                    &format!("use one of {}", ids.join(", ")),
                ));
            }
        }
        if !self.also_fails.is_empty() && self.expect_fail.is_none() {
            return Err(bad(
                "also_fails",
                "lists consequences of a failure the case does not expect".into(),
                "name the expected failure with expect_fail = \"…\", or drop also_fails",
            ));
        }
        Ok(())
    }

    /// Every criterion that `o` fails (an undefined figure fails: a gate must not pass what
    /// it could not check).
    pub fn failures(&self, o: &Outcome) -> Vec<Failure> {
        self.assess(o, false).failures
    }

    /// Every criterion sorted into failed and not assessed: twin figures on a run without
    /// the twin are not assessed, and on a run cut short (`shortened`: `--duration`) neither
    /// are whole-drive fidelity bounds nor figures the cut leaves undefined.
    pub fn assess(&self, o: &Outcome, shortened: bool) -> Assessment {
        let mut a = Assessment::default();
        for c in &self.criteria {
            if c.needs_twin() && !o.twin {
                for id in c.ids() {
                    a.not_assessed.push(NotAssessed {
                        criterion: id,
                        reason: "measured on the twin only (run with --plant twin or both)".into(),
                    });
                }
                continue;
            }
            if matches!(c, Criterion::FilterInterventions(_)) && o.filter_interventions.is_none() {
                a.not_assessed.push(NotAssessed {
                    criterion: c.ids().remove(0),
                    reason: "no safety filter judged the commands (an external MCA's, or [cueing] safety_filter = false)".into(),
                });
                continue;
            }
            if let Criterion::MaxRmseTwinVsIdeal(axis, _) = c {
                let beside = o
                    .fidelity
                    .axes
                    .get(*axis)
                    .is_some_and(|x| x.twin_vs_ideal.is_some());
                if !beside {
                    a.not_assessed.push(NotAssessed {
                        criterion: c.ids().remove(0),
                        reason: "needs the ideal plant beside the twin (--plant both)".into(),
                    });
                    continue;
                }
            }
            if c.whole_drive() && shortened {
                for id in c.ids() {
                    a.not_assessed.push(NotAssessed {
                        criterion: id,
                        reason: "a bound on the whole drive's fidelity: not comparable over a shortened run".into(),
                    });
                }
                continue;
            }
            for f in judge(c, o) {
                if shortened && f.measured.is_nan() {
                    a.not_assessed.push(NotAssessed {
                        criterion: f.criterion,
                        reason: format!("undefined over the shortened run ({})", f.message),
                    });
                } else {
                    a.failures.push(f);
                }
            }
        }
        a
    }
}

fn failure(criterion: impl Into<String>, measured: f64, bound: f64, message: String) -> Failure {
    Failure {
        criterion: criterion.into(),
        measured,
        bound,
        message,
    }
}

/// An upper bound on a count.
fn at_most(id: &str, what: &str, n: usize, max: usize) -> Vec<Failure> {
    if n <= max {
        return Vec::new();
    }
    vec![failure(
        id,
        n as f64,
        max as f64,
        format!("{id}: {n} {what}> {max}"),
    )]
}

/// The failures of one criterion on `o` (none when it holds).
fn judge(c: &Criterion, o: &Outcome) -> Vec<Failure> {
    let twin_axis = |a: usize| {
        o.fidelity
            .axes
            .get(a)
            .and_then(|x| x.twin_vs_vehicle.or(x.ideal_vs_vehicle))
    };
    // a bound whose figure this run did not measure (or measured as NaN) fails
    let upper = |name: String, r: Option<f64>, max: f64, unit: &str| {
        if r.is_some_and(|r| r <= max) {
            return Vec::new();
        }
        let message = over(&name, r, max, unit);
        vec![failure(name, r.unwrap_or(f64::NAN), max, message)]
    };
    match c {
        Criterion::Collisions(max) => at_most("collisions", "", o.collisions, *max),
        Criterion::Breaches(allowed) => o
            .breaches
            .iter()
            .filter(|(kind, n)| **n > 0 && !allowed.contains(kind))
            .map(|(kind, n)| {
                failure(
                    format!("breaches.{kind}"),
                    *n as f64,
                    0.0,
                    format!("breaches: {n} × {kind} (allowed: {allowed:?})"),
                )
            })
            .collect(),
        Criterion::SolverBudgetMisses(max) => at_most(
            "solver_budget_misses",
            "ticks over the iteration budget ",
            o.solver_budget_misses,
            *max,
        ),
        Criterion::WallClockDeadlineMisses(max) => at_most(
            "wall_clock_deadline_misses",
            "",
            o.wall_clock_deadline_misses,
            *max,
        ),
        Criterion::InfeasibleQps(max) => at_most("infeasible_qps", "", o.infeasible_qps, *max),
        Criterion::UnreachableTicks(max) => at_most(
            "unreachable_ticks",
            "ticks commanded a pose the mechanism cannot reach ",
            o.unreachable_ticks,
            *max,
        ),
        Criterion::FilterInterventions(max) => at_most(
            "filter_interventions",
            "ticks the safety filter changed the MCA's command ",
            o.filter_interventions.unwrap_or(usize::MAX),
            *max,
        ),
        Criterion::MaxTrackingErrorM(max) => upper(
            "max_tracking_error_m".into(),
            Some(o.max_tracking_error_m),
            *max,
            " m",
        ),
        Criterion::MaxLoopClosureErrorM(max) => upper(
            "max_loop_closure_error_m".into(),
            Some(o.max_loop_closure_error_m),
            *max,
            " m",
        ),
        Criterion::MaxTiltAboveThresholdS(max) => {
            let mut f = upper(
                "max_tilt_above_threshold_s".into(),
                Some(o.tilt_above_threshold_s),
                *max,
                " s",
            );
            for x in &mut f {
                x.message += &format!(
                    " above {TILT_RATE_THRESHOLD_DPS} + {TILT_RATE_RIPPLE_DPS} deg/s (peak {:.2} deg/s)",
                    o.max_tilt_rate_dps
                );
            }
            f
        }
        Criterion::MaxPeakUse(max) => peak_use(o, *max),
        Criterion::MinCorrelation(a, min) => {
            let r = twin_axis(*a).and_then(|m| m.correlation);
            if r.is_some_and(|r| r >= *min) {
                return Vec::new();
            }
            let shown = r.map_or("undefined (a constant signal)".into(), |r| {
                format!("{r:.3}")
            });
            vec![failure(
                format!("min_correlation_{}", AXES[*a]),
                r.unwrap_or(f64::NAN),
                *min,
                format!("min_correlation_{}: {shown} < {min}", AXES[*a]),
            )]
        }
        Criterion::MaxRmse(a, max) => upper(
            format!("max_rmse_{}", AXES[*a]),
            twin_axis(*a).map(|m| m.rmse),
            *max,
            "",
        ),
        Criterion::MaxRmseTwinVsIdeal(a, max) => upper(
            format!("max_rmse_twin_vs_ideal_{}", AXES[*a]),
            o.fidelity
                .axes
                .get(*a)
                .and_then(|x| x.twin_vs_ideal)
                .map(|m| m.rmse),
            *max,
            "",
        ),
        Criterion::MaxFalseCueS(a, max) => upper(
            format!("max_false_cue_s_{}", AXES[*a]),
            twin_axis(*a).map(|m| m.false_cue_duration_s),
            *max,
            " s",
        ),
    }
}

/// The worst peak use of any DOF or leg stroke (the twin's, else the ideal plant's).
fn peak_use(o: &Outcome, max: f64) -> Vec<Failure> {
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
        Some(u) if u.peak_fraction <= max => Vec::new(),
        Some(u) => vec![failure(
            "max_peak_use",
            u.peak_fraction,
            max,
            format!(
                "max_peak_use: {} at {:.3} of its limit > {max}",
                u.name, u.peak_fraction
            ),
        )],
        None => vec![failure(
            "max_peak_use",
            f64::NAN,
            max,
            "max_peak_use: not measured on this run".into(),
        )],
    }
}

/// What of a run's scope limits what can be judged of it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scope {
    /// The run was cut short (`--duration`): figures it leaves undefined are not assessed.
    pub shortened: bool,
    /// Faults of the case that were not injected (they start after the shortened run's end,
    /// or the run was asked to be clean): the failures they were to cause are not assessed.
    pub dropped_faults: Vec<String>,
    /// Why they were not injected, in words.
    pub dropped_because: String,
}

/// The verdict on one run, the same wherever it ran (`run`, `check`, `replay`, `serve`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// Every assessed criterion held; or the expected one failed and no other did but the
    /// declared consequences.
    pub passed: bool,
    pub criteria: Vec<Criterion>,
    pub failures: Vec<Failure>,
    #[serde(default)]
    pub not_assessed: Vec<NotAssessed>,
    pub expect_fail: Option<String>,
    #[serde(default)]
    pub also_fails: Vec<String>,
    pub faults: Vec<String>,
    #[serde(default)]
    pub dropped_faults: Vec<String>,
}

impl Criteria {
    /// The verdict on `o` within `scope`.
    pub fn verdict(&self, o: &Outcome, scope: &Scope) -> Verdict {
        let mut a = self.assess(o, scope.shortened);
        // the declared consequences stay judged: without the fault they must hold
        let dropped = !scope.dropped_faults.is_empty();
        if let Some(id) = self.expect_fail.as_ref().filter(|_| dropped) {
            a.failures.retain(|f| &f.criterion != id);
            a.not_assessed.push(NotAssessed {
                criterion: id.clone(),
                reason: format!(
                    "its fault {} was not injected ({})",
                    scope.dropped_faults.join(", "),
                    scope.dropped_because
                ),
            });
        }
        let passed = self.passes(&a);
        Verdict {
            passed,
            criteria: self.criteria.clone(),
            failures: a.failures,
            not_assessed: a.not_assessed,
            expect_fail: self.expect_fail.clone(),
            also_fails: self.also_fails.clone(),
            faults: self.faults.clone(),
            dropped_faults: scope.dropped_faults.clone(),
        }
    }

    /// `expect_fail` is exact: the named criterion fails (or could not be assessed) and no
    /// other does, but those declared in `also_fails`.
    fn passes(&self, a: &Assessment) -> bool {
        let Some(want) = &self.expect_fail else {
            return a.failures.is_empty();
        };
        if a.not_assessed.iter().any(|n| &n.criterion == want) {
            // its fault was not injected: a clean run, judged as one
            return a.failures.is_empty();
        }
        a.failures.iter().any(|f| &f.criterion == want)
            && a.failures
                .iter()
                .all(|f| &f.criterion == want || self.also_fails.contains(&f.criterion))
    }
}

impl Verdict {
    /// Why, in a few words: the first unexpected failure, or what held.
    pub fn why(&self) -> String {
        let unexpected = self.failures.iter().find(|f| {
            self.expect_fail.as_ref() != Some(&f.criterion)
                && !self.also_fails.contains(&f.criterion)
        });
        let skipped = match self.not_assessed.len() {
            0 => String::new(),
            n => format!(" ({n} not assessed)"),
        };
        match (&self.expect_fail, unexpected) {
            (_, Some(f)) if self.expect_fail.is_some() => {
                format!(
                    "failed `{}` too, not declared in also_fails: {}{skipped}",
                    f.criterion, f.message
                )
            }
            (_, Some(f)) => format!("{}{skipped}", f.message),
            (Some(want), None) if self.passed => format!("failed as expected ({want}){skipped}"),
            (Some(want), None) => {
                format!("expected to fail `{want}`, passed every criterion{skipped}")
            }
            (None, None) => format!("all criteria met{skipped}"),
        }
    }
}
