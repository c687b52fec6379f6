//! Verdicts on runs: cue fidelity of the ideal plant and the twin against the vehicle and of the
//! twin against the ideal plant, workspace use, the `[check]` safety criteria, and suites of
//! scenarios (variants, shards, merged results, JUnit XML).
//!
//! Signals are perceived cues, through the same vestibular model as the MPC's reference:
//! `[f_x, f_y, f_z − g]` in m/s² and `[ω_x, ω_y, ω_z]` in rad/s, head frame, x forward, y left,
//! z up. Every metric compares two signals sampled on the same 10 ms ticks.
//!
//! # `summary.json` schema (what [`evaluate`] produces)
//!
//! `fidelity`: `delay_resolution_s` (the tick), `delay_search_s` (lags searched ±), `thresholds`
//! (perception thresholds: m/s², deg/s), `axes[]` with `axis` (`fx` … `wz`) and, each present when
//! both signals exist, `ideal_vs_vehicle`, `twin_vs_vehicle`, `twin_vs_ideal`: `rmse`,
//! `peak_abs_error`, `correlation`, `delay_s` (lag of maximum cross-correlation; positive: the
//! first signal lags; `delay_at_search_bound` when the maximum sits on the ±`delay_search_s`
//! edge, i.e. no clear delay), `false_cues` (samples of opposite sign while either exceeds the
//! threshold) and `false_cue_duration_s`; `ideal_false_rotation` / `twin_false_rotation`: roll
//! and pitch samples (and seconds) perceived above threshold while the vehicle's are below it.
//! `workspace`: `ideal` / `twin`, each the 8 DOFs (`rail_x` … `yaw`, against Table I) then the six
//! leg strokes (`legN_stroke`, against the room from neutral to the end stop on that side), with
//! `peak_fraction` and `rms_fraction`.

pub mod check;
pub mod commands;
pub mod fidelity;
pub mod fidelity_study;
pub mod reach;
pub mod recording;
pub mod suite;
pub mod tilt;
pub mod tune;
pub mod workspace;

use std::path::{Path, PathBuf};
use std::time::Instant;

use cueing::{CueingConfig, RunResult};
use mechanism::Mechanism;
use twin::TwinRun;

pub use check::{Criteria, Criterion, Failure, NotAssessed, Outcome, Scope, Verdict};
pub use fidelity::{Fidelity, PairMetrics, Signals, Thresholds};
pub use suite::{discover, Case, CaseResult, Shard, SuiteResult};
pub use workspace::{Use, Workspace};

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("{origin}: [check] `{field}` {problem}; fix: {fix}")]
    Check {
        origin: String,
        field: String,
        problem: String,
        fix: String,
    },
    #[error("{}: {problem}", path.display())]
    Io { path: PathBuf, problem: String },
    #[error("merging {}: {problem}; fix: {fix}", path.display())]
    Merge {
        path: PathBuf,
        problem: String,
        fix: String,
    },
    #[error(transparent)]
    Scenario(#[from] scenario::ScenarioError),
    #[error(transparent)]
    Cueing(#[from] cueing::CueingError),
    #[error(transparent)]
    Twin(#[from] twin::TwinRunError),
    #[error("{0}")]
    Vestibular(String),
    #[error(transparent)]
    Record(#[from] record::RecordError),
    #[error(transparent)]
    Output(#[from] output::OutputError),
}

/// The files a run (or a check case) writes into its folder: cleared before it starts, so a
/// failing run never leaves an earlier run's outputs there as if they were its own.
pub const RUN_OUTPUTS: [&str; 7] = [
    "timeseries.csv",
    "events.json",
    "summary.json",
    "run.mcap",
    "review.mp4",
    "report.html",
    "adapter.txt",
];

/// The perceived cues of a run and the ideal plant's states: `result` on the ideal plant
/// (`twin` = `None`: the result's own cue is the ideal plant's) or on the twin, with the ideal
/// plant beside it when the twin run recorded it.
pub fn signals(
    result: &RunResult,
    twin: Option<&TwinRun>,
    cfg: &CueingConfig,
) -> Result<(Signals, Option<Vec<cueing::PlatformState>>), EvalError> {
    let ts = cfg.horizon[0].step_s;
    let vehicle: Vec<[f64; 6]> = result.ticks.iter().map(|t| t.vehicle_perceived).collect();
    let sim: Vec<[f64; 6]> = result.ticks.iter().map(|t| t.sim_perceived).collect();
    let states = || result.ticks.iter().map(|t| t.platform).collect::<Vec<_>>();
    Ok(match twin.map(|r| &r.ideal_ticks) {
        None => (
            Signals {
                ts_s: ts,
                vehicle,
                ideal: Some(sim),
                twin: None,
            },
            Some(states()),
        ),
        Some(None) => (
            Signals {
                ts_s: ts,
                vehicle,
                ideal: None,
                twin: Some(sim),
            },
            None,
        ),
        Some(Some(ticks)) => {
            let mut per = vestibular::Perception::new(&cfg.vestibular.model(), ts)
                .map_err(|e| EvalError::Vestibular(e.to_string()))?;
            let perceived = ticks
                .iter()
                .map(|t| {
                    let c = t.cue;
                    let (f, w) = per.step([c[0], c[1], c[2]], [c[3], c[4], c[5]]);
                    [f[0], f[1], f[2], w[0], w[1], w[2]]
                })
                .collect();
            (
                Signals {
                    ts_s: ts,
                    vehicle,
                    ideal: Some(perceived),
                    twin: Some(sim),
                },
                Some(ticks.iter().map(|t| t.state).collect()),
            )
        }
    })
}

/// A run's verdict inputs, and the signals they came from (for its recording).
#[derive(Debug, Clone)]
pub struct Evaluation {
    pub fidelity: Fidelity,
    pub workspace: Workspace,
    pub signals: Signals,
    pub ideal_states: Option<Vec<cueing::PlatformState>>,
}

/// Fidelity and workspace use of a run (see [`signals`] for what is compared).
pub fn evaluate(
    result: &RunResult,
    twin: Option<&TwinRun>,
    cfg: &CueingConfig,
    mech: &Mechanism,
    thresholds: Thresholds,
) -> Result<Evaluation, EvalError> {
    let (signals, ideal_states) = signals(result, twin, cfg)?;
    let twin_use = twin.map(|run| {
        let actuators: Vec<[f64; 6]> = run
            .leg_log
            .iter()
            .map(|r| std::array::from_fn(|i| r[i] - mech.legs[i].fixed_length_m))
            .collect();
        let states: Vec<_> = result.ticks.iter().map(|t| t.platform).collect();
        workspace::usage(&states, Some(&actuators), cfg, mech)
    });
    Ok(Evaluation {
        fidelity: Fidelity::of(&signals, thresholds),
        workspace: Workspace {
            ideal: ideal_states
                .as_ref()
                .map(|s| workspace::usage(s, None, cfg, mech)),
            twin: twin_use,
        },
        signals,
        ideal_states,
    })
}

/// What the criteria judge of a run: its twin figures (zero, and `twin` false, on the ideal
/// plant), QP counts and deadline misses, the reach of its commanded poses, the tilt rates at
/// the head, fidelity and workspace use.
pub fn outcome(
    result: &RunResult,
    twin: Option<&TwinRun>,
    reach: &reach::ReachReport,
    fidelity: Fidelity,
    workspace: Workspace,
) -> Outcome {
    let summary = result.summary();
    let tilt = tilt::of(result);
    Outcome {
        twin: twin.is_some(),
        collisions: twin.map_or(0, |r| r.collisions),
        breaches: twin.map(|r| r.breaches.clone()).unwrap_or_default(),
        solver_budget_misses: summary.solver_budget_misses,
        wall_clock_deadline_misses: summary.wall_clock_deadline_misses,
        infeasible_qps: summary.qp.infeasible,
        unreachable_ticks: reach.unreachable_ticks,
        filter_interventions: summary.safety_filter.map(|f| f.interventions),
        max_tracking_error_m: twin.map_or(0.0, |r| r.max_tracking_error_m),
        max_loop_closure_error_m: twin.map_or(0.0, |r| r.max_loop_closure_error_m),
        tilt_above_threshold_s: tilt.above_threshold_s,
        max_tilt_rate_dps: tilt.max_dps,
        realtime_factor: twin.map_or(f64::NAN, |r| r.realtime_factor),
        fidelity,
        workspace,
    }
}

/// Runs one case on both plants (the twin in the loop, the ideal plant beside it) and judges
/// it; `duration_s` shortens the scenario; with `out`, the case's folder `out/<case folder>/`
/// is cleared first and its files (run.mcap, summary.json, events.json) come back written and
/// sealed but not yet renamed: the caller commits every case's files once the whole suite ran,
/// so an interrupted suite leaves none. Failures to run become an errored result (and no files).
pub fn run_case(
    case: &Case,
    mech: &Mechanism,
    duration_s: Option<f64>,
    out: Option<&Path>,
) -> (CaseResult, Option<output::OutputSet>) {
    let start = Instant::now();
    let cleared = match out {
        Some(dir) => output::clear_outputs(&dir.join(&case.folder), &RUN_OUTPUTS),
        None => Ok(()),
    };
    let ran = cleared
        .map_err(EvalError::from)
        .and_then(|()| run_case_inner(case, mech, duration_s, out));
    match ran {
        Ok((verdict, outcome, files)) => (
            CaseResult::judge(case, verdict, outcome, start.elapsed().as_secs_f64()),
            files,
        ),
        Err(e) => (
            CaseResult::errored(case, e.to_string(), start.elapsed().as_secs_f64()),
            None,
        ),
    }
}

type CaseRun = (Verdict, Outcome, Option<output::OutputSet>);

/// The faults of a case's `[check]` within `trace`, and the scope they leave: on a run cut
/// short (`shortened`) a fault that would start after its end is dropped (and what it was to
/// cause is not assessed); on a whole run it is an error in the scenario.
pub fn case_faults(
    criteria: &Criteria,
    origin: &Path,
    trace: &scenario::VehicleTrace,
    shortened: bool,
) -> Result<(Vec<(twin::Fault, f64)>, Scope), EvalError> {
    let bad = |problem: String, fix: &str| EvalError::Check {
        origin: origin.display().to_string(),
        field: "faults".into(),
        problem,
        fix: fix.into(),
    };
    let mut scope = Scope {
        shortened,
        dropped_faults: Vec::new(),
        dropped_because: "it starts after the shortened run ends".into(),
    };
    let mut faults = Vec::new();
    for text in &criteria.faults {
        let f =
            twin::parse_fault(text).map_err(|e| bad(e.to_string(), "see `cuetwin run --help`"))?;
        match twin::fault_after_end(&[f], trace) {
            None => faults.push(f),
            Some(_) if shortened => scope.dropped_faults.push(text.clone()),
            Some((f, t, end_s)) => {
                return Err(bad(
                    format!("{f:?} at {t} s starts after the run ends ({end_s:.2} s)"),
                    "schedule the fault inside the run, or run longer (--duration)",
                ))
            }
        }
    }
    Ok((faults, scope))
}

fn run_case_inner(
    case: &Case,
    mech: &Mechanism,
    duration_s: Option<f64>,
    out: Option<&Path>,
) -> Result<CaseRun, EvalError> {
    let scen = scenario::Scenario::load(&case.file)?;
    let cfg = CueingConfig::from_table(&case.cueing)?;
    let mut trace = scen.trace_for(duration_s)?;
    // an external MCA's commands set the run's length: as long as the file (cut to
    // --duration), judged against as much of the scenario's vehicle motion
    let external = match &scen.commands {
        Some(file) => {
            let mut cmds = commands::load(file, trace.ts_s)?;
            if duration_s.is_some() {
                cmds.accel.truncate(trace.len());
            }
            trace = commands::vehicle_for(&cmds, file, &scen)?;
            Some(cmds)
        }
        None => None,
    };
    let (faults, mut scope) =
        case_faults(&case.criteria, &case.file, &trace, duration_s.is_some())?;
    // an external MCA's commands shorter than the vehicle motion cue only its first part
    scope.shortened |= trace.len() < scen.vehicle.len();
    let (result, run) = match &external {
        // an external MCA's output on both plants, judged like cuetwin's own
        Some(cmds) => commands::execute(&trace, &cfg, mech, &faults, cmds, true, false)?,
        None => twin::run_closed_loop(&trace, &cfg, mech, &faults, true, &mut |_, _| {})?,
    };
    let ev = evaluate(&result, Some(&run), &cfg, mech, case.criteria.thresholds)?;
    let mut files = output::OutputSet::new();
    if let Some(dir) = out {
        recording::record_run(
            &files.stage(&dir.join(&case.folder).join("run.mcap"))?,
            &recording::RunRecording {
                scenario: &case.id,
                scenario_file: &case.file,
                plant: "twin",
                cfg: &cfg,
                result: &result,
                twin: Some(&run),
                signals: &ev.signals,
                ideal_states: ev.ideal_states.as_deref(),
                mech,
                documents: &[],
            },
        )?;
    }
    let reach = reach::check_reach(mech, &result);
    let outcome = outcome(&result, Some(&run), &reach, ev.fidelity, ev.workspace);
    let verdict = case.criteria.verdict(&outcome, &scope);
    if let Some(dir) = out {
        // what `cuetwin render` and `cuetwin report` read beside run.mcap
        let dir = dir.join(&case.folder);
        let mut write = |name: &str, v: &serde_json::Value| {
            let text = serde_json::to_string_pretty(v).expect("JSON values serialise");
            files.add(&dir.join(name), text.as_bytes())
        };
        write(
            "summary.json",
            &serde_json::json!({
                "scenario": case.id,
                "scenario_file": case.file,
                "plant": "twin",
                "mca": if scen.commands.is_some() { "external" } else { "cuetwin" },
                "commands": scen.commands,
                "summary": result.summary(),
                "fidelity": outcome.fidelity,
                "workspace": outcome.workspace,
                "check": verdict,
                "figures": figures(&outcome),
                "collisions": outcome.collisions,
                "breaches": outcome.breaches,
                "max_tracking_error_m": outcome.max_tracking_error_m,
            }),
        )?;
        write(
            "events.json",
            &serde_json::to_value(&run.events).expect("events serialise"),
        )?;
    }
    if out.is_none() {
        return Ok((verdict, outcome, None));
    }
    files.seal()?;
    Ok((verdict, outcome, Some(files)))
}

/// The judged figures a summary does not carry elsewhere (for the report's criteria table).
pub fn figures(o: &Outcome) -> serde_json::Value {
    serde_json::json!({
        "unreachable_ticks": o.unreachable_ticks,
        "filter_interventions": o.filter_interventions,
        "max_loop_closure_error_m": o.max_loop_closure_error_m,
        "tilt_above_threshold_s": o.tilt_above_threshold_s,
        "max_tilt_rate_dps": o.max_tilt_rate_dps,
        "tilt_rate_limit_dps": check::TILT_RATE_THRESHOLD_DPS + check::TILT_RATE_RIPPLE_DPS,
    })
}
