//! `cuetwin fuzz`: the fuzz targets on all cores, a table of counts.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use fuzz::{FuzzReport, Harness, Target};
use rayon::prelude::*;

#[derive(clap::Args)]
pub struct FuzzArgs {
    /// Targets (default: all): scenario, csv_trace, urdf, check, cli, mcap.
    targets: Vec<String>,
    /// Inputs per target.
    #[arg(long, default_value_t = 10_000)]
    count: u64,
    /// The mutation seed (the same inputs for the same seed, on any machine).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Index of the first input (to reproduce a finding: --start K --count 1).
    #[arg(long, default_value_t = 0)]
    start: u64,
    /// JSON rows instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn run(args: FuzzArgs) -> Result<bool> {
    let targets: Vec<Target> = if args.targets.is_empty() {
        Target::ALL.to_vec()
    } else {
        args.targets
            .iter()
            .map(|t| match Target::from_name(t) {
                Some(t) => Ok(t),
                None => {
                    bail!("fuzz target `{t}`: use scenario, csv_trace, urdf, check, cli, mcap, commands or packet")
                }
            })
            .collect::<Result<_>>()?
    };
    let scratch = tempdir()?;
    let harness = Harness::new(&scratch).map_err(|e| anyhow::anyhow!("fuzz corpus: {e}"))?;
    // panics are findings, counted and shown once in the table, not printed per input
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    // the watchdog: an input still running after HANG_S is a hang, reported with the command
    // that reproduces it (the in-process run cannot be interrupted, so the command ends)
    const HANG_S: u64 = 60;
    let in_flight: Arc<Mutex<BTreeMap<(&'static str, u64), Instant>>> = Arc::default();
    {
        let in_flight = in_flight.clone();
        let seed = args.seed;
        std::thread::spawn(move || loop {
            std::thread::sleep(Duration::from_secs(1));
            let map = in_flight.lock().unwrap_or_else(|e| e.into_inner());
            if let Some(((t, k), since)) = map.iter().find(|(_, s)| s.elapsed().as_secs() >= HANG_S)
            {
                println!(
                    "hang: {t} input {k} has run {} s (reproduce: cuetwin fuzz {t} --seed {seed} --start {k} --count 1)",
                    since.elapsed().as_secs()
                );
                std::process::exit(1);
            }
        });
    }
    let mut reports = Vec::new();
    for &t in &targets {
        let pb = crate::progress_bar(args.count, t.name());
        const CHUNK: u64 = 250;
        let end = args.start.saturating_add(args.count);
        let chunks: Vec<u64> = (args.start..end).step_by(CHUNK as usize).collect();
        let start = std::time::Instant::now();
        let parts: Vec<FuzzReport> = chunks
            .par_iter()
            .map(|&c| {
                let watch = |k: u64, starts: bool| {
                    let mut map = in_flight.lock().unwrap_or_else(|e| e.into_inner());
                    if starts {
                        map.insert((t.name(), k), Instant::now());
                    } else {
                        map.remove(&(t.name(), k));
                    }
                };
                let r = fuzz::run_range_watched(
                    &harness,
                    t,
                    args.seed,
                    c..(c + CHUNK).min(end),
                    &watch,
                );
                pb.inc(r.inputs);
                r
            })
            .collect();
        pb.finish_and_clear();
        let mut r = fuzz::merge(parts);
        r.target = t.name().into();
        r.seed = args.seed;
        r.wall_s = start.elapsed().as_secs_f64();
        reports.push(r);
    }
    std::panic::set_hook(hook);
    let _ = std::fs::remove_dir_all(&scratch);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&reports)?);
    } else {
        println!("| target | inputs | accepted | refused | panics | non-finite | mute errors | slowest input [ms] | wall [s] |");
        println!("|---|---|---|---|---|---|---|---|---|");
        for r in &reports {
            println!(
                "| {} | {} | {} | {} | {} | {} | {} | {:.1} | {:.1} |",
                r.target,
                r.inputs,
                r.accepted,
                r.refused,
                r.panics,
                r.non_finite,
                r.mute_errors,
                r.slowest_input_s * 1e3,
                r.wall_s
            );
        }
        println!(
            "no input ran past the {HANG_S} s hang limit (the watchdog would have ended the run)"
        );
        for r in &reports {
            for (k, f) in &r.findings {
                println!(
                    "{} input {k} (reproduce: cuetwin fuzz {} --seed {} --start {k} --count 1): {f}",
                    r.target, r.target, r.seed
                );
            }
        }
    }
    Ok(reports.iter().all(|r| r.findings_count() == 0))
}

fn tempdir() -> Result<std::path::PathBuf> {
    let d = std::env::temp_dir().join(format!("cuetwin-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&d)?;
    Ok(d)
}
