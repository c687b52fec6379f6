//! An external MCA's commands: read from a command file — CSV ([`scenario::commands`]) or a
//! recording's `/dofs/command` channel (what `cuetwin run` writes) — resampled to the tick, and
//! executed on the plants like any run's commands.

use std::path::Path;

use cueing::plant::IdealPlant;
use cueing::{CueingConfig, RunResult};
use mechanism::Mechanism;
use scenario::commands::DOF_NAMES;
use scenario::{CommandSamples, CommandTrace, Scenario, VehicleTrace};
use serde_json::Value;
use twin::{Fault, TwinRun};

use crate::check::Criteria;
use crate::EvalError;

/// The recording channel of commanded accelerations (one message per tick, a number per DOF).
pub const COMMAND_TOPIC: &str = "/dofs/command";

/// Reads a command file at tick `ts_s`: `.mcap` recordings by their `/dofs/command` channel
/// (else the first `/dofs/*` channel with positions and velocities), anything else as CSV.
pub fn load(path: &Path, ts_s: f64) -> Result<CommandTrace, EvalError> {
    let is_mcap = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
    if !is_mcap {
        return Ok(CommandTrace::load_csv(path, ts_s)?);
    }
    let p = record::Playback::read(path)?;
    let bad = |problem: String| EvalError::Io {
        path: path.to_path_buf(),
        problem,
    };
    let numbers = |m: &Value, topic: &str, t: f64| -> Result<[f64; 8], EvalError> {
        let mut out = [0.0; 8];
        for (o, name) in out.iter_mut().zip(DOF_NAMES) {
            *o = m[name].as_f64().ok_or_else(|| {
                bad(format!(
                    "{topic} at {t:.3} s has no number `{name}`; fix: record every DOF of the command"
                ))
            })?;
        }
        Ok(out)
    };
    if let Some(msgs) = p.topics.get(COMMAND_TOPIC) {
        let acc = msgs
            .iter()
            .map(|(t, m)| numbers(m, COMMAND_TOPIC, *t))
            .collect::<Result<_, _>>()?;
        return Ok(CommandTrace::from_samples(
            &channel_origin(path, COMMAND_TOPIC),
            &rebased(msgs),
            CommandSamples::Accelerations(acc),
            ts_s,
        )?);
    }
    let states = p
        .topics
        .iter()
        .find(|(topic, m)| {
            topic.starts_with("/dofs/")
                && m.first()
                    .is_some_and(|(_, v)| v["position"].is_object() && v["velocity"].is_object())
        })
        .ok_or_else(|| {
            let topics: Vec<&str> = p.topics.keys().map(String::as_str).collect();
            bad(format!(
                "no {COMMAND_TOPIC} channel and no /dofs/* channel of positions and velocities (it has {topics:?}); fix: replay a recording written by `cuetwin run`, or a command CSV"
            ))
        })?;
    let (topic, msgs) = states;
    let pos = msgs
        .iter()
        .map(|(t, m)| numbers(&m["position"], topic, *t))
        .collect::<Result<_, _>>()?;
    let vel = msgs
        .iter()
        .map(|(t, m)| numbers(&m["velocity"], topic, *t))
        .collect::<Result<_, _>>()?;
    Ok(CommandTrace::from_samples(
        &channel_origin(path, topic),
        &rebased(msgs),
        CommandSamples::PositionsVelocities(pos, vel),
        ts_s,
    )?)
}

/// A recording's channel as the origin its errors name: `file.mcap:/dofs/command`.
fn channel_origin(path: &Path, topic: &str) -> std::path::PathBuf {
    std::path::PathBuf::from(format!("{}:{topic}", path.display()))
}

/// Message times from the channel's first (tools that stamp wall-clock time start at 0 too;
/// cuetwin's own recordings already do).
fn rebased(msgs: &[(f64, Value)]) -> Vec<f64> {
    let t0 = msgs.first().map_or(0.0, |(t, _)| *t);
    msgs.iter().map(|(t, _)| t - t0).collect()
}

/// The criteria of a replay: with a vehicle scenario, the scenario's as `check` judges it (the
/// built-in criteria beneath its suite's and its own); without one, the built-in criteria
/// alone (fidelity has no reference to be judged by, and no suite near the command file
/// applies).
pub fn replay_criteria(
    vehicle: Option<&Scenario>,
    commands_file: &Path,
) -> Result<Criteria, EvalError> {
    match vehicle {
        Some(scen) => crate::suite::criteria_for(scen),
        None => crate::suite::criteria_of(
            &crate::check::builtin(),
            &format!("{} (replay defaults)", commands_file.display()),
        ),
    }
}

/// The vehicle motion the commands from `commands_file` are judged against: the scenario's
/// first ticks, as many as there are commands (an error if the scenario is shorter).
pub fn vehicle_for(
    commands: &CommandTrace,
    commands_file: &Path,
    scen: &Scenario,
) -> Result<VehicleTrace, EvalError> {
    let v = &scen.vehicle;
    if v.len() < commands.len() {
        return Err(EvalError::Check {
            origin: scen.path.display().to_string(),
            field: "commands".into(),
            problem: format!(
                "{} runs {} ticks ({} s), the vehicle motion only {} ticks ({} s)",
                commands_file.display(),
                commands.len(),
                commands.duration_s(),
                v.len(),
                v.duration_s()
            ),
            fix: "give a vehicle motion at least as long as the command file, or cut the file"
                .into(),
        });
    }
    Ok(v.first(commands.len()))
}

/// Executes the commands on the twin (servos, monitor, `faults`), and with `beside` on the
/// ideal plant too; `stop_on_breach`: from the twin's first breach on, the commands are
/// replaced by a controlled stop (see [`twin::replay_commands`]).
pub fn execute(
    trace: &VehicleTrace,
    cfg: &CueingConfig,
    mech: &Mechanism,
    faults: &[(Fault, f64)],
    commands: &CommandTrace,
    beside: bool,
    stop_on_breach: bool,
) -> Result<(RunResult, TwinRun), EvalError> {
    let ideal = if beside {
        let mut plant = IdealPlant::new(0.0, trace.ts_s)?;
        Some(cueing::replay(trace, cfg, &commands.accel, &mut plant)?)
    } else {
        None
    };
    Ok(twin::replay_commands(
        trace,
        cfg,
        mech,
        faults,
        &commands.accel,
        ideal,
        stop_on_breach,
    )?)
}
