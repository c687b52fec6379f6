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
    pub scenarios: PathBuf,
    /// Only the first S seconds of each scenario (a quick look; the paper's figures use all 50 s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// JSON on stdout instead of Markdown.
    #[arg(long)]
    pub json: bool,
    /// QP backend of every run (clarabel takes milliseconds per QP: minutes per study).
    #[arg(long, default_value = "active-set")]
    pub qp: String,
    /// Plant of every run: `ideal` (double integrators) or `twin` (the URDF mechanism in
    /// Rapier; the actuator-lag cases are then skipped, the twin being the real mismatch).
    #[arg(long, default_value = "ideal")]
    pub plant: String,
    /// The mechanism for --plant twin (and the reach check of every commanded pose).
    #[arg(long)]
    pub urdf: Option<PathBuf>,
}

impl StudyOptions {
    /// The paper's three scenarios from `--scenarios`.
    pub fn paper_scenarios(&self) -> Result<Vec<Scenario>> {
        study::PAPER_SCENARIOS
            .iter()
            .map(|s| load(&self.scenarios, s))
            .collect()
    }

    /// The scenario's trace, cut to `--duration` (all of it when that is longer).
    pub fn trace(&self, scen: &Scenario) -> Result<scenario::VehicleTrace> {
        match self.duration {
            Some(d) if !(d.is_finite() && d > 0.0) => {
                anyhow::bail!("--duration {d}: give a positive number of seconds")
            }
            d => Ok(scen.trace_for(d)?),
        }
    }
}

/// The closed loop on the ideal plant, `constraints = "legs"` planning with `mech`'s legs.
pub fn run_ideal(
    trace: &scenario::VehicleTrace,
    cfg: &CueingConfig,
    mech: &mechanism::Mechanism,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<cueing::RunResult> {
    let mut plant = cueing::plant::IdealPlant::new(cfg.plant_lag_s, trace.ts_s)?;
    Ok(cueing::run_on(trace, cfg, &mut plant, mech, 0, progress)?.0)
}

impl StudyOptions {
    fn mechanism(&self) -> Result<Option<mechanism::Mechanism>> {
        match self.plant.as_str() {
            "ideal" => Ok(None),
            "twin" => Ok(Some(crate::cli_mechanism::load(self.urdf.as_deref())?)),
            other => anyhow::bail!("--plant `{other}`: use ideal or twin"),
        }
    }

    /// The paper's formulation ([`CueingConfig::paper`]) with `--qp`: the base of the paper's
    /// studies and of the tuning sweep (which sets what it sweeps).
    pub fn base(&self) -> Result<CueingConfig> {
        Ok(CueingConfig {
            qp: backend_named(&self.qp)?,
            ..CueingConfig::paper()
        })
    }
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
    /// The move-blocking sweep behind the default control horizon, on the paper scenarios.
    Moves {
        #[command(flatten)]
        opts: StudyOptions,
    },
    /// The offline optimum: the best cue any MCA could give on the ideal platform for a drive
    /// (the whole drive as one sparse QP per channel, solved with clarabel).
    Optimum(crate::cli_optimum::OptimumArgs),
    /// The comparison: per paper scenario and axis, the optimum, the default MCA, `normal`,
    /// the default with oracle preview and the classical washout, on the ideal plant or the twin.
    Fidelity(crate::cli_fidelity::FidelityArgs),
    /// A reproducible sweep of the braking law (T, c_v, c_a) and the reference prediction on the
    /// paper scenarios, scored by the worst RMSE ratio to the classical washout.
    Tune(crate::cli_tune::TuneArgs),
    /// The margin for linearised leg constraints: how far the leg lengths of the MPC's plans
    /// stray from their linearisation about the previous plan shifted by one tick.
    Margin(crate::cli_margin::MarginArgs),
}

#[derive(Args)]
pub struct BenchArgs {
    /// Folder holding the bundled scenarios.
    #[arg(long, default_value = "scenarios")]
    scenarios: PathBuf,
    /// JSON on stdout instead of Markdown.
    #[arg(long)]
    json: bool,
    /// Backends to time (comma-separated): the real-time one by default; `active-set,clarabel`
    /// times the interior-point reference too (minutes).
    #[arg(long, value_delimiter = ',', default_value = "active-set")]
    backends: Vec<String>,
    /// Instead of timing: solve every QP of the 3 paper scenarios × 6 strategies (exact and
    /// lagged plant) with both backends and compare status, objective and first move.
    #[arg(long)]
    crosscheck: bool,
    /// With --crosscheck: only every K-th tick.
    #[arg(long, default_value_t = 1)]
    every: usize,
    /// Instead of timing: write the run's tick-by-tick QP sequence to DIR/qps.json.
    #[arg(long, value_name = "DIR")]
    export_qps: Option<PathBuf>,
    /// The scenario whose QPs --export-qps writes.
    #[arg(long, default_value = "scenarios/slalom.toml")]
    scenario: PathBuf,
    /// `twin`: time the physics-in-the-loop runs instead (real-time factor and where
    /// the time goes).
    #[arg(long, default_value = "ideal")]
    plant: String,
    /// The mechanism for --plant twin.
    #[arg(long)]
    urdf: Option<PathBuf>,
    /// Instead of timing the MCA: frames per second of render + H.264 encode at 1280x720 (a
    /// recorded twin run of --scenario, ghost, HUD and strip charts on).
    #[arg(long)]
    render: bool,
    /// With --render: frames to render.
    #[arg(long, default_value_t = 150)]
    frames: usize,
    /// Instead of timing: N random possibly-infeasible QPs solved by both backends; counts
    /// where clarabel is decisive and the active set agrees on the status (all cores).
    #[arg(long, value_name = "N")]
    random_qps: Option<u64>,
    /// With --random-qps: the family's seed (the same N QPs for the same seed, on any machine).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[command(flatten)]
    tuning: Tuning,
}

fn load(dir: &Path, name: &str) -> Result<Scenario> {
    let path = crate::cli_scenarios::resolve(&dir.join(format!("{name}.toml")));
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
    run_one_on(scen, duration, cfg, pb, None)
}

fn run_one_on(
    scen: &Scenario,
    duration: Option<f64>,
    cfg: &CueingConfig,
    pb: &ProgressBar,
    mech: Option<&mechanism::Mechanism>,
) -> Result<RunSummary> {
    let trace = scen.trace_for(duration)?;
    let mut last = 0;
    let mut progress = |k: usize, _| {
        if k - last >= 100 {
            pb.inc((k - last) as u64);
            last = k;
        }
    };
    let result = match mech {
        Some(m) => twin::run_closed_loop(&trace, cfg, m, &[], false, &mut progress)?.0,
        None => cueing::run(&trace, cfg, &mut progress)?,
    };
    let last = trace.len().min(last);
    pb.inc((trace.len() - last) as u64);
    Ok(result.summary())
}

fn ticks(scen: &Scenario, duration: Option<f64>) -> u64 {
    duration.map_or(scen.vehicle.len(), |d| scen.vehicle.window(d).len()) as u64
}

pub fn run_study(cmd: StudyCommand) -> Result<()> {
    match cmd {
        StudyCommand::Optimum(args) => return crate::cli_optimum::run(args),
        StudyCommand::Fidelity(args) => return crate::cli_fidelity::run(args),
        StudyCommand::Tune(args) => return crate::cli_tune::run(args),
        StudyCommand::Margin(args) => return crate::cli_margin::run(args),
        StudyCommand::Feasibility { plant_lag, opts } => {
            let base = opts.base()?;
            let mech = opts.mechanism()?;
            // the lag is checked before any run: 0, or a lag the plant can discretise
            CueingConfig {
                plant_lag_s: plant_lag,
                ..base.clone()
            }
            .validate()
            .context("--plant-lag")?;
            let lags = if plant_lag > 0.0 && mech.is_none() {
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
                    let s = run_one_on(
                        find(&c.scenario),
                        opts.duration,
                        &c.config,
                        &pb,
                        mech.as_ref(),
                    )?;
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
            let cases = study::horizon_cases(&opts.base()?);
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
            let scens: Vec<Scenario> = study::PAPER_SCENARIOS
                .iter()
                .map(|s| load(&opts.scenarios, s))
                .collect::<Result<_>>()?;
            let mut cases = Vec::new();
            for scen in &scens {
                for (label, moves) in study::move_patterns() {
                    cases.push((
                        format!("{label}, {}", scen.name),
                        scen,
                        CueingConfig {
                            moves,
                            ..CueingConfig::paper()
                        },
                    ));
                }
            }
            let total: u64 = cases.iter().map(|(_, s, _)| ticks(s, opts.duration)).sum();
            let pb = progress_bar(total, "move-blocking sweep");
            let rows: Vec<HorizonRow> = cases
                .par_iter()
                .map(|(label, scen, cfg)| {
                    Ok(HorizonRow::from_summary(
                        label,
                        cfg,
                        &run_one(scen, opts.duration, cfg, &pb)?,
                    ))
                })
                .collect::<Result<_>>()?;
            pb.finish_and_clear();
            print_horizon(&opts, "Move-blocking sweep on the paper scenarios", &rows)?;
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
struct ChannelBench {
    scenario: String,
    channel: String,
    backend: String,
    n: usize,
    rows: usize,
    median_us: f64,
    p99_us: f64,
    max_us: f64,
    iterations_median: f64,
    iterations_max: f64,
    warm_start_held_share: f64,
}

#[derive(serde::Serialize)]
struct TickBench {
    scenario: String,
    backend: String,
    median_ms: f64,
    p99_ms: f64,
    max_ms: f64,
    p99_over_budget: f64,
    /// Solver iterations per tick (deterministic) against the tick's iteration budget.
    iterations_p99: f64,
    iterations_max: f64,
    iteration_budget: u32,
    solver_budget_misses: usize,
    /// Wall-clock cost of one iteration (tick solve time / tick iterations, median over ticks):
    /// what the iteration budget is calibrated with.
    us_per_iteration_median: f64,
}

fn backend_named(name: &str) -> Result<cueing::QpBackend> {
    cueing::QpBackend::ALL
        .into_iter()
        .find(|b| b.name() == name)
        .with_context(|| {
            format!("--backends: unknown backend `{name}`; use active-set or clarabel")
        })
}

/// Sequential on purpose: solve times are measured one run at a time.
pub fn run_bench(args: BenchArgs) -> Result<()> {
    if args.crosscheck {
        return run_crosscheck(&args);
    }
    if let Some(dir) = &args.export_qps {
        return export_qps(&args, dir);
    }
    if args.render {
        return crate::cli_render::bench_render(
            &crate::cli_scenarios::resolve(&args.scenario),
            args.frames,
            args.urdf.as_deref(),
            args.json,
        );
    }
    if let Some(n) = args.random_qps {
        return bench_random_qps(n, args.seed, args.json);
    }
    match args.plant.as_str() {
        "ideal" => {}
        "twin" => return bench_twin(&args),
        other => anyhow::bail!("--plant `{other}`: use ideal or twin"),
    }
    let mut channels = Vec::new();
    let mut ticks_out = Vec::new();
    let mut tick_p99 = serde_json::Map::new();
    let duration = args.tuning.duration;
    let scens: Vec<Scenario> = study::PAPER_SCENARIOS
        .iter()
        .map(|s| load(&args.scenarios, s))
        .collect::<Result<_>>()?;
    for name in &args.backends {
        let backend = backend_named(name)?;
        let mut cfg = CueingConfig::default();
        args.tuning.apply(&mut cfg);
        cfg.qp = backend;
        cfg.validate()?;
        let mut worst_p99: f64 = 0.0;
        for scen in &scens {
            let pb = progress_bar(
                ticks(scen, duration),
                &format!("{} {}", scen.name, backend.name()),
            );
            let s = run_one(scen, duration, &cfg, &pb)?;
            pb.finish_and_clear();
            for (c, size) in s.channels.iter().zip(&s.qp_sizes) {
                channels.push(ChannelBench {
                    scenario: scen.name.clone(),
                    // constraints = "legs": one coupled QP, timed on the first channel
                    channel: match size.channel {
                        Some(_) => c.channel.name().into(),
                        None => "coupled (all 8 DOFs)".into(),
                    },
                    backend: backend.name().into(),
                    n: size.variables,
                    rows: size.rows,
                    median_us: c.solve_time_ms.median * 1e3,
                    p99_us: c.solve_time_ms.p99 * 1e3,
                    max_us: c.solve_time_ms.max * 1e3,
                    iterations_median: c.iterations.median,
                    iterations_max: c.iterations.max,
                    warm_start_held_share: c.warm_start_held_share,
                });
            }
            worst_p99 = worst_p99.max(s.tick_solve_time_ms.p99);
            ticks_out.push(TickBench {
                scenario: scen.name.clone(),
                backend: backend.name().into(),
                median_ms: s.tick_solve_time_ms.median,
                p99_ms: s.tick_solve_time_ms.p99,
                max_ms: s.tick_solve_time_ms.max,
                p99_over_budget: s.tick_solve_time_ms.p99 / s.tick_budget_ms,
                iterations_p99: s.tick_iterations.p99,
                iterations_max: s.tick_iterations.max,
                iteration_budget: s.tick_iteration_budget,
                solver_budget_misses: s.solver_budget_misses,
                us_per_iteration_median: s.tick_us_per_iteration.median,
            });
        }
        tick_p99.insert(backend.name().into(), worst_p99.into());
    }
    if args.json {
        let doc = serde_json::json!({ "channels": channels, "ticks": ticks_out, "tick_p99_ms": tick_p99 });
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    let mut cfg = CueingConfig::default();
    args.tuning.apply(&mut cfg);
    println!(
        "QP solve time per channel and tick, strategy {}, constraints {}, budget {} ms; {}\n",
        cfg.strategy.name(),
        cfg.constraints.name(),
        cfg.tick_budget_s * 1e3,
        duration.map_or("full scenarios".to_string(), |d| format!(
            "first {d} s of each scenario"
        ))
    );
    println!("| scenario | channel | backend | variables | rows | median [µs] | p99 [µs] | max [µs] | iterations median / max | warm start held |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for r in &channels {
        println!(
            "| {} | {} | {} | {} | {} | {:.1} | {:.1} | {:.1} | {} / {} | {:.0} % |",
            r.scenario,
            r.channel,
            r.backend,
            r.n,
            r.rows,
            r.median_us,
            r.p99_us,
            r.max_us,
            r.iterations_median,
            r.iterations_max,
            r.warm_start_held_share * 100.0
        );
    }
    println!("\n| scenario | backend | full 8-DOF tick median [ms] | p99 [ms] | max [ms] | p99 / budget | iterations p99 / max | iteration budget (misses) | µs per iteration, median |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for t in &ticks_out {
        println!(
            "| {} | {} | {:.3} | {:.3} | {:.3} | {:.4} | {:.0} / {:.0} | {} ({}) | {:.2} |",
            t.scenario,
            t.backend,
            t.median_ms,
            t.p99_ms,
            t.max_ms,
            t.p99_over_budget,
            t.iterations_p99,
            t.iterations_max,
            t.iteration_budget,
            t.solver_budget_misses,
            t.us_per_iteration_median
        );
    }
    if let (Some(a), Some(c)) = (
        tick_p99.get("active-set").and_then(|v| v.as_f64()),
        tick_p99.get("clarabel").and_then(|v| v.as_f64()),
    ) {
        println!("\nworst tick p99: active-set {a:.3} ms, clarabel {c:.3} ms (clarabel / active-set = {:.0}×, same run)", c / a);
    }
    Ok(())
}

fn run_crosscheck(args: &BenchArgs) -> Result<()> {
    let scens: Vec<Scenario> = study::PAPER_SCENARIOS
        .iter()
        .map(|s| load(&args.scenarios, s))
        .collect::<Result<_>>()?;
    let mut jobs = Vec::new();
    for scen in &scens {
        for strategy in cueing::Strategy::ALL {
            for lag in [0.0, 0.1] {
                // the MCA's own QPs: the safety filter would change the states they start from
                // and the per-channel QPs (`boxes`), which the two backends solve alike
                let mut cfg = CueingConfig {
                    strategy,
                    plant_lag_s: lag,
                    safety_filter: false,
                    constraints: cueing::Constraints::Boxes,
                    ..CueingConfig::default()
                };
                cfg.qp = cueing::QpBackend::ActiveSet;
                jobs.push((scen, cfg));
            }
        }
    }
    let every = args.every.max(1);
    let total: u64 = jobs
        .iter()
        .map(|(s, _)| ticks(s, args.tuning.duration))
        .sum();
    let pb = progress_bar(total, "cross-check");
    let reports: Vec<cueing::crosscheck::CrosscheckReport> = jobs
        .par_iter()
        .map(|(scen, cfg)| {
            let trace = args.tuning.trace(scen)?;
            let (_, log) = cueing::run_logged(&trace, cfg, every, &mut |_, _| {})?;
            let r = cueing::crosscheck::crosscheck(&log)?;
            pb.inc(trace.len() as u64);
            Ok(r)
        })
        .collect::<Result<_>>()?;
    pb.finish_and_clear();
    let mut total = cueing::crosscheck::CrosscheckReport::default();
    for r in reports {
        total.merge(r);
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&total)?);
        return Ok(());
    }
    let hard = total.disagreements.iter().filter(|d| !d.borderline).count();
    println!(
        "{} QPs (every {every}. tick of 3 scenarios × 6 strategies × 2 plants), {} infeasible for both; max objective error {:.1e} (tol {:.0e}), max first-move error {:.1e} (tol {:.0e}); {} resolved by polishing clarabel; {} where clarabel failed and ours is feasible; {} borderline (ours feasible and no worse); {hard} disagreements",
        total.qps,
        total.infeasible_both,
        total.max_objective_rel_error,
        cueing::crosscheck::OBJECTIVE_REL_TOL,
        total.max_first_move_error,
        cueing::crosscheck::FIRST_MOVE_TOL,
        total.resolved_by_polish,
        total.reference_failures,
        total.disagreements.len() - hard,
    );
    // the real disagreements first, then borderline ones
    let mut listed: Vec<_> = total.disagreements.iter().collect();
    listed.sort_by_key(|d| d.borderline);
    for d in listed.into_iter().take(20) {
        println!(
            "  tick {} {}: {} vs clarabel {}, objective {:.10e} vs {:.10e}, first move off by {:.2e}{}, violations {:.1e} / {:.1e}{}",
            d.tick,
            d.channel,
            d.status.name(),
            d.reference_status.name(),
            d.objective,
            d.reference_objective,
            d.first_move_error,
            d.polished_first_move_error.map_or(String::new(), |e| format!(" ({e:.1e} from polished)")),
            d.primal_violation,
            d.reference_primal_violation,
            if d.borderline { " — borderline" } else { "" }
        );
    }
    if hard > 0 {
        anyhow::bail!("{hard} QPs disagree between the backends");
    }
    Ok(())
}

fn finite_or_null(v: &[f64]) -> Vec<Option<f64>> {
    v.iter().map(|x| x.is_finite().then_some(*x)).collect()
}

fn matrix_rows(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| m.row(i).iter().copied().collect())
        .collect()
}

/// `DIR/qps.json`, format `cuetwin-qp-sequence/1`: see the README.
fn export_qps(args: &BenchArgs, dir: &Path) -> Result<()> {
    let scen = Scenario::load(crate::cli_scenarios::resolve(&args.scenario))?;
    let mut cfg = args.tuning.config_for(&scen)?;
    if args.tuning.constraints.is_none() {
        // the logged QPs are the per-channel ones, whose A is fixed (the coupled MPC's leg
        // and tilt rows change every tick); `--constraints legs` is refused by name
        cfg.constraints = cueing::Constraints::Boxes;
    }
    let trace = args.tuning.trace(&scen)?;
    let (_, log) = cueing::run_logged(&trace, &cfg, 1, &mut |_, _| {})?;
    let problems: Vec<serde_json::Value> = log
        .problems
        .iter()
        .map(|(kind, p, nu)| {
            serde_json::json!({
                "channel": kind.name(),
                "n": p.n_vars(),
                "m": p.n_rows(),
                "inputs_per_move": nu,
                "H": matrix_rows(&p.h),
                "A": matrix_rows(&p.a),
            })
        })
        .collect();
    let records: Vec<serde_json::Value> = log
        .records
        .iter()
        .map(|r| {
            serde_json::json!({
                "tick": r.tick,
                "channel": log.problems[r.channel].0.name(),
                "f": r.f,
                "lower": finite_or_null(&r.lower),
                "upper": finite_or_null(&r.upper),
                "status": r.status.name(),
                "z": r.z,
                "objective": r.objective.is_finite().then_some(r.objective),
                "active": r.active,
                "iterations": r.iterations,
            })
        })
        .collect();
    let doc = serde_json::json!({
        "format": "cuetwin-qp-sequence/1",
        "problem": "min ½ zᵀHz + fᵀz  s.t.  lower ≤ A z ≤ upper (null = unbounded; lower = upper is an equality)",
        "scenario": scen.name,
        "strategy": cfg.strategy.name(),
        "backend": cfg.qp.name(),
        "problems": problems,
        "ticks": records,
    });
    let path = dir.join("qps.json");
    output::write_atomic(&path, serde_json::to_string(&doc)?.as_bytes())?;
    println!(
        "wrote {} QPs of {} ({} channels) to {}",
        log.records.len(),
        scen.name,
        log.problems.len(),
        path.display()
    );
    Ok(())
}

/// `cuetwin bench --plant twin`: each paper scenario on the twin, one at a time.
fn bench_twin(args: &BenchArgs) -> Result<()> {
    let mech = crate::cli_mechanism::load(args.urdf.as_deref())?;
    let mut cfg = CueingConfig::default();
    args.tuning.apply(&mut cfg);
    cfg.validate()?;
    let mut rows = Vec::new();
    for name in study::PAPER_SCENARIOS {
        let scen = load(&args.scenarios, name)?;
        let trace = args.tuning.trace(&scen)?;
        let pb = progress_bar(trace.len() as u64, name);
        let (_, rep) = twin::run_closed_loop(&trace, &cfg, &mech, &[], false, &mut |k, _| {
            pb.set_position(k as u64)
        })?;
        pb.finish_and_clear();
        let simulated_s = trace.len() as f64 * trace.ts_s;
        let parts = rep.time_physics_s + rep.time_servo_s + rep.time_monitor_s;
        let solver = twin::TwinConfig::default();
        rows.push(serde_json::json!({
            "scenario": name,
            "simulated_s": simulated_s,
            "wall_s": rep.wall_s,
            "realtime_factor": rep.realtime_factor,
            "physics_s": rep.time_physics_s,
            "servo_s": rep.time_servo_s,
            "monitor_s": rep.time_monitor_s,
            "mpc_solve_s": rep.time_mpc_solve_s,
            "rest_s": (rep.wall_s - parts - rep.time_mpc_solve_s).max(0.0),
            "physics_us_per_step": 1e6 * rep.time_physics_s * solver.physics_dt_s / simulated_s,
            "physics_step_s": solver.physics_dt_s,
            "solver_substeps": solver.solver_iterations,
            "pgs_iterations": solver.pgs_iterations,
            "stabilization_iterations": solver.stabilization_iterations,
        }));
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    let solver = twin::TwinConfig::default();
    println!(
        "Twin in the loop, physics step {} ms ({} substeps × {} velocity and {} position sweeps), strategy {}\n",
        solver.physics_dt_s * 1e3,
        solver.solver_iterations,
        solver.pgs_iterations,
        solver.stabilization_iterations,
        cfg.strategy.name()
    );
    println!("| scenario | simulated [s] | wall [s] | real-time factor | Rapier step | µs per step | servos | monitor | MPC solves | rest |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for r in &rows {
        let wall = r["wall_s"].as_f64().unwrap_or(1.0);
        let share = |k: &str| 100.0 * r[k].as_f64().unwrap_or(0.0) / wall;
        println!(
            "| {} | {:.1} | {:.2} | {:.1}× | {:.0} % | {:.1} | {:.0} % | {:.0} % | {:.1} % | {:.0} % |",
            r["scenario"].as_str().unwrap_or(""),
            r["simulated_s"].as_f64().unwrap_or(0.0),
            wall,
            r["realtime_factor"].as_f64().unwrap_or(0.0),
            share("physics_s"),
            r["physics_us_per_step"].as_f64().unwrap_or(0.0),
            share("servo_s"),
            share("monitor_s"),
            share("mpc_solve_s"),
            share("rest_s")
        );
    }
    Ok(())
}

/// `bench --random-qps N`: status agreement of the backends on a seeded random QP family.
fn bench_random_qps(count: u64, seed: u64, json: bool) -> Result<()> {
    use cueing::qp::random::{status_agreement, StatusAgreement};
    const CHUNK: u64 = 10_000;
    let chunks: Vec<u64> = (0..count.div_ceil(CHUNK)).collect();
    let pb = progress_bar(count, "random QPs");
    let start = std::time::Instant::now();
    let parts: Vec<StatusAgreement> = chunks
        .par_iter()
        .map(|&c| {
            let r = status_agreement(seed, c * CHUNK..((c + 1) * CHUNK).min(count));
            pb.inc(r.qps);
            r
        })
        .collect();
    pb.finish_and_clear();
    let mut total = StatusAgreement::default();
    for p in parts {
        total.merge(p);
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&total)?);
    } else {
        println!(
            "{} random possibly-infeasible QPs (seed {seed}, n 1–4, m 1–15) in {:.1} s: clarabel decisive on {}, the active set agrees on {} and disagrees on {}; clarabel undecided on {}; active-set iteration limits {}, most iterations {}",
            total.qps,
            start.elapsed().as_secs_f64(),
            total.agree + total.disagree,
            total.agree,
            total.disagree,
            total.undecided,
            total.active_set_iteration_limit,
            total.max_active_set_iterations
        );
        for (k, n, m, a, c) in &total.examples {
            println!("  QP {k} (n {n}, m {m}): active set {a}, clarabel {c}");
        }
    }
    anyhow::ensure!(
        total.disagree == 0,
        "{} status disagreements with clarabel",
        total.disagree
    );
    Ok(())
}
