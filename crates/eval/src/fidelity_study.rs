//! `study fidelity`: per drive, the perceived specific-force fidelity of the MCAs side by side —
//! the offline optimum, the scripted MCA, the default, `normal`, the default with the previous
//! default preview (`stop`), with the road ahead (`route`) and with the oracle preview, and the
//! classical washout — on one plant, with the rest-start bound
//! (`cueing::bound`) no MCA at rest before the first cue can beat. Each row says what its MCA
//! knew of the drive and how often the safety filter changed its commands. Every cuetwin MCA
//! runs as its drive configures it (behind the filter); the classical washout, the reference of
//! the ratios, runs unfiltered.

use cueing::config::Knowledge;
use cueing::optimum::{assemble, problems, solve_channel, ChannelProblem};
use cueing::plant::IdealPlant;
use cueing::{CueAxis, CueingConfig, Mca, Preview, RunResult, Strategy};
use mechanism::Mechanism;
use rayon::prelude::*;
use scenario::VehicleTrace;
use serde::Serialize;

use crate::EvalError;

/// The MCAs compared, by their names in the rows.
pub const MCAS: [&str; 8] = [
    "optimum",
    "scripted",
    "default",
    "normal",
    "default_stop",
    "default_route",
    "default_oracle",
    "classical",
];

/// The ablation of the MPC family with the oracle preview (`study fidelity --ablation`), so
/// that only the plan is measured: moves (3, 10, 20), horizon (7.1 s, 15 s), the braking law on
/// every step or a terminal set only (`invariant`), per channel or coupled (`legs`), and the
/// terminal set in the coupled QP, each against the optimum's cost (14).
pub const ABLATION: [&str; 9] = [
    "optimum",
    "oracle_m3_h7",
    "oracle_m10_h7",
    "oracle_m20_h7",
    "oracle_m3_h15",
    "oracle_m10_h15",
    "oracle_terminal_m3_h7",
    "oracle_legs_m3_h7",
    "oracle_terminal_legs_m3_h7",
];

/// One drive of the study: its name, its vehicle motion and its own `[cueing]` configuration.
#[derive(Debug, Clone)]
pub struct StudyDrive {
    pub name: String,
    pub trace: VehicleTrace,
    pub cfg: CueingConfig,
}

/// One scenario, axis and MCA.
#[derive(Debug, Serialize, Clone)]
pub struct FidelityRow {
    pub scenario: String,
    pub axis: &'static str,
    pub mca: &'static str,
    /// What the MCA knew of the drive (`None`: the rest-start bound, no MCA).
    pub knowledge: Option<Knowledge>,
    pub plant: &'static str,
    pub rmse: f64,
    pub correlation: Option<f64>,
    pub unreachable_ticks: usize,
    /// Ticks whose command the safety filter changed (`None`: no filter ran, as for the
    /// optimum's replayed commands).
    pub filter_interventions: Option<usize>,
    pub breaches: usize,
    pub collisions: usize,
    pub infeasible_qps: usize,
    /// RMSE over the optimum's and over the classical washout's on the same scenario and axis.
    pub ratio_to_optimum: f64,
    pub ratio_to_classical: f64,
    /// Cost (14) of the run's commands over the whole drive (the optimum's own measure; the
    /// four channels together), and over the optimum's cost.
    pub cost: f64,
    pub cost_ratio_to_optimum: f64,
}

fn config(base: &CueingConfig, mca: &str) -> CueingConfig {
    let mut c = base.clone();
    if let Some(variant) = mca.strip_prefix("oracle_") {
        // the ablation's base is the per-channel MPC with the paper's braking law, whatever
        // the default: each row changes one thing of it
        c.preview = Preview::Oracle;
        c.constraints = cueing::Constraints::Boxes;
        c.braking = cueing::config::BrakingLaw::paper();
        let seg = |step_s, count| cueing::config::HorizonSegment { step_s, count };
        let long = vec![seg(0.01, 10), seg(0.1, 149)];
        match variant {
            "m10_h7" => c.moves = vec![0, 2, 5, 10, 15, 20, 30, 40, 55, 70],
            "m20_h7" => {
                c.moves = vec![
                    0, 1, 2, 3, 4, 5, 6, 8, 10, 12, 15, 18, 21, 25, 30, 36, 43, 51, 60, 70,
                ]
            }
            "m3_h15" => c.horizon = long,
            "m10_h15" => {
                c.horizon = long;
                c.moves = vec![0, 2, 5, 10, 20, 35, 55, 80, 110, 140];
            }
            "terminal_m3_h7" => c.strategy = Strategy::Invariant,
            "legs_m3_h7" => c.constraints = cueing::Constraints::Legs,
            "terminal_legs_m3_h7" => {
                c.strategy = Strategy::Invariant;
                c.constraints = cueing::Constraints::Legs;
            }
            _ => {}
        }
        return c;
    }
    match mca {
        "scripted" => c.mca = Mca::Scripted,
        "normal" => c.strategy = Strategy::Normal,
        "default_route" => {
            c.preview = Preview::Route {
                tau_s: cueing::config::DEFAULT_PREVIEW_TAU_S,
            }
        }
        // the default before the manoeuvre preview: the braking car's stop, the rest decaying
        "default_stop" => {
            c.preview = Preview::Stop {
                tau_s: cueing::config::DEFAULT_PREVIEW_TAU_S,
            }
        }
        "default_oracle" => c.preview = Preview::Oracle,
        // the reference of every "× classical" figure, as the literature runs it: unfiltered
        // (behind the filter it is another MCA: on slalom 2 564 interventions)
        "classical" => {
            c.mca = Mca::Classical;
            c.safety_filter = false;
        }
        _ => {}
    }
    c
}

/// A run of one MCA on one drive, and the twin's breach and collision counts (0 on the ideal
/// plant).
fn run_one(
    drive: &StudyDrive,
    mca: &str,
    mech: &Mechanism,
    on_twin: bool,
) -> Result<(RunResult, usize, usize), EvalError> {
    let cfg = config(&drive.cfg, mca);
    let trace = &drive.trace;
    if mca == "optimum" {
        let solved = problems(trace, &cfg)?
            .into_iter()
            .map(|p| solve_channel(&p, 1e-8).map(|(u, rep)| (p, u, rep)))
            .collect::<Result<Vec<_>, _>>()?;
        let commands = assemble(solved, trace.len()).commands;
        if on_twin {
            let (r, t) = twin::replay_commands(trace, &cfg, mech, &[], &commands, None, false)?;
            return Ok((r, t.breaches.values().sum(), t.collisions));
        }
        let mut plant = IdealPlant::new(cfg.plant_lag_s, trace.ts_s)?;
        return Ok((cueing::replay(trace, &cfg, &commands, &mut plant)?, 0, 0));
    }
    if on_twin {
        let (r, t) = twin::run_closed_loop(trace, &cfg, mech, &[], false, &mut |_, _| {})?;
        return Ok((r, t.breaches.values().sum(), t.collisions));
    }
    let mut plant = IdealPlant::new(cfg.plant_lag_s, trace.ts_s)?;
    let r = cueing::run_on(trace, &cfg, &mut plant, mech, 0, &mut |_, _| {})?.0;
    Ok((r, 0, 0))
}

/// Cost (14) of a run's 8-DOF commands under the whole-drive problems of its drive.
fn cost_of(problems: &[ChannelProblem], result: &RunResult) -> f64 {
    problems
        .iter()
        .map(|p| {
            let u: Vec<Vec<f64>> = result
                .ticks
                .iter()
                .map(|t| {
                    p.channel
                        .dofs
                        .iter()
                        .map(|d| t.command[d.index()])
                        .collect()
                })
                .collect();
            p.cost(&u)
        })
        .sum()
}

/// Per drive, f̂x and f̂y rows of the rest-start bound (ideal plant, Table I boxes): the
/// lowest RMSE of any MCA that rests in neutral until the drive's first cue.
fn rest_bounds(drives: &[StudyDrive]) -> Result<Vec<FidelityRow>, EvalError> {
    let jobs: Vec<(usize, CueAxis)> = (0..drives.len())
        .flat_map(|i| [CueAxis::Fx, CueAxis::Fy].map(|a| (i, a)))
        .collect();
    jobs.par_iter()
        .map(|&(i, axis)| {
            let d = &drives[i];
            let problems = problems(&d.trace, &d.cfg)?;
            let b = cueing::bound::rest_start_bound(&problems, axis, d.trace.ts_s, 1e-8)?;
            Ok(FidelityRow {
                scenario: d.name.clone(),
                axis: axis.name(),
                mca: "rest_bound",
                knowledge: None,
                plant: "ideal",
                rmse: b.rmse,
                correlation: None,
                unreachable_ticks: 0,
                filter_interventions: None,
                breaches: 0,
                collisions: 0,
                infeasible_qps: 0,
                ratio_to_optimum: f64::NAN,
                ratio_to_classical: f64::NAN,
                cost: f64::NAN,
                cost_ratio_to_optimum: f64::NAN,
            })
        })
        .collect()
}

/// The study: every MCA of [`MCAS`] on every drive, on the twin or the ideal plant, on all the
/// caller's threads (`done` after each run), then the rest-start bounds and the ratios.
pub fn study(
    drives: &[StudyDrive],
    mech: &Mechanism,
    on_twin: bool,
    done: &(dyn Fn() + Sync),
) -> Result<Vec<FidelityRow>, EvalError> {
    study_of(drives, mech, on_twin, &MCAS, done)
}

/// [`study`] over the MCAs named in `mcas` ([`MCAS`], [`ABLATION`]; "optimum" among them for
/// the ratios to it, "classical" for the ratios to the washout).
pub fn study_of(
    drives: &[StudyDrive],
    mech: &Mechanism,
    on_twin: bool,
    mcas: &[&'static str],
    done: &(dyn Fn() + Sync),
) -> Result<Vec<FidelityRow>, EvalError> {
    let jobs: Vec<(usize, &'static str)> = (0..drives.len())
        .flat_map(|i| mcas.iter().map(move |&m| (i, m)))
        .collect();
    let runs = jobs
        .par_iter()
        .map(|&(i, mca)| {
            let r = run_one(&drives[i], mca, mech, on_twin)?;
            done();
            Ok((i, mca, r))
        })
        .collect::<Result<Vec<_>, EvalError>>()?;
    let plant = if on_twin { "twin" } else { "ideal" };
    let mut rows = Vec::new();
    // each drive's whole-drive problems once, for the cost of every run on it
    let drive_problems = drives
        .iter()
        .map(|d| problems(&d.trace, &d.cfg))
        .collect::<Result<Vec<_>, _>>()?;
    for (i, mca, (result, breaches, collisions)) in &runs {
        let d = &drives[*i];
        let cost = cost_of(&drive_problems[*i], result);
        let s = result.summary();
        let reach = crate::reach::check_reach(mech, result);
        let knowledge = match *mca {
            "optimum" => Knowledge::Scripted,
            _ => config(&d.cfg, mca).knowledge(),
        };
        for f in s.fidelity.iter().take(2) {
            rows.push(FidelityRow {
                scenario: d.name.clone(),
                axis: f.axis.name(),
                mca,
                knowledge: Some(knowledge),
                plant,
                rmse: f.rmse,
                correlation: f.correlation,
                unreachable_ticks: reach.unreachable_ticks,
                filter_interventions: s.safety_filter.map(|c| c.interventions),
                breaches: *breaches,
                collisions: *collisions,
                infeasible_qps: s.qp.infeasible,
                ratio_to_optimum: f64::NAN,
                ratio_to_classical: f64::NAN,
                cost,
                cost_ratio_to_optimum: f64::NAN,
            });
        }
    }
    rows.extend(rest_bounds(drives)?);
    let all = rows.clone();
    let rmse_of = |scen: &str, axis: &str, mca: &str| {
        all.iter()
            .find(|r| r.scenario == scen && r.axis == axis && r.mca == mca)
            .map_or(f64::NAN, |r| r.rmse)
    };
    let cost_of_optimum = |scen: &str| {
        all.iter()
            .find(|r| r.scenario == scen && r.mca == "optimum")
            .map_or(f64::NAN, |r| r.cost)
    };
    for r in &mut rows {
        r.ratio_to_optimum = r.rmse / rmse_of(&r.scenario, r.axis, "optimum");
        r.ratio_to_classical = r.rmse / rmse_of(&r.scenario, r.axis, "classical");
        r.cost_ratio_to_optimum = r.cost / cost_of_optimum(&r.scenario);
    }
    Ok(rows)
}
