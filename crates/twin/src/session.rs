//! One closed-loop run on the twin, optionally with the ideal plant in its own closed loop
//! beside it (`--plant both`), and the parsing of fault specifications.

use std::collections::BTreeMap;
use std::time::Instant;

use cueing::{CueingConfig, CueingError, PlantTick, RunResult};
use mechanism::Mechanism;
use scenario::VehicleTrace;

use crate::{BreachKind, Event, Fault, TwinConfig, TwinError, TwinPlant};

/// Why a fault specification was refused.
#[derive(Debug, thiserror::Error)]
#[error("fault `{text}`: {problem}; write KIND@TIME with KIND one of leg_stall:N, leg_runaway:N (N = 1…6), command_freeze, rail_brake:x|y, e.g. leg_stall:3@12.5")]
pub struct FaultSpecError {
    pub text: String,
    pub problem: String,
}

/// Parses `leg_stall:N@T`, `leg_runaway:N@T`, `command_freeze@T`, `rail_brake:x@T` (T in
/// seconds into the run).
pub fn parse_fault(text: &str) -> Result<(Fault, f64), FaultSpecError> {
    let err = |problem: String| FaultSpecError {
        text: text.to_string(),
        problem,
    };
    let (kind, time) = text
        .split_once('@')
        .ok_or_else(|| err("missing @TIME".into()))?;
    let t: f64 = time
        .parse()
        .ok()
        .filter(|t: &f64| t.is_finite() && *t >= 0.0)
        .ok_or_else(|| err(format!("`{time}` is not a time in seconds")))?;
    let (name, arg) = kind
        .split_once(':')
        .map_or((kind, None), |(a, b)| (a, Some(b)));
    let leg = |arg: Option<&str>| {
        arg.and_then(|a| a.parse().ok())
            .filter(|n| (1..=6).contains(n))
            .ok_or_else(|| err("the leg must be 1…6".into()))
    };
    let fault = match name {
        "leg_stall" => Fault::LegStall(leg(arg)?),
        "leg_runaway" => Fault::LegRunaway(leg(arg)?),
        "command_freeze" => Fault::CommandFreeze,
        "rail_brake" => match arg {
            Some("x") => Fault::RailBrake(0),
            Some("y") => Fault::RailBrake(1),
            _ => return Err(err("rail_brake takes x or y".into())),
        },
        _ => return Err(err(format!("unknown fault `{name}`"))),
    };
    Ok((fault, t))
}

/// The first fault that starts at or after the run's last tick, with its time and the run's end
/// (s): such a fault (e.g. cut off by a shortened run) would silently test nothing.
pub fn fault_after_end(faults: &[(Fault, f64)], trace: &VehicleTrace) -> Option<(Fault, f64, f64)> {
    let end_s = trace.len().saturating_sub(1) as f64 * trace.ts_s;
    faults
        .iter()
        .find(|(_, t)| *t >= end_s)
        .map(|&(f, t)| (f, t, end_s))
}

/// What a twin run adds to the closed loop's [`RunResult`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct TwinRun {
    pub collisions: usize,
    /// Events by kind.
    pub breaches: BTreeMap<String, usize>,
    pub max_tracking_error_m: f64,
    pub max_loop_closure_error_m: f64,
    /// Simulated seconds per wall-clock second, for the whole closed loop.
    pub realtime_factor: f64,
    /// Wall-clock shares of the run, s: Rapier's step, servo models, monitor, MPC solves.
    pub time_physics_s: f64,
    pub time_servo_s: f64,
    pub time_monitor_s: f64,
    pub time_mpc_solve_s: f64,
    pub wall_s: f64,
    #[serde(skip)]
    pub events: Vec<Event>,
    /// Per tick: the six leg lengths (m) then the six actuator forces (N, over the tick's last
    /// physics step, positive pushing the leg longer).
    #[serde(skip)]
    pub leg_log: Vec<[f64; 12]>,
    /// Per tick: the X and Y rail drives' forces (N, over the tick's last physics step, positive
    /// driving the carriage towards +x / +y).
    #[serde(skip)]
    pub rail_log: Vec<[f64; 2]>,
    /// Link names, and per tick every link's world pose (the twin's bodies).
    #[serde(skip)]
    pub link_names: Vec<String>,
    #[serde(skip)]
    pub link_log: Vec<Vec<nalgebra::Isometry3<f64>>>,
    /// `both`: the ideal plant's state and cue per tick, from its own closed loop (its own MCA
    /// fed the same vehicle motion), so it stays the fault-free reference under twin faults.
    #[serde(skip)]
    pub ideal_ticks: Option<Vec<PlantTick>>,
    /// A replay with stop-on-breach: when the safe stop took over, s into the run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stopped_at_s: Option<f64>,
}

/// Runs the closed loop on the twin built from `mech` (the MPC reads the twin's measured
/// state), with `faults` scheduled at their times into the run; `both` also runs the ideal
/// plant in a closed loop of its own (its own MCA instance on the same vehicle motion): fed the
/// twin's commands instead, it would follow a faulted twin's MCA out of any workspace.
pub fn run_closed_loop(
    trace: &VehicleTrace,
    cfg: &CueingConfig,
    mech: &Mechanism,
    faults: &[(Fault, f64)],
    both: bool,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(RunResult, TwinRun), TwinRunError> {
    let ideal = if both {
        let mut plant = cueing::plant::IdealPlant::new(cfg.plant_lag_s, trace.ts_s)?;
        Some(cueing::run_on(trace, cfg, &mut plant, mech, 0, &mut |_, _| {})?.0)
    } else {
        None
    };
    drive(trace, cfg, mech, faults, ideal, &mut |trace, plant| {
        Ok(cueing::run_on(trace, cfg, plant, mech, 0, progress)?.0)
    })
}

/// Executes given 8-DOF acceleration commands (one per tick of `trace`: an offline optimum,
/// an external MCA's output) on the twin, with the same servos, monitor and faults as a closed
/// loop; `ideal` is the ideal plant's run of the same commands, if wanted beside it. Commands
/// the machine cannot follow run on into its end stops and force limits, as on the real
/// machine — unless `stop_on_breach`: from the tick after the first breach on, every DOF is
/// braked to rest within its acceleration limit instead ([`TwinRun::stopped_at_s`]).
pub fn replay_commands(
    trace: &VehicleTrace,
    cfg: &CueingConfig,
    mech: &Mechanism,
    faults: &[(Fault, f64)],
    commands: &[[f64; 8]],
    ideal: Option<RunResult>,
    stop_on_breach: bool,
) -> Result<(RunResult, TwinRun), TwinRunError> {
    let max_acc = cueing::Dof::ALL.map(|d| cfg.limits.get(d).acceleration);
    let mut stopped_at_s = None;
    let (result, mut run) = drive(trace, cfg, mech, faults, ideal, &mut |trace, plant| {
        if !stop_on_breach {
            return Ok(cueing::replay(trace, cfg, commands, plant)?);
        }
        let mut stopping = StopOnBreach {
            twin: plant,
            max_acc_mps2: max_acc,
            tick: 0,
            stopped_at_s: None,
        };
        let r = cueing::replay(trace, cfg, commands, &mut stopping)?;
        stopped_at_s = stopping.stopped_at_s;
        Ok(r)
    })?;
    run.stopped_at_s = stopped_at_s;
    Ok((result, run))
}

/// The twin as a motion controller with a safe stop: once its monitor has seen a breach, the
/// setpoint generator brakes every DOF to rest, ahead of the command path (a frozen command
/// path cannot hold it up). The run's record keeps the commands the MCA sent; the stop shows
/// in the twin's states.
struct StopOnBreach<'a> {
    twin: &'a mut TwinPlant,
    max_acc_mps2: [f64; 8],
    tick: usize,
    stopped_at_s: Option<f64>,
}

impl cueing::Plant for StopOnBreach<'_> {
    fn measure(&self) -> cueing::PlatformState {
        self.twin.measure()
    }

    fn step(&mut self, cmd: &[f64; 8]) -> Result<PlantTick, CueingError> {
        if self.stopped_at_s.is_none() && !self.twin.events().is_empty() {
            self.stopped_at_s = Some(self.tick as f64 * self.twin.tick_s());
            self.twin.engage_safe_stop(self.max_acc_mps2);
        }
        self.tick += 1;
        self.twin.step(cmd)
    }

    fn name(&self) -> &'static str {
        self.twin.name()
    }
}

/// The twin of `mech` with `faults`, driven by `run`, packaged with its figures.
fn drive(
    trace: &VehicleTrace,
    cfg: &CueingConfig,
    mech: &Mechanism,
    faults: &[(Fault, f64)],
    ideal: Option<RunResult>,
    run: &mut dyn FnMut(&VehicleTrace, &mut TwinPlant) -> Result<RunResult, TwinRunError>,
) -> Result<(RunResult, TwinRun), TwinRunError> {
    let mut plant = plant_for(cfg, mech, faults, trace.ts_s)?;
    let start = Instant::now();
    let result = run(trace, &mut plant)?;
    let wall = start.elapsed().as_secs_f64();
    let run = package(plant, &result, wall, ideal);
    Ok((result, run))
}

/// The twin of `mech` settled at neutral, its monitor checking `cfg`'s DOF boxes, with
/// `faults` scheduled at their times into the run, for cueing ticks of `tick_s`.
pub fn plant_for(
    cfg: &CueingConfig,
    mech: &Mechanism,
    faults: &[(Fault, f64)],
    tick_s: f64,
) -> Result<TwinPlant, TwinError> {
    let l = &cfg.limits;
    let config = TwinConfig {
        dof_limits: Some([
            l.x.position,
            l.y.position,
            l.z.position,
            l.roll.position,
            l.pitch.position,
            l.yaw.position,
        ]),
        ..TwinConfig::default()
    };
    let mut plant = TwinPlant::new(mech, config, tick_s)?;
    for &(f, t) in faults {
        plant.inject(f, t);
    }
    Ok(plant)
}

/// A finished run's figures: `plant` after it executed `result` in `wall_s` seconds, and the
/// ideal plant's own run beside it, if any.
pub fn package(
    mut plant: TwinPlant,
    result: &RunResult,
    wall_s: f64,
    ideal: Option<RunResult>,
) -> TwinRun {
    let ideal_ticks = ideal.map(|ideal| {
        ideal
            .ticks
            .iter()
            .map(|t| PlantTick {
                state: t.platform,
                cue: t.sim_cue,
            })
            .collect()
    });
    let events = plant.events();
    let mut breaches = BTreeMap::new();
    for e in &events {
        *breaches.entry(e.kind.name().to_string()).or_insert(0) += 1;
    }
    let timing = plant.twin.timing;
    TwinRun {
        time_physics_s: timing.physics_s,
        time_servo_s: timing.servo_s,
        time_monitor_s: timing.monitor_s,
        time_mpc_solve_s: result
            .ticks
            .iter()
            .flat_map(|t| t.channels.iter())
            .map(|c| c.solve_time_s)
            .sum(),
        wall_s,
        collisions: events
            .iter()
            .filter(|e| e.kind == BreachKind::Collision)
            .count(),
        breaches,
        max_tracking_error_m: plant.max_tracking_error_m,
        max_loop_closure_error_m: plant.max_loop_gap_m,
        realtime_factor: result.ticks.len() as f64 * plant.tick_s() / wall_s.max(1e-9),
        events,
        leg_log: std::mem::take(&mut plant.leg_log),
        rail_log: std::mem::take(&mut plant.rail_log),
        link_names: plant
            .twin
            .link_poses()
            .into_iter()
            .map(|(n, _)| n)
            .collect(),
        link_log: std::mem::take(&mut plant.link_log),
        ideal_ticks,
        stopped_at_s: None,
    }
}

/// Why a twin run failed.
#[derive(Debug, thiserror::Error)]
pub enum TwinRunError {
    #[error(transparent)]
    Twin(#[from] TwinError),
    #[error(transparent)]
    Cueing(#[from] CueingError),
}
