//! `cuetwin study tune`: a reproducible sweep of the causal MPC's braking law and reference
//! prediction on the paper scenarios, scored against the classical washout.

use anyhow::Result;
use cueing::{Constraints, CueingConfig, Mca, Preview, RunResult, Strategy};
use rayon::prelude::*;
use serde::Serialize;

#[derive(clap::Args)]
pub struct TuneArgs {
    #[command(flatten)]
    opts: crate::cli_study::StudyOptions,
}

/// The grid: constraints and strategy (per-axis normal would leave the workspace, so only
/// with the legs), braking-law horizon T (s) and c_v (c_a = c_v / 2; in `legs` mode the leg
/// braking rows use them too), and the preview.
const MODES: [(Constraints, Strategy); 3] = [
    (Constraints::Boxes, Strategy::Braking),
    (Constraints::Legs, Strategy::Braking),
    (Constraints::Legs, Strategy::Normal),
];
const T_S: [f64; 3] = [0.6, 0.8, 1.2];
const C_V: [f64; 2] = [2.0, 4.0];
const PREVIEWS: [&str; 4] = ["constant", "decay:1", "decay:2.5", "stop:2.5"];

#[derive(Serialize)]
struct Row {
    constraints: &'static str,
    strategy: &'static str,
    t_s: f64,
    c_v: f64,
    c_a: f64,
    preview: String,
    /// Per paper scenario: [f̂x, f̂y] RMSE, m/s².
    rmse: Vec<(String, [f64; 2])>,
    /// The largest RMSE / classical RMSE over the six scenario-axes (the score; lower is better).
    worst_ratio_to_classical: f64,
    unreachable_ticks: usize,
    infeasible_qps: usize,
    is_default: bool,
}

pub fn run(args: TuneArgs) -> Result<()> {
    let opts = &args.opts;
    anyhow::ensure!(
        opts.plant == "ideal",
        "study tune runs on the ideal plant; fix: drop --plant"
    );
    let mech = crate::cli_mechanism::load(opts.urdf.as_deref())?;
    let scens = opts.paper_scenarios()?;
    let base = opts.base()?;
    let mut configs: Vec<CueingConfig> = vec![CueingConfig {
        mca: Mca::Classical,
        ..base.clone()
    }];
    for (constraints, strategy) in MODES {
        for &t_s in &T_S {
            for &c_v in &C_V {
                for p in PREVIEWS {
                    let mut c = base.clone();
                    c.constraints = constraints;
                    c.strategy = strategy;
                    c.braking.t_s = t_s;
                    c.braking.c_v = c_v;
                    c.braking.c_a = c_v / 2.0;
                    c.preview = p.parse::<Preview>().map_err(anyhow::Error::msg)?;
                    configs.push(c);
                }
            }
        }
    }
    let jobs: Vec<(usize, usize)> = (0..configs.len())
        .flat_map(|c| (0..scens.len()).map(move |s| (c, s)))
        .collect();
    let pb = crate::progress_bar(jobs.len() as u64, "tuning sweep");
    let runs: Vec<RunResult> = jobs
        .par_iter()
        .map(|&(c, s)| {
            let scen = &scens[s];
            let trace = opts.trace(scen)?;
            let r = crate::cli_study::run_ideal(&trace, &configs[c], &mech, &mut |_, _| {})?;
            pb.inc(1);
            Ok(r)
        })
        .collect::<Result<_>>()?;
    pb.finish_and_clear();
    let n = scens.len();
    let rmse = |r: &RunResult| {
        let f = r.summary().fidelity;
        [f[0].rmse, f[1].rmse]
    };
    let classical: Vec<[f64; 2]> = (0..n).map(|s| rmse(&runs[s])).collect();
    let default = CueingConfig::default();
    let mut rows: Vec<Row> = (1..configs.len())
        .map(|c| {
            let mine: Vec<[f64; 2]> = (0..n).map(|s| rmse(&runs[c * n + s])).collect();
            let worst = mine
                .iter()
                .zip(&classical)
                .flat_map(|(m, k)| [m[0] / k[0], m[1] / k[1]])
                .fold(0.0, f64::max);
            let cfg = &configs[c];
            Row {
                constraints: cfg.constraints.name(),
                strategy: cfg.strategy.name(),
                t_s: cfg.braking.t_s,
                c_v: cfg.braking.c_v,
                c_a: cfg.braking.c_a,
                preview: cfg.preview.to_string(),
                rmse: scens.iter().map(|s| s.name.clone()).zip(mine).collect(),
                worst_ratio_to_classical: worst,
                unreachable_ticks: (0..n)
                    .map(|s| {
                        crate::cli_mechanism::check_reach(&mech, &runs[c * n + s]).unreachable_ticks
                    })
                    .sum(),
                infeasible_qps: (0..n)
                    .map(|s| runs[c * n + s].summary().qp.infeasible)
                    .sum(),
                is_default: cfg.braking == default.braking
                    && cfg.preview == default.preview
                    && cfg.constraints == default.constraints
                    && cfg.strategy == default.strategy,
            }
        })
        .collect();
    rows.sort_by(|a, b| {
        a.worst_ratio_to_classical
            .total_cmp(&b.worst_ratio_to_classical)
    });
    if opts.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    println!(
        "Constraints × strategy × braking law × preview on the ideal plant, {} configurations × {n} scenarios; classical washout f̂x/f̂y: {}\n",
        rows.len(),
        scens
            .iter()
            .zip(&classical)
            .map(|(s, k)| format!("{} {:.3}/{:.3}", s.name, k[0], k[1]))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let names: Vec<String> = scens
        .iter()
        .map(|s| format!("{} f̂x / f̂y", s.name))
        .collect();
    println!(
        "| constraints | strategy | T [s] | c_v | c_a | preview | {} | worst × classical | unreachable ticks | infeasible QPs |",
        names.join(" | ")
    );
    println!("|---|---|---|---|---|---|{}---|---|---|", "---|".repeat(n));
    for r in &rows {
        let cells: Vec<String> = r
            .rmse
            .iter()
            .map(|(_, v)| format!("{:.3} / {:.3}", v[0], v[1]))
            .collect();
        println!(
            "| {}{} | {} | {} | {} | {} | {} | {} | {:.2} | {} | {} |",
            r.constraints,
            if r.is_default { " (default)" } else { "" },
            r.strategy,
            r.t_s,
            r.c_v,
            r.c_a,
            r.preview,
            cells.join(" | "),
            r.worst_ratio_to_classical,
            r.unreachable_ticks,
            r.infeasible_qps
        );
    }
    Ok(())
}
