//! Wiring for the twin (`run --plant twin|both`) and the safety suite (`check`, `check merge`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use eval::{CaseResult, Shard, SuiteResult};
use rayon::prelude::*;
use twin::{Fault, TwinRun};

pub fn parse_fault(text: &str) -> Result<(Fault, f64)> {
    twin::parse_fault(text).map_err(|e| anyhow::anyhow!("--{e}"))
}

/// Every fault must start inside the run (see [`twin::fault_after_end`]).
pub fn faults_inside(
    faults: &[(Fault, f64)],
    trace: &scenario::VehicleTrace,
    origin: &str,
) -> Result<()> {
    if let Some((f, t, end_s)) = twin::fault_after_end(faults, trace) {
        anyhow::bail!(
            "{origin}: the fault {f:?} at {t} s starts after the run ends ({end_s:.2} s); fix: \
             schedule it earlier or run longer (--duration)"
        );
    }
    Ok(())
}

/// The twin's actuator columns of `timeseries.csv`: leg lengths, then the force each leg and
/// rail drive applied over the tick's last physics step (N, positive pushing a leg longer or
/// a carriage towards +x / +y).
pub fn leg_columns() -> Vec<String> {
    let mut h: Vec<String> = (1..=6).map(|i| format!("twin_leg{i}_length_m")).collect();
    h.extend((1..=6).map(|i| format!("twin_leg{i}_force_n")));
    h.extend(["twin_rail_x_force_n".into(), "twin_rail_y_force_n".into()]);
    h
}

pub fn leg_rows(run: &TwinRun) -> Vec<Vec<f64>> {
    run.leg_log
        .iter()
        .zip(&run.rail_log)
        .map(|(legs, rails)| legs.iter().chain(rails).copied().collect())
        .collect()
}

/// What `check --help` says of the criteria and the exit status.
const CHECK_HELP: &str = "Every case is judged by the built-in criteria, with or without a suite.toml: \
collisions = 0, allow_breaches = [] (no breach of any kind), infeasible_qps = 0, \
unreachable_ticks = 0 (no commanded pose the mechanism cannot reach), \
filter_interventions = 0 (the safety filter changed no command of the MCA), \
max_tilt_above_threshold_s = 0 (head roll or pitch rate above 3 + 0.05 deg/s), \
max_loop_closure_error_m = 0.0001 (0.1 mm). The nearest suite.toml's [check], then the scenario's own \
[check], change only the keys they name. A criterion a run cannot judge (a twin figure on the \
ideal plant, whole-drive fidelity over --duration, a fault after the end) is listed as not \
assessed, never passed. Exit status: 0 passed, 1 a case failed, 2 nothing judged (bad input).";

/// `cuetwin check`: the safety suite on both plants, in parallel.
#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true, after_help = CHECK_HELP)]
pub struct CheckArgs {
    #[command(subcommand)]
    pub merge: Option<CheckCommand>,
    /// Scenario files or folders (searched recursively; `suite.toml` holds the defaults).
    #[arg(default_value = "scenarios")]
    pub paths: Vec<PathBuf>,
    /// Run only the I-th of N deterministic slices of the suite (1-based), e.g. 2/4.
    #[arg(long)]
    pub shard: Option<Shard>,
    #[command(flatten)]
    pub report: CheckOutput,
    /// Only the first S seconds of every scenario (a quick look).
    #[arg(long)]
    pub duration: Option<f64>,
    /// The mechanism of the twin.
    #[arg(long)]
    pub urdf: Option<PathBuf>,
    /// Folder for the cases' recordings (`DIR/<case>/run.mcap`, `summary.json`, `events.json`).
    #[arg(long, default_value = "out/check")]
    pub out: PathBuf,
    /// Render a review video and write a report for every failing case (in its folder).
    #[arg(long)]
    pub render_failures: bool,
}

#[derive(clap::Args)]
pub struct CheckOutput {
    /// Write JUnit XML (one testcase per scenario and variant).
    #[arg(long)]
    pub junit: Option<PathBuf>,
    /// Write the full results (`cuetwin-check/1`), mergeable by `cuetwin check merge`.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

#[derive(clap::Subcommand)]
pub enum CheckCommand {
    /// Merge the JSON results of shards into one verdict (and one JUnit file).
    Merge {
        /// Shard results written by `cuetwin check --shard I/N --json FILE`.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        #[command(flatten)]
        out: CheckOutput,
    },
}

pub fn run_check(args: CheckArgs) -> Result<bool> {
    if let Some(CheckCommand::Merge { files, out }) = args.merge {
        let parts = files
            .iter()
            .map(|f| {
                let text = std::fs::read_to_string(f)
                    .with_context(|| format!("reading {}", f.display()))?;
                let r: SuiteResult = serde_json::from_str(&text).with_context(|| {
                    format!(
                        "{}: not a `cuetwin check --json` result; fix: merge the files the shards wrote",
                        f.display()
                    )
                })?;
                Ok((f.clone(), r))
            })
            .collect::<Result<Vec<_>>>()?;
        let merged = SuiteResult::merge(parts)?;
        return report(&merged, &out);
    }
    if let Some(d) = args.duration {
        anyhow::ensure!(
            d.is_finite() && d > 0.0,
            "--duration {d}: give a positive number of seconds"
        );
    }
    // a failing check must not leave an earlier check's verdict files for CI to read
    for p in args.report.junit.iter().chain(&args.report.json) {
        output::check_target(p)?;
        match std::fs::remove_file(p) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(e).with_context(|| format!("removing the earlier {}", p.display()))
            }
            _ => {}
        }
    }
    let mech = crate::cli_mechanism::load(args.urdf.as_deref())?;
    let all = cases_of(&args.paths)?;
    anyhow::ensure!(
        !all.is_empty(),
        "no scenario found under {:?}; fix: name scenario files or folders holding *.toml",
        args.paths
    );
    let total = all.len();
    let cases = match args.shard {
        Some(s) => s.select(all),
        None => all,
    };
    let pb = crate::progress_bar(cases.len() as u64, "check");
    let ran: Vec<(CaseResult, Option<output::OutputSet>)> = cases
        .par_iter()
        .map(|c| {
            let r = eval::run_case(c, &mech, args.duration, Some(&args.out));
            pb.inc(1);
            crate::test_interrupt("case", pb.position() as f64);
            r
        })
        .collect();
    pb.finish_and_clear();
    // every case's files appear together, once the whole suite has run
    let mut results = Vec::with_capacity(ran.len());
    for (r, files) in ran {
        if let Some(f) = files {
            f.commit()?;
        }
        results.push(r);
    }
    results.sort_by(|a, b| a.id.cmp(&b.id));
    if args.render_failures {
        for c in results.iter().filter(|c| !c.passed && c.error.is_none()) {
            let dir = args.out.join(&c.folder);
            let opts = crate::cli_render::RenderOpts {
                ghost: true,
                ..Default::default()
            };
            crate::cli_render::render_dir(&dir, &opts, args.urdf.as_deref())?;
            let r = report::write_report(&dir, &mech)?;
            println!("{}: {}", c.id, r.path.display());
        }
    }
    let suite = SuiteResult {
        schema: eval::suite::SCHEMA.into(),
        shard: args.shard,
        total_cases: total,
        cases: results,
    };
    report(&suite, &args.report)
}

/// The cases under `args`: files and folders (on disk or bundled), and bundled case ids
/// (`fault_leg_stall`), which select that case alone.
fn cases_of(args: &[PathBuf]) -> Result<Vec<eval::Case>> {
    let mut paths = Vec::new();
    let mut ids = Vec::new();
    for a in args {
        match crate::cli_scenarios::target(a)? {
            crate::cli_scenarios::Target::Path(p) => paths.push(p),
            crate::cli_scenarios::Target::Case(c) => {
                paths.push(c.file.clone());
                ids.push(c.id);
            }
        }
    }
    let mut cases = eval::discover(&paths)?;
    if !ids.is_empty() {
        // a path argument keeps every case of its files, an id only its own case
        let whole: Vec<&PathBuf> = paths
            .iter()
            .filter(|p| !cases.iter().any(|c| ids.contains(&c.id) && &&c.file == p))
            .collect();
        cases.retain(|c| ids.contains(&c.id) || whole.iter().any(|p| c.file.starts_with(p)));
    }
    Ok(cases)
}

fn write(path: &Path, text: &str) -> Result<()> {
    output::write_atomic(path, text.as_bytes())?;
    Ok(())
}

fn report(suite: &SuiteResult, out: &CheckOutput) -> Result<bool> {
    for c in &suite.cases {
        println!("{}", c.line());
    }
    let failed = suite.cases.iter().filter(|c| !c.passed).count();
    let skipped: Vec<String> = suite
        .cases
        .iter()
        .flat_map(|c| {
            c.not_assessed
                .iter()
                .map(move |n| format!("  not assessed: {} · {} — {}", c.id, n.criterion, n.reason))
        })
        .collect();
    for line in &skipped {
        println!("{line}");
    }
    println!(
        "{} of {} cases passed, {} criteria not assessed{}",
        suite.cases.len() - failed,
        suite.cases.len(),
        skipped.len(),
        suite
            .shard
            .map(|s| format!(
                " (shard {}/{} of a {}-case suite)",
                s.index, s.count, suite.total_cases
            ))
            .unwrap_or_default()
    );
    if let Some(p) = &out.junit {
        write(p, &suite.junit())?;
    }
    if let Some(p) = &out.json {
        write(p, &serde_json::to_string_pretty(suite)?)?;
    }
    Ok(suite.passed())
}
