//! `cuetwin study fidelity`: parses the options, runs `eval::fidelity_study` on the paper
//! scenarios, prints its rows.

use anyhow::Result;
use cueing::CueingConfig;
use eval::fidelity_study::{study_of, StudyDrive, ABLATION, MCAS};

#[derive(clap::Args)]
pub struct FidelityArgs {
    #[command(flatten)]
    opts: crate::cli_study::StudyOptions,
    /// The ablation of the MPC family instead: the oracle preview with 3 / 10 / 20 moves, a
    /// 7.1 s / 15 s horizon, a terminal set, the coupled QP, each against the optimum's cost.
    #[arg(long)]
    ablation: bool,
}

pub fn run(args: FidelityArgs) -> Result<()> {
    let opts = &args.opts;
    let on_twin = match opts.plant.as_str() {
        "ideal" => false,
        "twin" => true,
        other => anyhow::bail!("--plant `{other}`: use ideal or twin"),
    };
    let mech = crate::cli_mechanism::load(opts.urdf.as_deref())?;
    let qp = opts.base()?.qp;
    let drives = opts
        .paper_scenarios()?
        .iter()
        .map(|scen| {
            let mut cfg = CueingConfig::from_table(&scen.cueing)?;
            cfg.qp = qp;
            Ok(StudyDrive {
                name: scen.name.clone(),
                trace: opts.trace(scen)?,
                cfg,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let mcas: &[&'static str] = if args.ablation { &ABLATION } else { &MCAS };
    let runs = drives.len() * mcas.len();
    let pb = crate::progress_bar(runs as u64, "fidelity study");
    let start = std::time::Instant::now();
    let rows = study_of(&drives, &mech, on_twin, mcas, &|| pb.inc(1))?;
    pb.finish_and_clear();
    if opts.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    println!(
        "Perceived specific-force fidelity on the {} plant ({runs} runs in {:.0} s)\n",
        opts.plant,
        start.elapsed().as_secs_f64()
    );
    println!("| scenario | axis | MCA | knowledge | RMSE [m/s²] | correlation | × optimum | × classical | cost (14) × optimum | unreachable ticks | filter interventions | breaches | collisions | infeasible QPs |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let or_na = |x: Option<String>| x.unwrap_or_else(|| "n/a".into());
    for r in &rows {
        println!(
            "| {} | {} | {} | {} | {:.4} | {} | {:.2} | {:.2} | {} | {} | {} | {} | {} | {} |",
            r.scenario,
            r.axis,
            r.mca,
            or_na(r.knowledge.and_then(|k| {
                serde_json::to_value(k)
                    .ok()
                    .and_then(|v| v.as_str().map(str::to_string))
            })),
            r.rmse,
            or_na(r.correlation.map(|c| format!("{c:.3}"))),
            r.ratio_to_optimum,
            r.ratio_to_classical,
            or_na(
                (!r.cost_ratio_to_optimum.is_nan())
                    .then(|| format!("{:.2}", r.cost_ratio_to_optimum))
            ),
            r.unreachable_ticks,
            or_na(r.filter_interventions.map(|n| n.to_string())),
            r.breaches,
            r.collisions,
            r.infeasible_qps
        );
    }
    Ok(())
}
