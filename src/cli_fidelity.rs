//! `cuetwin study fidelity`: the paper scenarios' cues under the offline optimum, the default
//! MCA, `normal`, the default with oracle preview and the classical washout, on one plant; and
//! the rest-start bound (`cueing::bound`) no MCA at rest before the first cue can beat.

use anyhow::Result;
use cueing::{CueingConfig, Mca, Preview, RunResult, Strategy};
use rayon::prelude::*;
use serde::Serialize;

#[derive(clap::Args)]
pub struct FidelityArgs {
    #[command(flatten)]
    opts: crate::cli_study::StudyOptions,
}

/// The MCAs compared, by their names in the rows.
const MCAS: [&str; 5] = [
    "optimum",
    "default",
    "normal",
    "default_oracle",
    "classical",
];

#[derive(Serialize, Clone)]
struct Row {
    scenario: String,
    axis: &'static str,
    mca: &'static str,
    plant: String,
    rmse: f64,
    correlation: Option<f64>,
    unreachable_ticks: usize,
    breaches: usize,
    collisions: usize,
    infeasible_qps: usize,
    /// RMSE over the optimum's and over the classical washout's on the same scenario and axis.
    ratio_to_optimum: f64,
    ratio_to_classical: f64,
    /// Cost (14) of the run's commands over the whole drive (the optimum's own measure; the
    /// four channels together), and over the optimum's cost.
    cost: f64,
    cost_ratio_to_optimum: f64,
}

/// Per scenario, f̂x and f̂y rows of the rest-start bound (ideal plant, Table I boxes): the
/// lowest RMSE of any MCA that rests in neutral until the drive's first cue.
fn rest_bounds(
    opts: &crate::cli_study::StudyOptions,
    scens: &[scenario::Scenario],
) -> Result<Vec<Row>> {
    let axes = [cueing::CueAxis::Fx, cueing::CueAxis::Fy];
    let jobs: Vec<(usize, cueing::CueAxis)> = (0..scens.len())
        .flat_map(|i| axes.iter().map(move |a| (i, *a)))
        .collect();
    jobs.par_iter()
        .map(|&(i, axis)| {
            let scen = &scens[i];
            let cfg = CueingConfig::from_table(&scen.cueing)?;
            let trace = opts.trace(scen)?;
            let problems = cueing::optimum::problems(&trace, &cfg)?;
            let b = cueing::bound::rest_start_bound(&problems, axis, trace.ts_s, 1e-8)?;
            Ok(Row {
                scenario: scen.name.clone(),
                axis: axis.name(),
                mca: "rest_bound",
                plant: "ideal".into(),
                rmse: b.rmse,
                correlation: None,
                unreachable_ticks: 0,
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

/// Cost (14) of a run's 8-DOF commands under the whole-drive problems of its drive.
fn cost_of(problems: &[cueing::optimum::ChannelProblem], result: &RunResult) -> f64 {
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

fn config(base: &CueingConfig, mca: &str) -> CueingConfig {
    let mut c = base.clone();
    match mca {
        "normal" => c.strategy = Strategy::Normal,
        "default_oracle" => c.preview = Preview::Oracle,
        "classical" => c.mca = Mca::Classical,
        _ => {}
    }
    c
}

pub fn run(args: FidelityArgs) -> Result<()> {
    let opts = &args.opts;
    let twin = match opts.plant.as_str() {
        "ideal" => false,
        "twin" => true,
        other => anyhow::bail!("--plant `{other}`: use ideal or twin"),
    };
    let mech = crate::cli_mechanism::load(opts.urdf.as_deref())?;
    let scens = opts.paper_scenarios()?;
    let qp = opts.base()?.qp;
    let jobs: Vec<(usize, &str)> = (0..scens.len())
        .flat_map(|i| MCAS.iter().map(move |m| (i, *m)))
        .collect();
    let pb = crate::progress_bar(jobs.len() as u64, "fidelity study");
    let start = std::time::Instant::now();
    let runs: Vec<(usize, &str, RunResult, usize, usize)> = jobs
        .par_iter()
        .map(|&(i, mca)| {
            let scen = &scens[i];
            let mut base = CueingConfig::from_table(&scen.cueing)?;
            base.qp = qp;
            let cfg = config(&base, mca);
            let trace = opts.trace(scen)?;
            let (result, breaches, collisions) = if mca == "optimum" {
                let opt = crate::cli_optimum::solve(&trace, &cfg, 1e-8, &|| {})?;
                if twin {
                    let (r, t) = twin::replay_commands(
                        &trace,
                        &cfg,
                        &mech,
                        &[],
                        &opt.commands,
                        None,
                        false,
                    )?;
                    (r, t.breaches.values().sum(), t.collisions)
                } else {
                    let mut plant = cueing::plant::IdealPlant::new(0.0, trace.ts_s)?;
                    (
                        cueing::replay(&trace, &cfg, &opt.commands, &mut plant)?,
                        0,
                        0,
                    )
                }
            } else if twin {
                let (r, t) =
                    twin::run_closed_loop(&trace, &cfg, &mech, &[], false, &mut |_, _| {})?;
                (r, t.breaches.values().sum(), t.collisions)
            } else {
                (
                    crate::cli_study::run_ideal(&trace, &cfg, &mech, &mut |_, _| {})?,
                    0,
                    0,
                )
            };
            pb.inc(1);
            Ok((i, mca, result, breaches, collisions))
        })
        .collect::<Result<_>>()?;
    pb.finish_and_clear();
    let mut rows = Vec::new();
    let costs: Vec<f64> = runs
        .iter()
        .map(|(i, _, result, _, _)| {
            let scen = &scens[*i];
            let cfg = CueingConfig::from_table(&scen.cueing)?;
            Ok(cost_of(
                &cueing::optimum::problems(&opts.trace(scen)?, &cfg)?,
                result,
            ))
        })
        .collect::<Result<_>>()?;
    for ((i, mca, result, breaches, collisions), cost) in runs.iter().zip(&costs) {
        let s = result.summary();
        let reach = crate::cli_mechanism::check_reach(&mech, result);
        for f in s.fidelity.iter().take(2) {
            rows.push(Row {
                scenario: scens[*i].name.clone(),
                axis: f.axis.name(),
                mca,
                plant: opts.plant.clone(),
                rmse: f.rmse,
                correlation: f.correlation,
                unreachable_ticks: reach.unreachable_ticks,
                breaches: *breaches,
                collisions: *collisions,
                infeasible_qps: s.qp.infeasible,
                ratio_to_optimum: f64::NAN,
                ratio_to_classical: f64::NAN,
                cost: *cost,
                cost_ratio_to_optimum: f64::NAN,
            });
        }
    }
    rows.extend(rest_bounds(opts, &scens)?);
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
    if opts.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    println!(
        "Perceived specific-force fidelity on the {} plant ({} runs in {:.0} s)\n",
        opts.plant,
        runs.len(),
        start.elapsed().as_secs_f64()
    );
    println!("| scenario | axis | MCA | RMSE [m/s²] | correlation | × optimum | × classical | cost (14) × optimum | unreachable ticks | breaches | collisions | infeasible QPs |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in &rows {
        println!(
            "| {} | {} | {} | {:.4} | {} | {:.2} | {:.2} | {} | {} | {} | {} | {} |",
            r.scenario,
            r.axis,
            r.mca,
            r.rmse,
            r.correlation.map_or("n/a".into(), |c| format!("{c:.3}")),
            r.ratio_to_optimum,
            r.ratio_to_classical,
            if r.cost_ratio_to_optimum.is_nan() {
                "n/a".into()
            } else {
                format!("{:.2}", r.cost_ratio_to_optimum)
            },
            r.unreachable_ticks,
            r.breaches,
            r.collisions,
            r.infeasible_qps
        );
    }
    Ok(())
}
