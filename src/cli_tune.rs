//! `cuetwin study tune`: parses the options, runs `eval::tune` (whole, or one shard of it),
//! merges shards, prints the table.

use std::path::PathBuf;

use anyhow::{Context, Result};
use eval::fidelity_study::StudyDrive;
use eval::suite::Shard;
use eval::tune::{merge, run_shard, ShardFile, TuneRow};

#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct TuneArgs {
    #[command(subcommand)]
    merge: Option<TuneCommand>,
    #[command(flatten)]
    opts: crate::cli_study::StudyOptions,
    /// Run only the I-th of N deterministic slices of the grid (1-based, e.g. 3/16: an array
    /// job's task) and write its figures to --out for `study tune merge`.
    #[arg(long, requires = "out")]
    shard: Option<Shard>,
    /// The shard's file (`cuetwin-tune-shard/1` JSON; written whole or not at all).
    #[arg(long, requires = "shard")]
    out: Option<PathBuf>,
}

#[derive(clap::Subcommand)]
enum TuneCommand {
    /// Merge the shards' files into the sweep's table (the same as one unsharded run).
    Merge {
        /// Files written by `cuetwin study tune --shard I/N --out FILE`.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// JSON rows on stdout instead of Markdown.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(args: TuneArgs) -> Result<()> {
    let opts = &args.opts;
    let base = opts.base()?;
    if let Some(TuneCommand::Merge { files, json }) = args.merge {
        let shards = files
            .iter()
            .map(|f| {
                let text = std::fs::read_to_string(f)
                    .with_context(|| format!("reading {}", f.display()))?;
                serde_json::from_str::<ShardFile>(&text).with_context(|| {
                    format!(
                        "{}: not a `study tune --shard I/N --out FILE` file; fix: merge the files the shards wrote",
                        f.display()
                    )
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let rows = merge(&shards, &base)?;
        return print(&shards[0], &rows, json);
    }
    anyhow::ensure!(
        opts.plant == "ideal",
        "study tune runs on the ideal plant; fix: drop --plant"
    );
    let mech = crate::cli_mechanism::load(opts.urdf.as_deref())?;
    let drives = opts
        .paper_scenarios()?
        .iter()
        .map(|scen| {
            Ok(StudyDrive {
                name: scen.name.clone(),
                trace: opts.trace(scen)?,
                cfg: base.clone(),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let shard = args.shard.unwrap_or(Shard { index: 1, count: 1 });
    let configs = eval::tune::grid(&base).len();
    let selected = shard.select((1..configs).collect()).len() + 1;
    let pb = crate::progress_bar((selected * drives.len()) as u64, "tuning sweep");
    let file = run_shard(&drives, &mech, &base, shard, &|| pb.inc(1))?;
    pb.finish_and_clear();
    if let Some(out) = &args.out {
        output::write_atomic(out, serde_json::to_string_pretty(&file)?.as_bytes())?;
        eprintln!(
            "wrote {}: shard {}/{}, {} of {} configurations",
            out.display(),
            shard.index,
            shard.count,
            file.results.len(),
            configs - 1
        );
        return Ok(());
    }
    let rows = merge(std::slice::from_ref(&file), &base)?;
    print(&file, &rows, opts.json)
}

fn print(file: &ShardFile, rows: &[TuneRow], json: bool) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(rows)?);
        return Ok(());
    }
    let classical = &file.classical.rmse;
    println!(
        "Constraints × strategy × braking law × preview on the ideal plant, {} configurations × {} scenarios; classical washout f̂x/f̂y: {}\n",
        rows.len(),
        file.drives.len(),
        classical
            .iter()
            .map(|(s, k)| format!("{s} {:.3}/{:.3}", k[0], k[1]))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let names: Vec<String> = file.drives.iter().map(|s| format!("{s} f̂x / f̂y")).collect();
    println!(
        "| constraints | strategy | T [s] | c_v | c_a | preview | {} | worst × classical | unreachable ticks | infeasible QPs |",
        names.join(" | ")
    );
    println!(
        "|---|---|---|---|---|---|{}---|---|---|",
        "---|".repeat(file.drives.len())
    );
    for r in rows {
        let c = &r.config;
        let cells: Vec<String> = c
            .rmse
            .iter()
            .map(|(_, v)| format!("{:.3} / {:.3}", v[0], v[1]))
            .collect();
        println!(
            "| {}{} | {} | {} | {} | {} | {} | {} | {:.2} | {} | {} |",
            c.constraints,
            if r.is_default { " (default)" } else { "" },
            c.strategy,
            c.t_s,
            c.c_v,
            c.c_a,
            c.preview,
            cells.join(" | "),
            r.worst_ratio_to_classical,
            c.unreachable_ticks,
            c.infeasible_qps
        );
    }
    Ok(())
}
