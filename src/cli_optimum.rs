//! `cuetwin study optimum`: the whole-drive offline optimum of scenarios, as a table and as
//! run folders that replay, render and report like any run.

use std::path::{Path, PathBuf};

use anyhow::Result;
use cueing::optimum::{assemble, problems, solve_channel};
use cueing::plant::IdealPlant;
use cueing::CueingConfig;
use rayon::prelude::*;
use scenario::Scenario;
use serde::Serialize;

#[derive(clap::Args)]
pub struct OptimumArgs {
    /// Scenario files (default: the paper's urban, highway, slalom).
    scenarios: Vec<PathBuf>,
    /// Only the first S seconds of each scenario.
    #[arg(long)]
    duration: Option<f64>,
    /// JSON rows on stdout instead of Markdown.
    #[arg(long)]
    json: bool,
    /// Write each optimum as a run folder `DIR/<scenario>/` (timeseries.csv, summary.json,
    /// run.mcap).
    #[arg(long)]
    out: Option<PathBuf>,
    /// clarabel's gap and feasibility tolerance.
    #[arg(long, default_value_t = 1e-8)]
    eps: f64,
    /// The mechanism the optimal poses are checked against (reach), and the twin's.
    #[arg(long)]
    urdf: Option<PathBuf>,
    /// Where the optimal commands are replayed: the ideal plant, the twin, or the twin with the
    /// ideal plant beside it (its servos, monitor and events in the run folder).
    #[arg(long, default_value = "ideal")]
    plant: String,
    /// `boxes`: Table I's per-axis boxes (and the tilt rate); `legs`: also the machine's real
    /// workspace (leg strokes, U-joint and spherical-joint angles), by sequential convex
    /// programming on the mechanism's kinematics.
    #[arg(long, default_value = "boxes")]
    constraints: String,
}

pub use cueing::workspace::pose6;
use cueing::workspace::MechanismWorkspace;

/// The optimum of a drive: the four channels' QPs on all cores (`done` after each).
pub fn solve(
    trace: &scenario::VehicleTrace,
    cfg: &CueingConfig,
    eps: f64,
    done: &(dyn Fn() + Sync),
) -> Result<cueing::optimum::Optimum> {
    let solved = problems(trace, cfg)?
        .into_par_iter()
        .map(|p| {
            let r = solve_channel(&p, eps).map(|(u, rep)| (p, u, rep));
            done();
            r
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(assemble(solved, trace.len()))
}

/// One row of `--json`.
#[derive(Serialize)]
struct Row {
    scenario: String,
    axis: &'static str,
    rmse: f64,
    correlation: Option<f64>,
    /// Cost (14) of the four channels together, summed over the ticks.
    cost: f64,
    unreachable_ticks: usize,
    max_violation: f64,
    status: String,
    solve_s: f64,
}

pub fn run(args: OptimumArgs) -> Result<()> {
    let files: Vec<PathBuf> = if args.scenarios.is_empty() {
        cueing::study::PAPER_SCENARIOS
            .iter()
            .map(|s| {
                crate::cli_scenarios::resolve(&Path::new("scenarios").join(format!("{s}.toml")))
            })
            .collect()
    } else {
        crate::cli_scenarios::resolve_all(&args.scenarios)
    };
    if let Some(d) = args.duration {
        anyhow::ensure!(
            d.is_finite() && d > 0.0,
            "--duration {d}: give a positive number of seconds"
        );
    }
    anyhow::ensure!(
        args.eps.is_finite() && args.eps > 0.0 && args.eps < 1e-3,
        "--eps {}: give a tolerance in (0, 1e-3)",
        args.eps
    );
    anyhow::ensure!(
        matches!(args.constraints.as_str(), "boxes" | "legs"),
        "--constraints `{}`: use boxes or legs",
        args.constraints
    );
    anyhow::ensure!(
        matches!(args.plant.as_str(), "ideal" | "twin" | "both"),
        "--plant `{}`: use ideal, twin or both",
        args.plant
    );
    let mech = crate::cli_mechanism::load(args.urdf.as_deref())?;
    let scens: Vec<Scenario> = files.iter().map(Scenario::load).collect::<Result<_, _>>()?;
    if let Some(dir) = &args.out {
        // one folder per scenario, none shared; earlier outputs cleared before any work
        let mut folders: Vec<(String, &str)> = scens
            .iter()
            .map(|s| (eval::suite::folder_name(&s.name), s.name.as_str()))
            .collect();
        folders.sort();
        if let Some(w) = folders.windows(2).find(|w| w[0].0 == w[1].0) {
            anyhow::bail!(
                "scenarios `{}` and `{}` would share the output folder `{}`; fix: give them distinct names",
                w[0].1,
                w[1].1,
                w[0].0
            );
        }
        for (f, _) in &folders {
            output::clear_outputs(&dir.join(f), &eval::RUN_OUTPUTS)?;
        }
    }
    let mut rows = Vec::new();
    let mut sets = Vec::new();
    for scen in scens {
        let cfg = CueingConfig::from_table(&scen.cueing)?;
        let trace = scen.trace_for(args.duration)?;
        let pb = crate::progress_bar(4, &format!("{} optimum", scen.name));
        let (opt, legs) = match args.constraints.as_str() {
            "boxes" => (solve(&trace, &cfg, args.eps, &|| pb.inc(1))?, None),
            _ => {
                let (o, l) = cueing::optimum::solve_in_workspace(
                    &problems(&trace, &cfg)?,
                    &MechanismWorkspace(&mech),
                    args.eps,
                    10,
                )?;
                (o, Some(l))
            }
        };
        pb.finish_and_clear();
        let mut plant = IdealPlant::new(0.0, trace.ts_s)?;
        let ideal = cueing::replay(&trace, &cfg, &opt.commands, &mut plant)?;
        let (result, twin_run) = match args.plant.as_str() {
            "ideal" => (ideal, None),
            p => {
                let beside = (p == "both").then_some(ideal);
                let (r, t) =
                    twin::replay_commands(&trace, &cfg, &mech, &[], &opt.commands, beside, false)?;
                (r, Some(t))
            }
        };
        let summary = result.summary();
        let reach = crate::cli_mechanism::check_reach(&mech, &result);
        let cost: f64 = opt.channels.iter().map(|c| c.cost).sum();
        let solve_s: f64 = opt.channels.iter().map(|c| c.solve_s).sum();
        let max_violation = opt
            .channels
            .iter()
            .map(|c| c.max_violation)
            .fold(0.0, f64::max);
        let status = opt
            .channels
            .iter()
            .map(|c| c.status.as_str())
            .find(|s| *s != "solved")
            .unwrap_or("solved")
            .to_string();
        if let Some(l) = &legs {
            eprintln!(
                "{}: {} workspace iteration(s), ticks outside the workspace per iteration {:?}, worst crossing {:.2e} (m or rad), largest linearisation error {:.2e}",
                scen.name, l.iterations, l.ticks_outside, l.max_overshoot, l.max_linearisation_error
            );
        }
        for f in summary.fidelity.iter().take(2) {
            rows.push(Row {
                scenario: scen.name.clone(),
                axis: f.axis.name(),
                rmse: f.rmse,
                correlation: f.correlation,
                cost,
                unreachable_ticks: reach.unreachable_ticks,
                max_violation,
                status: status.clone(),
                solve_s,
            });
        }
        if let Some(dir) = &args.out {
            let out = dir.join(eval::suite::folder_name(&scen.name));
            let ev = eval::evaluate(&result, twin_run.as_ref(), &cfg, &mech, Default::default())?;
            let mut doc = serde_json::json!({
                "scenario": scen.name,
                "scenario_file": scen.path,
                "plant": summary.plant,
                "mca": "optimum",
                "summary": summary,
                "reach": reach,
                "fidelity": ev.fidelity,
                "workspace": ev.workspace,
                "optimum": opt.channels,
                "constraints": args.constraints,
                "leg_iterations": legs,
            });
            if let (Some(t), Some(obj)) = (&twin_run, doc.as_object_mut()) {
                if let serde_json::Value::Object(fields) = serde_json::to_value(t)? {
                    obj.extend(fields);
                }
            }
            sets.push(crate::write_run_folder(
                &out,
                &scen,
                &cfg,
                &result,
                twin_run.as_ref(),
                &ev,
                &mech,
                &doc,
            )?);
        }
    }
    // every scenario's folder appears together, once all are solved
    for set in sets {
        set.commit()?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    println!("Offline optimum: the whole drive as one clarabel QP per channel, cost (14), Table I boxes and the tilt-rate limit on every tick, replayed on the ideal plant\n");
    println!("| scenario | axis | RMSE [m/s²] | correlation | cost (14) | unreachable ticks | max violation | status | solve [s] |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for r in &rows {
        println!(
            "| {} | {} | {:.4} | {} | {:.3} | {} | {:.1e} | {} | {:.1} |",
            r.scenario,
            r.axis,
            r.rmse,
            r.correlation.map_or("n/a".into(), |c| format!("{c:.3}")),
            r.cost,
            r.unreachable_ticks,
            r.max_violation,
            r.status,
            r.solve_s
        );
    }
    Ok(())
}
