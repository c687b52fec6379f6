//! `cuetwin replay`: an external MCA's 8-DOF commands executed on the twin (and the ideal
//! plant beside it), judged like any run: events, criteria, fidelity against the vehicle
//! motion when one is given, recording, render, report.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use scenario::Scenario;

#[derive(clap::Args, Clone)]
pub struct ReplayArgs {
    /// The command file: CSV (`t_s` and per DOF positions, positions and velocities, or
    /// accelerations; see the README) or a recording (`.mcap`) with a `/dofs/command` channel.
    commands: PathBuf,
    /// The vehicle motion the commands cue: a scenario file (its `[check]` criteria apply),
    /// or a vehicle CSV (`t,f_x,f_y,f_z,w_x,w_y,w_z` at 100 Hz); fidelity is measured
    /// against it. Without it fidelity is not assessed.
    #[arg(long)]
    vehicle: Option<PathBuf>,
    /// `twin`, or `both`: the ideal platform executes the commands too.
    #[arg(long, value_enum, default_value = "twin")]
    plant: ReplayPlant,
    /// Output folder (timeseries.csv, events.json, run.mcap, summary.json).
    #[arg(long, default_value = "out/replay")]
    out: PathBuf,
    /// Inject a fault into the twin: KIND@TIME (as `run --fault`; repeatable).
    #[arg(long = "fault", value_name = "KIND@TIME")]
    faults: Vec<String>,
    /// From the first breach on, brake every DOF to rest instead of following the commands
    /// (by default the run goes on into the end stops and force limits, as the machine would).
    #[arg(long)]
    stop_on_breach: bool,
    #[command(flatten)]
    render: crate::cli_render::RenderAfter,
    /// The mechanism of the twin.
    #[arg(long)]
    urdf: Option<PathBuf>,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ReplayPlant {
    Twin,
    Both,
}

/// The vehicle side of a replay: a scenario, or a vehicle standing still named after the
/// command file (fidelity then not assessed).
fn vehicle_scenario(args: &ReplayArgs) -> Result<(Scenario, bool)> {
    match &args.vehicle {
        Some(p) => Ok((
            Scenario::load_vehicle(crate::cli_scenarios::resolve(p))?,
            true,
        )),
        None => {
            let name = args
                .commands
                .file_stem()
                .map_or("commands".into(), |s| s.to_string_lossy().into_owned());
            let still = scenario::VehicleTrace::still(1, 1.0 / scenario::DEFAULT_SAMPLE_RATE_HZ);
            let scen = Scenario::bare(
                name,
                &args.commands,
                "external commands, no vehicle motion",
                still,
            );
            Ok((scen, false))
        }
    }
}

/// An external MCA's run on the twin (a replay, a live session), ready to be judged.
pub struct ExternalRun<'a> {
    pub scen: &'a Scenario,
    pub cfg: &'a cueing::CueingConfig,
    pub mech: &'a mechanism::Mechanism,
    pub result: &'a cueing::RunResult,
    pub twin: &'a twin::TwinRun,
    /// Whether a vehicle motion was given to measure fidelity against.
    pub assessed: bool,
    pub criteria: &'a eval::check::Criteria,
    /// Whose MCA made the commands: "external" (a replay, a command session), or "cuetwin"
    /// (a live session fed vehicle motion runs cuetwin's own MCA).
    pub mca: &'static str,
    /// What the run could be judged on ([`eval::Scope`]).
    pub scope: eval::Scope,
}

/// What judging an external run gave, and the files written.
pub struct Judged {
    pub ev: eval::Evaluation,
    pub verdict: eval::Verdict,
    pub reach: crate::cli_mechanism::ReachReport,
    pub written: Vec<PathBuf>,
}

/// Judges `run` like any run (fidelity when assessed, workspace, criteria, reach) and writes
/// its folder to `out`; `source` is the summary's key and value for where the commands came
/// from.
pub fn judge_and_write(
    out: &Path,
    run: &ExternalRun,
    source: (&str, serde_json::Value),
) -> Result<Judged> {
    let ExternalRun {
        scen,
        cfg,
        mech,
        result,
        twin,
        assessed,
        criteria,
        mca,
        ..
    } = *run;
    let ev = eval::evaluate(result, Some(twin), cfg, mech, criteria.thresholds)?;
    let reach = crate::cli_mechanism::check_reach(mech, result);
    let outcome = eval::outcome(
        result,
        Some(twin),
        &reach,
        ev.fidelity.clone(),
        ev.workspace.clone(),
    );
    let verdict = criteria.verdict(&outcome, &run.scope);
    let mut summary = serde_json::to_value(result.summary())?;
    if mca == "external" {
        // no cuetwin MCA made these commands: no strategy, no QP backend
        summary["mca"] = "external".into();
        summary["knowledge"] = "external".into();
        summary["strategy"] = serde_json::Value::Null;
        summary["qp_backend"] = serde_json::Value::Null;
    }
    let mut doc = serde_json::json!({
        "scenario": scen.name,
        "scenario_file": scen.path,
        "plant": if twin.ideal_ticks.is_some() { "both" } else { "twin" },
        "mca": mca,
        "knowledge": summary["knowledge"].clone(),
        "fidelity_assessed": assessed,
        "summary": summary,
        "reach": reach,
        "fidelity": if assessed { serde_json::to_value(&ev.fidelity)? } else { serde_json::Value::Null },
        "workspace": ev.workspace,
        "check": verdict,
        "figures": eval::figures(&outcome),
    });
    if let (serde_json::Value::Object(fields), Some(obj)) =
        (serde_json::to_value(twin)?, doc.as_object_mut())
    {
        obj.extend(fields);
        obj.insert(source.0.to_string(), source.1);
    }
    let written =
        crate::write_run_folder(out, scen, cfg, result, Some(twin), &ev, mech, &doc)?.commit()?;
    Ok(Judged {
        ev,
        verdict,
        reach,
        written,
    })
}

/// `replay`: true when its verdict passed.
pub fn run(args: &ReplayArgs) -> Result<bool> {
    args.render.check()?;
    let args = &ReplayArgs {
        commands: crate::cli_scenarios::resolve(&args.commands),
        ..args.clone()
    };
    output::clear_outputs(&args.out, &eval::RUN_OUTPUTS)?;
    let (scen, assessed) = vehicle_scenario(args)?;
    let cfg = cueing::CueingConfig::from_table(&scen.cueing)
        .with_context(|| format!("{}: [cueing]", scen.path.display()))?;
    let ts = 1.0 / scen.sample_rate_hz;
    let commands = eval::commands::load(&args.commands, ts)?;
    let trace = if assessed {
        eval::commands::vehicle_for(&commands, &args.commands, &scen)?
    } else {
        scenario::VehicleTrace::still(commands.len(), ts)
    };
    let faults: Vec<_> = args
        .faults
        .iter()
        .map(|f| crate::cli_twin::parse_fault(f))
        .collect::<Result<_>>()?;
    crate::cli_twin::faults_inside(&faults, &trace, "--fault")?;
    let mech = crate::cli_mechanism::load(args.urdf.as_deref())?;
    let criteria = eval::commands::replay_criteria(assessed.then_some(&scen), &args.commands)?;
    let (result, twin_run) = eval::commands::execute(
        &trace,
        &cfg,
        &mech,
        &faults,
        &commands,
        args.plant == ReplayPlant::Both,
        args.stop_on_breach,
    )?;
    let commands_doc = serde_json::json!({
        "file": args.commands,
        "form": commands.form.name(),
        "ticks": commands.len(),
        "ignored_columns": commands.ignored_columns,
        "stop_on_breach": args.stop_on_breach,
    });
    let run = ExternalRun {
        scen: &scen,
        cfg: &cfg,
        mech: &mech,
        result: &result,
        twin: &twin_run,
        assessed,
        criteria: &criteria,
        mca: "external",
        // commands shorter than the vehicle motion cue only its first part
        scope: eval::Scope {
            shortened: assessed && trace.len() < scen.vehicle.len(),
            ..Default::default()
        },
    };
    let Judged {
        ev,
        verdict,
        reach,
        written,
    } = judge_and_write(&args.out, &run, ("commands", commands_doc))?;
    print_outcome(args, &commands, &twin_run, &reach, assessed, &ev);
    crate::print_verdict(&verdict, "");
    let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
    println!("wrote {}", names.join(", "));
    args.render.apply(
        &args.out,
        args.urdf.as_deref(),
        args.plant == ReplayPlant::Both,
    )?;
    Ok(verdict.passed)
}

fn print_outcome(
    args: &ReplayArgs,
    commands: &scenario::CommandTrace,
    t: &twin::TwinRun,
    reach: &crate::cli_mechanism::ReachReport,
    assessed: bool,
    ev: &eval::Evaluation,
) {
    println!(
        "{}: {} ticks of {} commands ({:.2} s){}",
        args.commands.display(),
        commands.len(),
        commands.form.name(),
        commands.duration_s(),
        if commands.ignored_columns.is_empty() {
            String::new()
        } else {
            format!(", columns ignored: {}", commands.ignored_columns.join(" "))
        }
    );
    println!(
        "twin: {} collisions, breaches {:?}, max tracking error {:.4} m, {:.1}× real time{}",
        t.collisions,
        t.breaches,
        t.max_tracking_error_m,
        t.realtime_factor,
        t.stopped_at_s
            .map_or(String::new(), |s| format!(", safe stop from {s:.2} s"))
    );
    println!(
        "reach: {} of {} ticks commanded an unreachable pose {:?}",
        reach.unreachable_ticks, reach.ticks, reach.ticks_by_kind
    );
    if assessed {
        for a in ev.fidelity.axes.iter().take(2) {
            if let Some(m) = &a.twin_vs_vehicle {
                println!(
                    "{} twin vs vehicle (perceived): RMSE {:.4} m/s², correlation {}",
                    a.axis,
                    m.rmse,
                    m.correlation.map_or("n/a".into(), |c| format!("{c:.3}"))
                );
            }
        }
    } else {
        println!("fidelity not assessed: no --vehicle given (safety only)");
    }
}
