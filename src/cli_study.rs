//! `cuetwin study …` and `cuetwin bench`: run the study cases in parallel and print tables.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use cueing::study::{self, HorizonRow, StudyCase, StudyRow};
use cueing::{CueingConfig, RunSummary};
use indicatif::ProgressBar;
use rayon::prelude::*;
use scenario::Scenario;

use crate::{progress_bar, Tuning};

#[derive(Args, Clone)]
pub struct StudyOptions {
    /// Folder holding the bundled scenarios.
    #[arg(long, default_value = "scenarios")]
    scenarios: PathBuf,
    /// Only the first S seconds of each scenario (a quick look; the paper's figures use all 50 s).
    #[arg(long)]
    duration: Option<f64>,
    /// JSON on stdout instead of Markdown.
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand)]
pub enum StudyCommand {
    /// Table III: infeasible QPs of the 6 strategies (and classical) on the 3 paper scenarios,
    /// on the exact plant and on a plant with an unmodelled actuator lag.
    Feasibility {
        /// Lag of the mismatched plant, s.
        #[arg(long, default_value_t = 0.1)]
        plant_lag: f64,
        #[command(flatten)]
        opts: StudyOptions,
    },
    /// Table II: coarse prediction step 0.05 / 0.1 / 0.15 / 0.2 s at 7.1 s of prediction, on slalom.
    Horizon {
        #[command(flatten)]
        opts: StudyOptions,
    },
    /// The move-blocking sweep behind the default control horizon, on slalom.
    Moves {
        #[command(flatten)]
        opts: StudyOptions,
    },
}

#[derive(Args)]
pub struct BenchArgs {
    /// Folder holding the bundled scenarios.
    #[arg(long, default_value = "scenarios")]
    scenarios: PathBuf,
    /// JSON on stdout instead of Markdown.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    tuning: Tuning,
}

fn load(dir: &Path, name: &str) -> Result<Scenario> {
    let path = dir.join(format!("{name}.toml"));
    Scenario::load(&path).with_context(|| {
        format!("loading bundled scenario {name}: pass --scenarios DIR if it lives elsewhere")
    })
}

fn run_one(
    scen: &Scenario,
    duration: Option<f64>,
    cfg: &CueingConfig,
    pb: &ProgressBar,
) -> Result<RunSummary> {
    let trace = match duration {
        Some(d) => scen.vehicle.window(d),
        None => scen.vehicle.clone(),
    };
    let mut last = 0;
    let result = cueing::run(&trace, cfg, &mut |k, _| {
        if k - last >= 100 {
            pb.inc((k - last) as u64);
            last = k;
        }
    })?;
    pb.inc((trace.len() - last) as u64);
    Ok(result.summary())
}

fn ticks(scen: &Scenario, duration: Option<f64>) -> u64 {
    duration.map_or(scen.vehicle.len(), |d| scen.vehicle.window(d).len()) as u64
}

pub fn run_study(cmd: StudyCommand) -> Result<()> {
    match cmd {
        StudyCommand::Feasibility { plant_lag, opts } => {
            let base = CueingConfig::default();
            let lags = if plant_lag > 0.0 {
                vec![0.0, plant_lag]
            } else {
                vec![0.0]
            };
            let cases = study::feasibility_cases(&base, &lags);
            let scens: Vec<Scenario> = study::PAPER_SCENARIOS
                .iter()
                .map(|s| load(&opts.scenarios, s))
                .collect::<Result<_>>()?;
            let find = |name: &str| {
                scens
                    .iter()
                    .find(|s| s.name == name)
                    .expect("paper scenario loaded")
            };
            let total: u64 = cases
                .iter()
                .map(|c| ticks(find(&c.scenario), opts.duration))
                .sum();
            let pb = progress_bar(total, "feasibility study");
            let rows: Vec<StudyRow> = cases
                .par_iter()
                .map(|c: &StudyCase| {
                    let s = run_one(find(&c.scenario), opts.duration, &c.config, &pb)?;
                    Ok(StudyRow::from_summary(&c.label, &c.scenario, &s))
                })
                .collect::<Result<_>>()?;
            pb.finish_and_clear();
            if opts.json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                println!("{}", study::feasibility_markdown(&rows));
            }
        }
        StudyCommand::Horizon { opts } => {
            let scen = load(&opts.scenarios, "slalom")?;
            let cases = study::horizon_cases(&CueingConfig::default());
            let pb = progress_bar(
                ticks(&scen, opts.duration) * cases.len() as u64,
                "horizon study",
            );
            let rows: Vec<HorizonRow> = cases
                .par_iter()
                .map(|(ts2, cfg)| {
                    Ok(HorizonRow::from_summary(
                        &format!("t_s2 = {ts2} s"),
                        cfg,
                        &run_one(&scen, opts.duration, cfg, &pb)?,
                    ))
                })
                .collect::<Result<_>>()?;
            pb.finish_and_clear();
            print_horizon(&opts, "Prediction step study on slalom (Table II)", &rows)?;
        }
        StudyCommand::Moves { opts } => {
            let scen = load(&opts.scenarios, "slalom")?;
            let cases: Vec<(&str, CueingConfig)> = study::move_patterns()
                .into_iter()
                .map(|(label, moves)| {
                    (
                        label,
                        CueingConfig {
                            moves,
                            ..CueingConfig::default()
                        },
                    )
                })
                .collect();
            let pb = progress_bar(
                ticks(&scen, opts.duration) * cases.len() as u64,
                "move-blocking sweep",
            );
            let rows: Vec<HorizonRow> = cases
                .par_iter()
                .map(|(label, cfg)| {
                    Ok(HorizonRow::from_summary(
                        label,
                        cfg,
                        &run_one(&scen, opts.duration, cfg, &pb)?,
                    ))
                })
                .collect::<Result<_>>()?;
            pb.finish_and_clear();
            print_horizon(&opts, "Move-blocking sweep on slalom", &rows)?;
        }
    }
    Ok(())
}

fn print_horizon(opts: &StudyOptions, title: &str, rows: &[HorizonRow]) -> Result<()> {
    if opts.json {
        println!("{}", serde_json::to_string_pretty(rows)?);
    } else {
        println!("{}", study::horizon_markdown(title, rows));
    }
    Ok(())
}

#[derive(serde::Serialize)]
struct BenchRow {
    scenario: String,
    channel: String,
    variables: usize,
    rows: usize,
    median_ms: f64,
    p99_ms: f64,
    max_ms: f64,
    p99_over_budget: f64,
}

/// Sequential on purpose: solve times are measured one run at a time.
pub fn run_bench(args: BenchArgs) -> Result<()> {
    let mut out = Vec::new();
    let mut cfg = CueingConfig::default();
    args.tuning.apply(&mut cfg);
    cfg.validate()?;
    let duration = args.tuning.duration;
    for name in study::PAPER_SCENARIOS {
        let scen = load(&args.scenarios, name)?;
        let pb = progress_bar(ticks(&scen, duration), name);
        let s = run_one(&scen, duration, &cfg, &pb)?;
        pb.finish_and_clear();
        let budget = s.tick_budget_ms;
        for (c, size) in s.channels.iter().zip(&s.qp_sizes) {
            out.push(BenchRow {
                scenario: name.into(),
                channel: c.channel.name().into(),
                variables: size.variables,
                rows: size.rows,
                median_ms: c.solve_time_ms.median,
                p99_ms: c.solve_time_ms.p99,
                max_ms: c.solve_time_ms.max,
                p99_over_budget: c.solve_time_ms.p99 / budget,
            });
        }
        out.push(BenchRow {
            scenario: name.into(),
            channel: "full 8-DOF tick".into(),
            variables: s.qp_sizes.iter().map(|q| q.variables).sum(),
            rows: s.qp_sizes.iter().map(|q| q.rows).sum(),
            median_ms: s.tick_solve_time_ms.median,
            p99_ms: s.tick_solve_time_ms.p99,
            max_ms: s.tick_solve_time_ms.max,
            p99_over_budget: s.tick_solve_time_ms.p99 / budget,
        });
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "QP solve time per tick, backend {}, strategy {}, budget {} ms (p99/budget > 1 misses real time)\n",
        cfg.qp.name(),
        cfg.strategy.name(),
        cfg.tick_budget_s * 1e3
    );
    println!("| scenario | channel | variables | rows | median [ms] | p99 [ms] | max [ms] | p99 / budget |");
    println!("|---|---|---|---|---|---|---|---|");
    for r in &out {
        println!(
            "| {} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.2} |",
            r.scenario,
            r.channel,
            r.variables,
            r.rows,
            r.median_ms,
            r.p99_ms,
            r.max_ms,
            r.p99_over_budget
        );
    }
    Ok(())
}
