//! An external MCA's commands: read from a command file — CSV ([`scenario::commands`]) or a
//! recording's `/dofs/command` channel (what `cuetwin run` writes) — resampled to the tick, and
//! executed on the plants like any run's commands.

use std::path::Path;

use cueing::plant::IdealPlant;
use cueing::{CueingConfig, RunResult};
use mechanism::Mechanism;
use scenario::commands::DOF_NAMES;
use scenario::{CommandSamples, CommandTrace, Scenario, VehicleTrace, STANDARD_GRAVITY_MPS2};
use serde_json::Value;
use twin::{Fault, TwinRun};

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
        let times: Vec<f64> = msgs.iter().map(|(t, _)| *t).collect();
        let acc = msgs
            .iter()
            .map(|(t, m)| numbers(m, COMMAND_TOPIC, *t))
            .collect::<Result<_, _>>()?;
        return Ok(CommandTrace::from_samples(
            path,
            &times,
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
    let times: Vec<f64> = msgs.iter().map(|(t, _)| *t).collect();
    let pos = msgs
        .iter()
        .map(|(t, m)| numbers(&m["position"], topic, *t))
        .collect::<Result<_, _>>()?;
    let vel = msgs
        .iter()
        .map(|(t, m)| numbers(&m["velocity"], topic, *t))
        .collect::<Result<_, _>>()?;
    Ok(CommandTrace::from_samples(
        path,
        &times,
        CommandSamples::PositionsVelocities(pos, vel),
        ts_s,
    )?)
}

/// Safety is what a replay is for: no collision and no breach, unless the scenario's own
/// `[check]` says otherwise (its keys win).
pub fn with_safety_criteria(check: &mut toml::Table) {
    check.entry("collisions").or_insert(toml::Value::Integer(0));
    check
        .entry("breaches")
        .or_insert(toml::Value::Array(Vec::new()));
}

/// A vehicle standing still for `n` ticks: what a replay without a vehicle is measured against
/// (its fidelity is then not assessed).
pub fn still_vehicle(n: usize, ts_s: f64) -> VehicleTrace {
    VehicleTrace {
        ts_s,
        specific_force_mps2: vec![[0.0, 0.0, STANDARD_GRAVITY_MPS2]; n],
        angular_rate_radps: vec![[0.0; 3]; n],
        speed_mps: vec![0.0; n],
    }
}

/// The vehicle motion the commands are judged against: the scenario's first ticks, as many as
/// there are commands (an error if the scenario is shorter).
pub fn vehicle_for(commands: &CommandTrace, scen: &Scenario) -> Result<VehicleTrace, EvalError> {
    let v = &scen.vehicle;
    if v.len() < commands.len() {
        return Err(EvalError::Check {
            origin: scen.path.display().to_string(),
            field: "commands".into(),
            problem: format!(
                "the commands run {:.2} s, the vehicle motion only {:.2} s",
                commands.duration_s(),
                v.duration_s()
            ),
            fix: "give a vehicle motion at least as long as the command file".into(),
        });
    }
    Ok(VehicleTrace {
        ts_s: v.ts_s,
        specific_force_mps2: v.specific_force_mps2[..commands.len()].to_vec(),
        angular_rate_radps: v.angular_rate_radps[..commands.len()].to_vec(),
        speed_mps: v.speed_mps[..commands.len()].to_vec(),
    })
}

/// Executes the commands on the twin (servos, monitor, `faults`), and with `beside` on the
/// ideal plant too; `stop_on_breach`: from the twin's first breach on, the commands are
/// replaced by a controlled stop.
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
