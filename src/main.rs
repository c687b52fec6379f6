//! `cuetwin`: the command line. Parsing and wiring only; the work lives in the crates.

mod cli_fidelity;
mod cli_fuzz;
mod cli_live;
mod cli_margin;
mod cli_mechanism;
mod cli_optimum;
mod cli_render;
mod cli_replay;
mod cli_scenarios;
mod cli_study;
mod cli_tune;
mod cli_twin;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use cueing::{CueingConfig, Mca, Preview, QpBackend, RunSummary, Strategy};
use indicatif::{ProgressBar, ProgressStyle};
use scenario::Scenario;

#[derive(Parser)]
#[command(
    name = "cuetwin",
    version,
    about = "Physics-in-the-loop digital twin for driving-simulator motion cueing"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one scenario in closed loop on the ideal platform, the twin, or both.
    Run {
        /// Scenario file (TOML), or a bundled scenario's name (`urban`; `cuetwin scenarios`).
        scenario: PathBuf,
        #[command(flatten)]
        tuning: Tuning,
        /// Output folder for timeseries.csv and summary.json.
        #[arg(long, default_value = "out/run")]
        out: PathBuf,
        /// Check every tick's commanded 8-DOF pose against the mechanism (leg strokes, joint
        /// angles, rails) and count the unreachable ticks in summary.json.
        #[arg(long)]
        check_reach: bool,
        /// The mechanism for --check-reach and --plant twin.
        #[arg(long)]
        urdf: Option<PathBuf>,
        /// The plant: the ideal double integrators, or the URDF mechanism in Rapier.
        #[arg(long, value_enum, default_value = "ideal")]
        plant: PlantArg,
        /// Inject a fault into the twin: KIND@TIME with KIND leg_stall:N, leg_runaway:N,
        /// command_freeze or rail_brake:x|y (repeatable), besides the scenario's own
        /// `[check] faults`.
        #[arg(long = "fault", value_name = "KIND@TIME")]
        faults: Vec<String>,
        /// Run without the scenario's `[check] faults` (what they were to cause is then not
        /// assessed; the summary and the report say so).
        #[arg(long)]
        no_faults: bool,
        #[command(flatten)]
        render: cli_render::RenderAfter,
    },
    /// The bundled scenarios (compiled in): name, duration, description.
    Scenarios {
        /// JSON on stdout instead of Markdown.
        #[arg(long)]
        json: bool,
    },
    /// Execute an external MCA's 8-DOF commands (CSV or a recording) on the twin, with the
    /// same servos, monitor, faults, criteria, recording, render and report as `run`.
    Replay(cli_replay::ReplayArgs),
    /// The twin as the machine in a live loop: 8-DOF commands over UDP (binary or JSON),
    /// paced at the twin's physics rate (500 Hz) or in lockstep, state replies each tick,
    /// watchdog, recording.
    Serve(cli_live::ServeArgs),
    /// Stream a command file to `cuetwin serve` over UDP in real time (or in lockstep).
    Send(cli_live::SendArgs),
    /// Reproduce the paper's studies.
    Study {
        #[command(subcommand)]
        study: cli_study::StudyCommand,
    },
    /// Solve times per channel and tick, QP cross-checks and exports, the twin's real-time factor.
    Bench(cli_study::BenchArgs),
    /// The mechanism from its URDF: joints, single-DOF ranges, reachable share of Table I; or
    /// one pose's legs and violated limits.
    Mechanism(cli_mechanism::MechanismArgs),
    /// Safety suite: every scenario (and variant) on both plants against its [check] criteria;
    /// exits 0 only when all pass. `check merge` joins shard results.
    Check(cli_twin::CheckArgs),
    /// Render a finished run: PNG frames and/or an H.264 MP4 review video (needs the `render`
    /// feature, on by default).
    Render(cli_render::RenderArgs),
    /// Write DIR/report.html for a finished run (or a `check --out` case folder): configuration,
    /// check verdict, fidelity and workspace tables, plots, events with key frames, the video.
    Report {
        /// The run folder.
        dir: PathBuf,
        /// The mechanism (leg limits, key frames).
        #[arg(long)]
        urdf: Option<PathBuf>,
    },
    /// Structured fuzzing of every input boundary (scenario, csv_trace, urdf, check, cli,
    /// mcap): counts of inputs accepted, refused, and findings (panics, non-finite outputs,
    /// mute errors); exits 1 on any finding.
    Fuzz(cli_fuzz::FuzzArgs),
    /// A recording's channels, schemas, message counts and time range, read back and validated.
    Inspect {
        /// A run.mcap written by `run` or `check`.
        file: PathBuf,
    },
}

/// Overrides on top of the scenario's `[cueing]` table.
#[derive(clap::Args, Clone, Default)]
pub struct Tuning {
    /// Feasibility strategy.
    #[arg(long, value_enum)]
    strategy: Option<StrategyArg>,
    /// Motion cueing algorithm.
    #[arg(long, value_enum)]
    mca: Option<McaArg>,
    /// QP backend.
    #[arg(long, value_enum)]
    qp: Option<QpArg>,
    /// Unmodelled first-order lag of the ideal plant, s.
    #[arg(long)]
    plant_lag: Option<f64>,
    /// Reference over the horizon: constant (causal), decay:TAU (causal: the current cue fades
    /// with time constant TAU s), stop:TAU (decay:TAU, and a braking vehicle's longitudinal cue
    /// ends when it would stand still), manoeuvre[:TAU[:CONF]] (causal: stop:TAU, and a cue
    /// ramping to zero ends there, a cue ramping away ramps on for 1 s then holds; CONF fades
    /// the cue weight along the horizon; the default is manoeuvre:2.5), route[:TAU] (the road
    /// ahead) or oracle (the scenario's future; not causal).
    #[arg(long)]
    preview: Option<Preview>,
    /// What the MPC keeps the platform inside: boxes (Table I per axis, one MPC per channel:
    /// the paper's) or legs (also the machine's leg strokes and speeds: one coupled MPC).
    #[arg(long, value_enum)]
    constraints: Option<ConstraintsArg>,
    /// Hexapod only (the paper's 2-input form), rails at rest.
    #[arg(long)]
    no_rails: bool,
    /// Soft position/velocity constraints (slacks with an L1+L2 penalty).
    #[arg(long)]
    soft: bool,
    /// Only the first S seconds of the scenario.
    #[arg(long)]
    pub duration: Option<f64>,
}

#[derive(Clone, Copy, ValueEnum)]
enum StrategyArg {
    Normal,
    #[value(name = "normal_p", alias = "normal-p")]
    NormalP,
    #[value(name = "zero_terminal", alias = "zero-terminal")]
    ZeroTerminal,
    Invariant,
    #[value(name = "invariant_p", alias = "invariant-p")]
    InvariantP,
    Braking,
}

impl From<StrategyArg> for Strategy {
    fn from(s: StrategyArg) -> Self {
        match s {
            StrategyArg::Normal => Strategy::Normal,
            StrategyArg::NormalP => Strategy::NormalP,
            StrategyArg::ZeroTerminal => Strategy::ZeroTerminal,
            StrategyArg::Invariant => Strategy::Invariant,
            StrategyArg::InvariantP => Strategy::InvariantP,
            StrategyArg::Braking => Strategy::Braking,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum ConstraintsArg {
    Boxes,
    Legs,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum PlantArg {
    Ideal,
    Twin,
    /// The twin in the loop and the ideal plant beside it, in its own closed loop.
    Both,
}

#[derive(Clone, Copy, ValueEnum)]
enum McaArg {
    Mpc,
    Classical,
    /// The whole-drive optimum inside the workspace, planned before the drive (not causal).
    Scripted,
}

#[derive(Clone, Copy, ValueEnum)]
enum QpArg {
    ActiveSet,
    Clarabel,
}

impl Tuning {
    /// The scenario's `[cueing]` table, then these flags.
    pub fn config_for(&self, scen: &Scenario) -> Result<CueingConfig> {
        let mut cfg = CueingConfig::from_table(&scen.cueing)
            .with_context(|| format!("{}: [cueing]", scen.path.display()))?;
        self.apply(&mut cfg);
        cfg.validate()?;
        Ok(cfg)
    }

    pub fn apply(&self, cfg: &mut CueingConfig) {
        if let Some(s) = self.strategy {
            cfg.strategy = s.into();
        }
        if let Some(m) = self.mca {
            cfg.mca = match m {
                McaArg::Mpc => Mca::Mpc,
                McaArg::Classical => Mca::Classical,
                McaArg::Scripted => Mca::Scripted,
            };
        }
        if let Some(q) = self.qp {
            cfg.qp = match q {
                QpArg::ActiveSet => QpBackend::ActiveSet,
                QpArg::Clarabel => QpBackend::Clarabel,
            };
        }
        if let Some(l) = self.plant_lag {
            cfg.plant_lag_s = l;
        }
        if let Some(p) = self.preview {
            cfg.preview = p;
        }
        if let Some(c) = self.constraints {
            cfg.constraints = match c {
                ConstraintsArg::Boxes => cueing::Constraints::Boxes,
                ConstraintsArg::Legs => cueing::Constraints::Legs,
            };
        }
        if self.no_rails {
            cfg.rails = false;
        }
        if self.soft {
            cfg.soft.enabled = true;
        }
    }

    pub fn trace(&self, scen: &Scenario) -> Result<scenario::VehicleTrace> {
        match self.duration {
            Some(d) if !(d.is_finite() && d > 0.0) => {
                bail!("--duration {d}: give a positive number of seconds")
            }
            d => Ok(scen.trace_for(d)?),
        }
    }
}

/// A progress bar on a terminal, nothing in CI or when piped.
pub fn progress_bar(len: u64, label: &str) -> ProgressBar {
    if std::io::stderr().is_terminal() && std::env::var_os("CI").is_none() {
        let pb = ProgressBar::new(len);
        pb.set_style(
            ProgressStyle::with_template("{msg:>24} [{bar:40}] {pos}/{len} {eta}")
                .expect("static template")
                .progress_chars("=> "),
        );
        pb.set_message(label.to_string());
        pb
    } else {
        ProgressBar::hidden()
    }
}

fn main() {
    // `cuetwin … | head` should end quietly, as other command-line tools do, not panic on EPIPE
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    // Ctrl-C (or a SIGTERM): remove every output still being written, so nothing left behind
    // looks complete; a rename of finished outputs in progress completes first
    if let Err(e) = ctrlc::set_handler(|| {
        // a live session ends at its next tick and writes its recording; a second Ctrl-C
        // abandons it like any command
        use std::sync::atomic::Ordering;
        if cli_live::GRACEFUL.load(Ordering::SeqCst) && !cli_live::STOP.swap(true, Ordering::SeqCst)
        {
            eprintln!("interrupted: ending the session, writing its recording");
            return;
        }
        output::abandon_all();
        eprintln!("interrupted: outputs still being written were removed");
        std::process::exit(130);
    }) {
        eprintln!("warning: no interrupt handler ({e}); an interrupted run may leave .part files");
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run {
            scenario,
            tuning,
            out,
            check_reach,
            urdf,
            plant,
            faults,
            no_faults,
            render,
        } => render
            .check()
            .and_then(|_| {
                cmd_run(
                    &scenario,
                    &RunOpts {
                        tuning: &tuning,
                        out: &out,
                        urdf: urdf.as_deref(),
                        check_reach,
                        plant,
                        faults: &faults,
                        no_faults,
                    },
                )
            })
            .and_then(|passed| {
                render.apply(&out, urdf.as_deref(), plant == PlantArg::Both)?;
                Ok(passed)
            })
            .map(verdict_exit),
        Command::Scenarios { json } => cli_scenarios::list(json),
        Command::Replay(args) => cli_replay::run(&args).map(verdict_exit),
        Command::Serve(args) => cli_live::serve(&args).map(verdict_exit),
        Command::Send(args) => cli_live::send(&args),
        Command::Study { study } => cli_study::run_study(study),
        Command::Bench(args) => cli_study::run_bench(args),
        Command::Mechanism(args) => cli_mechanism::run(args),
        Command::Inspect { file } => cmd_inspect(&file),
        Command::Fuzz(args) => match cli_fuzz::run(args) {
            Ok(true) => Ok(()),
            Ok(false) => std::process::exit(1),
            Err(e) => Err(e),
        },
        Command::Render(args) => {
            cli_render::render_dir(&args.dir, &args.opts, args.urdf.as_deref())
        }
        Command::Report { dir, urdf } => cmd_report(&dir, urdf.as_deref()),
        Command::Check(args) => cli_twin::run_check(args).map(verdict_exit),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(EXIT_ERROR);
    }
}

/// A test's deterministic Ctrl-C: with `CUETWIN_TEST_SIGINT_AT=WHAT:N` in the environment, the
/// process interrupts itself the first time `what` reaches `n` (`tick` of a run, `case`s of a
/// check finished, `second`s of a live session) and this thread waits for the handler, so the
/// interrupt lands at the same point of the work on any machine. Without it, nothing happens.
pub fn test_interrupt(what: &str, n: f64) {
    use std::sync::OnceLock;
    static AT: OnceLock<Option<(String, f64)>> = OnceLock::new();
    let at = AT.get_or_init(|| {
        let v = std::env::var("CUETWIN_TEST_SIGINT_AT").ok()?;
        let (w, k) = v.split_once(':')?;
        Some((w.to_string(), k.parse().ok()?))
    });
    let Some((w, k)) = at else { return };
    if w != what || n < *k {
        return;
    }
    static FIRED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
    if FIRED.swap(true, std::sync::atomic::Ordering::SeqCst) {
        return;
    }
    // SAFETY: raising a signal in our own process; its handler runs on ctrlc's thread.
    unsafe {
        libc::raise(libc::SIGINT);
    }
    if what != "second" {
        // a run or check is abandoned by the handler, which exits the process
        loop {
            std::thread::park();
        }
    }
}

/// Exit status of a command whose verdict failed (`run`, `check`, `replay`, `serve`).
pub const EXIT_FAILED: i32 = 1;
/// Exit status of a command that could not do its work (bad input, I/O); clap's usage errors
/// exit 2 too.
pub const EXIT_ERROR: i32 = 2;

/// Exits [`EXIT_FAILED`] on a failed verdict, else returns.
pub fn verdict_exit(passed: bool) {
    if !passed {
        std::process::exit(EXIT_FAILED);
    }
}

/// `run`'s options besides the scenario.
struct RunOpts<'a> {
    tuning: &'a Tuning,
    out: &'a Path,
    urdf: Option<&'a Path>,
    check_reach: bool,
    plant: PlantArg,
    faults: &'a [String],
    no_faults: bool,
}

/// The scenario `run` runs and the criteria `check` would judge it by: a bundled case id
/// brings its variant's `[cueing]` overrides.
fn run_target(arg: &Path) -> Result<(Scenario, eval::Criteria)> {
    match cli_scenarios::target(arg)? {
        cli_scenarios::Target::Case(case) => {
            let mut scen = Scenario::load(&case.file)?;
            scen.cueing = case.cueing;
            Ok((scen, case.criteria))
        }
        cli_scenarios::Target::Path(p) if scenario::bundled::is_dir(&p) => bail!(
            "{}: a folder; fix: `run` takes one scenario (`cuetwin check {}` runs a folder)",
            arg.display(),
            arg.display()
        ),
        cli_scenarios::Target::Path(p) => {
            let scen = Scenario::load(&p)?;
            let criteria = eval::suite::criteria_for(&scen)?;
            Ok((scen, criteria))
        }
    }
}

/// The faults `run` injects: the case's `[check] faults` (unless `--no-faults`) and `--fault`s.
fn run_faults(
    opts: &RunOpts,
    scen: &Scenario,
    criteria: &eval::Criteria,
    trace: &scenario::VehicleTrace,
) -> Result<(Vec<(twin::Fault, f64)>, eval::Scope)> {
    let shortened = opts.tuning.duration.is_some();
    let (mut faults, scope) = if opts.no_faults {
        let scope = eval::Scope {
            shortened,
            dropped_faults: criteria.faults.clone(),
            dropped_because: "run with --no-faults".into(),
        };
        (Vec::new(), scope)
    } else {
        eval::case_faults(criteria, &scen.path, trace, shortened)?
    };
    if !faults.is_empty() && opts.plant == PlantArg::Ideal {
        bail!(
            "{}: its [check] injects {}: faults need the twin; fix: --plant both (what `check` runs) or --no-faults",
            scen.path.display(),
            criteria.faults.join(", ")
        );
    }
    let extra: Vec<_> = opts
        .faults
        .iter()
        .map(|f| cli_twin::parse_fault(f))
        .collect::<Result<_>>()?;
    if !extra.is_empty() && opts.plant == PlantArg::Ideal {
        bail!("--fault needs the twin: add --plant twin or --plant both");
    }
    cli_twin::faults_inside(&extra, trace, "--fault")?;
    faults.extend(extra);
    Ok((faults, scope))
}

/// `run`: the closed loop, its folder, its verdict (true: passed).
fn cmd_run(arg: &Path, opts: &RunOpts) -> Result<bool> {
    let RunOpts {
        tuning,
        out,
        urdf,
        check_reach,
        plant,
        ..
    } = *opts;
    // whatever fails below, --out holds none of an earlier run's outputs as if they were this
    // run's: they are cleared first (other files there are left alone)
    output::clear_outputs(out, &eval::RUN_OUTPUTS)?;
    let (scen, criteria) = run_target(arg)?;
    if scen.commands.is_some() {
        bail!(
            "{}: replays an external MCA's commands; fix: `cuetwin check {}` judges it as a case, `cuetwin replay COMMANDS --vehicle {}` runs it",
            scen.path.display(),
            arg.display(),
            scen.path.display()
        );
    }
    // the twin runs on it, --check-reach checks against it, fidelity needs its legs
    let mech = cli_mechanism::load(urdf)?;
    let cfg = tuning.config_for(&scen)?;
    let trace = tuning.trace(&scen)?;
    let (faults, scope) = run_faults(opts, &scen, &criteria, &trace)?;
    let pb = progress_bar(trace.len() as u64, &scen.name);
    let mut progress = |k: usize, _| {
        if k % 20 == 0 {
            pb.set_position(k as u64)
        }
        test_interrupt("tick", k as f64);
    };
    let (result, twin_report) = match plant {
        PlantArg::Twin | PlantArg::Both => {
            let (r, rep) = twin::run_closed_loop(
                &trace,
                &cfg,
                &mech,
                &faults,
                plant == PlantArg::Both,
                &mut progress,
            )?;
            (r, Some(rep))
        }
        PlantArg::Ideal => (
            cli_study::run_ideal(&trace, &cfg, &mech, &mut progress)?,
            None,
        ),
    };
    pb.finish_and_clear();
    let summary = result.summary();
    // the unreachable_ticks criterion counts them on every run; --check-reach reports them
    let reach_report = cli_mechanism::check_reach(&mech, &result);
    let reach = check_reach.then_some(&reach_report);
    let ev = eval::evaluate(
        &result,
        twin_report.as_ref(),
        &cfg,
        &mech,
        criteria.thresholds,
    )?;
    let outcome = eval::outcome(
        &result,
        twin_report.as_ref(),
        &reach_report,
        ev.fidelity.clone(),
        ev.workspace.clone(),
    );
    let verdict = criteria.verdict(&outcome, &scope);
    let mut doc = serde_json::json!({
        "scenario": scen.name,
        "scenario_file": scen.path,
        "plant": summary.plant,
        "summary": summary,
        "reach": reach,
        "fidelity": ev.fidelity,
        "workspace": ev.workspace,
        "check": verdict,
        "figures": eval::figures(&outcome),
        "no_faults": opts.no_faults,
    });
    // the twin's figures sit beside the summary: collisions, breaches, max_tracking_error_m,
    // max_loop_closure_error_m, realtime_factor, time_*_s
    if let (Some(rep), Some(obj)) = (&twin_report, doc.as_object_mut()) {
        if let serde_json::Value::Object(fields) = serde_json::to_value(rep)? {
            obj.extend(fields);
        }
    }
    let written = write_run_folder(
        out,
        &scen,
        &cfg,
        &result,
        twin_report.as_ref(),
        &ev,
        &mech,
        &doc,
    )?
    .commit()?;
    print_summary(&scen.name, &summary);
    if let Some(t) = &twin_report {
        println!(
            "twin: {} collisions, breaches {:?}, max tracking error {:.4} m, max loop-closure error {:.2e} m, {:.1}× real time",
            t.collisions, t.breaches, t.max_tracking_error_m, t.max_loop_closure_error_m, t.realtime_factor
        );
        let r: Vec<f64> = ev
            .fidelity
            .axes
            .iter()
            .filter_map(|a| a.twin_vs_ideal.map(|m| m.rmse))
            .collect();
        if let [fx, fy, fz, wx, wy, wz] = r[..] {
            println!("twin vs ideal, perceived RMSE: f̂x {fx:.4}, f̂y {fy:.4}, f̂z {fz:.4} m/s²; ω̂x {wx:.4}, ω̂y {wy:.4}, ω̂z {wz:.4} rad/s");
        }
    }
    if let Some(r) = &reach {
        println!(
            "reach ({}): {} of {} ticks commanded an unreachable pose {:?}, worst leg overshoot {:.4} m",
            r.urdf.display(),
            r.unreachable_ticks,
            r.ticks,
            r.ticks_by_kind,
            r.worst_leg_overshoot_m
        );
    }
    print_verdict(&verdict, &faults_line(&criteria, opts.no_faults));
    let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
    println!("wrote {}", names.join(", "));
    Ok(verdict.passed)
}

/// What `run` injected, in words.
fn faults_line(criteria: &eval::Criteria, no_faults: bool) -> String {
    match (criteria.faults.is_empty(), no_faults) {
        (true, _) => String::new(),
        (false, true) => format!(
            " (run clean: --no-faults left out {})",
            criteria.faults.join(", ")
        ),
        (false, false) => format!(" (faults injected: {})", criteria.faults.join(", ")),
    }
}

/// The verdict of a run: PASS/FAIL with why, then each failure and what was not assessed.
pub fn print_verdict(v: &eval::Verdict, note: &str) {
    let word = if v.passed { "PASS" } else { "FAIL" };
    println!("check: {word} — {}{note}", v.why());
    for f in &v.failures {
        println!("  failed: {} — {}", f.criterion, f.message);
    }
    for n in &v.not_assessed {
        println!("  not assessed: {} — {}", n.criterion, n.reason);
    }
}

/// A run folder: `timeseries.csv`, `events.json` (twin runs), `run.mcap` and `summary.json`
/// (`doc`), each written as a `.part` and sealed; the caller commits the set (renames them
/// together).
#[allow(clippy::too_many_arguments)]
pub fn write_run_folder(
    out: &Path,
    scen: &Scenario,
    cfg: &CueingConfig,
    result: &cueing::RunResult,
    twin_report: Option<&twin::TwinRun>,
    ev: &eval::Evaluation,
    mech: &mechanism::Mechanism,
    doc: &serde_json::Value,
) -> Result<output::OutputSet> {
    let mut files = output::OutputSet::new();
    files.add_with(&out.join("timeseries.csv"), |csv| match twin_report {
        Some(rep) => result.write_timeseries_csv_with(
            csv,
            &cli_twin::leg_columns(),
            &cli_twin::leg_rows(rep),
        ),
        None => result.write_timeseries_csv(csv),
    })?;
    if let Some(rep) = twin_report {
        let text = serde_json::to_string_pretty(&rep.events)?;
        files.add(&out.join("events.json"), text.as_bytes())?;
    }
    // a live session's statistics travel in the recording too
    let documents: Vec<(&str, String)> = doc
        .get("live")
        .map(|live| ("live", live.to_string()))
        .into_iter()
        .collect();
    eval::recording::record_run(
        &files.stage(&out.join("run.mcap"))?,
        &eval::recording::RunRecording {
            scenario: &scen.name,
            scenario_file: &scen.path,
            plant: result.plant,
            cfg,
            result,
            twin: twin_report,
            signals: &ev.signals,
            ideal_states: ev.ideal_states.as_deref(),
            mech,
            documents: &documents,
        },
    )?;
    files.add(
        &out.join("summary.json"),
        serde_json::to_string_pretty(doc)?.as_bytes(),
    )?;
    files.seal()?;
    Ok(files)
}

fn cmd_report(dir: &Path, urdf: Option<&Path>) -> Result<()> {
    let mech = cli_mechanism::load_for_run(urdf, dir)?;
    let r = report::write_report(dir, &mech)?;
    println!(
        "wrote {}: {} plots, {} key frames, video {}, adapter {}",
        r.path.display(),
        r.plots,
        r.key_frames,
        if r.video_embedded {
            "embedded"
        } else {
            "absent"
        },
        r.adapter.as_deref().unwrap_or("none")
    );
    Ok(())
}

fn cmd_inspect(file: &Path) -> Result<()> {
    let i = record::inspect(file)?;
    println!(
        "{}: {:.3} s to {:.3} s, {} chunks, valid summary and chunk indices",
        file.display(),
        i.start_ns as f64 * 1e-9,
        i.end_ns as f64 * 1e-9,
        i.chunks
    );
    println!("| topic | schema | encoding | messages |\n|---|---|---|---|");
    for c in &i.channels {
        println!(
            "| {} | {} | {} | {} |",
            c.topic, c.schema, c.encoding, c.messages
        );
    }
    println!("attachments: {}", i.attachments.join(", "));
    println!("metadata: {}", i.metadata.join(", "));
    Ok(())
}

fn print_summary(name: &str, s: &RunSummary) {
    let strategy = s.strategy.map_or("-", |st| st.name());
    let mca = match s.mca {
        Mca::Mpc => "mpc",
        Mca::Classical => "classical",
        Mca::Scripted => "scripted",
    };
    let knowledge = serde_json::to_value(s.knowledge)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default();
    println!(
        "{name}: {mca} / {strategy} ({knowledge}), plant lag {} s, {:.1} s, {} ticks",
        s.plant_lag_s, s.duration_s, s.ticks
    );
    println!("| cue | RMSE | max err | corr |");
    println!("|---|---|---|---|");
    for f in &s.fidelity {
        let corr = f.correlation.map_or("-".into(), |c| format!("{c:.3}"));
        println!(
            "| {} [{}] | {:.4} | {:.4} | {corr} |",
            f.axis.name(),
            f.axis.unit(),
            f.rmse,
            f.max_abs_error
        );
    }
    println!("| DOF | peak pos | pos/limit | vel/limit | acc/limit |");
    println!("|---|---|---|---|---|");
    for w in &s.workspace {
        println!(
            "| {} | {:.4} {} | {:.2} | {:.2} | {:.2} |",
            w.dof.name(),
            w.max_abs_position,
            w.dof.unit(),
            w.position_fraction,
            w.velocity_fraction,
            w.acceleration_fraction
        );
    }
    println!(
        "QPs: {} solved, {} infeasible, {} iteration-limit, {} numerical; fallbacks: {} shifted plan, {} braking",
        s.qp.solved, s.qp.infeasible, s.qp.iteration_limit, s.qp.numerical_error, s.qp.fallback_shifted_plan, s.qp.fallback_braking
    );
    println!(
        "tick solver iterations: median {:.0}, p99 {:.0}, max {:.0} (budget {}, {} ticks over); limit-violation ticks: {}",
        s.tick_iterations.median, s.tick_iterations.p99, s.tick_iterations.max, s.tick_iteration_budget, s.solver_budget_misses, s.limit_violation_ticks
    );
    println!(
        "tick solve time (wall clock, varies with load): median {:.3} ms, p99 {:.3} ms, max {:.3} ms (budget {} ms, {} over)",
        s.tick_solve_time_ms.median, s.tick_solve_time_ms.p99, s.tick_solve_time_ms.max, s.tick_budget_ms, s.wall_clock_deadline_misses
    );
}
