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
pub mod fidelity;
pub mod suite;
pub mod workspace;

use std::path::PathBuf;
use std::time::Instant;

use cueing::{CueingConfig, RunResult};
use mechanism::Mechanism;
use twin::TwinRun;

pub use check::{Criteria, Criterion, Failure, Outcome};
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
}

/// Fidelity and workspace use of a run: `result` on the ideal plant (`twin` = `None`) or on the
/// twin, with the ideal plant beside it when the twin run recorded it.
pub fn evaluate(
    result: &RunResult,
    twin: Option<&TwinRun>,
    cfg: &CueingConfig,
    mech: &Mechanism,
    thresholds: Thresholds,
) -> Result<(Fidelity, Workspace), EvalError> {
    let ts = cfg.horizon[0].step_s;
    let vehicle: Vec<[f64; 6]> = result.ticks.iter().map(|t| t.vehicle_perceived).collect();
    let sim: Vec<[f64; 6]> = result.ticks.iter().map(|t| t.sim_perceived).collect();
    let states: Vec<_> = result.ticks.iter().map(|t| t.platform).collect();
    let (ideal, twin_sig, ideal_use, twin_use) = match twin {
        None => (
            Some(sim),
            None,
            Some(workspace::usage(&states, None, cfg, mech)),
            None,
        ),
        Some(run) => {
            let actuators: Vec<[f64; 6]> = run
                .leg_log
                .iter()
                .map(|r| std::array::from_fn(|i| r[i] - mech.legs[i].fixed_length_m))
                .collect();
            let twin_use = workspace::usage(&states, Some(&actuators), cfg, mech);
            match &run.ideal_ticks {
                Some(ticks) => {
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
                    let ideal_states: Vec<_> = ticks.iter().map(|t| t.state).collect();
                    (
                        Some(perceived),
                        Some(sim),
                        Some(workspace::usage(&ideal_states, None, cfg, mech)),
                        Some(twin_use),
                    )
                }
                None => (None, Some(sim), None, Some(twin_use)),
            }
        }
    };
    let fidelity = Fidelity::of(
        &Signals {
            ts_s: ts,
            vehicle,
            ideal,
            twin: twin_sig,
        },
        thresholds,
    );
    Ok((
        fidelity,
        Workspace {
            ideal: ideal_use,
            twin: twin_use,
        },
    ))
}

/// Runs one case on both plants (the twin in the loop, the ideal plant beside it) and judges
/// it; `duration_s` shortens the scenario. Failures to run become an errored result.
pub fn run_case(case: &Case, mech: &Mechanism, duration_s: Option<f64>) -> CaseResult {
    let start = Instant::now();
    match run_case_inner(case, mech, duration_s) {
        Ok((failures, outcome)) => {
            CaseResult::judge(case, failures, outcome, start.elapsed().as_secs_f64())
        }
        Err(e) => CaseResult::errored(case, e.to_string(), start.elapsed().as_secs_f64()),
    }
}

fn run_case_inner(
    case: &Case,
    mech: &Mechanism,
    duration_s: Option<f64>,
) -> Result<(Vec<Failure>, Outcome), EvalError> {
    let scen = scenario::Scenario::load(&case.file)?;
    let cfg = CueingConfig::from_table(&case.cueing)?;
    let trace = match duration_s {
        Some(d) => scen.vehicle.window(d),
        None => scen.vehicle.clone(),
    };
    let faults: Vec<_> = case
        .criteria
        .faults
        .iter()
        .map(|f| twin::parse_fault(f))
        .collect::<Result<_, _>>()
        .map_err(|e| EvalError::Check {
            origin: case.file.display().to_string(),
            field: "faults".into(),
            problem: e.to_string(),
            fix: "see `cuetwin run --help`".into(),
        })?;
    let (result, run) = twin::run_closed_loop(&trace, &cfg, mech, &faults, true, &mut |_, _| {})?;
    let (fidelity, workspace) =
        evaluate(&result, Some(&run), &cfg, mech, case.criteria.thresholds)?;
    let summary = result.summary();
    let outcome = Outcome {
        collisions: run.collisions,
        breaches: run.breaches.clone(),
        deadline_misses: summary.deadline_misses,
        infeasible_qps: summary.qp.infeasible,
        max_tracking_error_m: run.max_tracking_error_m,
        max_loop_closure_error_m: run.max_loop_closure_error_m,
        realtime_factor: run.realtime_factor,
        fidelity,
        workspace,
    };
    Ok((case.criteria.failures(&outcome), outcome))
}
