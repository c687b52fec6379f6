//! Running the closed loop on the twin (`--plant twin|both`), fault parsing, and the twin's
//! report (events, breaches, tracking, loop closure, real-time factor).

use std::collections::BTreeMap;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use cueing::plant::IdealPlant;
use cueing::{CueingConfig, CueingError, Plant, PlantTick, PlatformState, RunResult};
use mechanism::Mechanism;
use scenario::VehicleTrace;
use twin::{Event, Fault, TwinConfig, TwinPlant};

/// `leg_stall:N@T`, `leg_runaway:N@T`, `command_freeze@T`, `rail_brake:x@T` (T in seconds).
pub fn parse_fault(text: &str) -> Result<(Fault, f64)> {
    let usage = "write KIND@TIME with KIND one of leg_stall:N, leg_runaway:N (N = 1…6), command_freeze, rail_brake:x|y, e.g. leg_stall:3@12.5";
    let (kind, time) = text
        .split_once('@')
        .with_context(|| format!("--fault `{text}`: missing @TIME; {usage}"))?;
    let t: f64 = time
        .parse()
        .ok()
        .filter(|t: &f64| t.is_finite() && *t >= 0.0)
        .with_context(|| format!("--fault `{text}`: `{time}` is not a time in seconds; {usage}"))?;
    let (name, arg) = kind
        .split_once(':')
        .map_or((kind, None), |(a, b)| (a, Some(b)));
    let leg = |arg: Option<&str>| -> Result<usize> {
        let n: usize = arg
            .and_then(|a| a.parse().ok())
            .filter(|n| (1..=6).contains(n))
            .with_context(|| format!("--fault `{text}`: the leg must be 1…6; {usage}"))?;
        Ok(n)
    };
    let fault = match name {
        "leg_stall" => Fault::LegStall(leg(arg)?),
        "leg_runaway" => Fault::LegRunaway(leg(arg)?),
        "command_freeze" => Fault::CommandFreeze,
        "rail_brake" => match arg {
            Some("x") => Fault::RailBrake(0),
            Some("y") => Fault::RailBrake(1),
            _ => bail!("--fault `{text}`: rail_brake takes x or y; {usage}"),
        },
        _ => bail!("--fault `{text}`: unknown fault `{name}`; {usage}"),
    };
    Ok((fault, t))
}

/// The twin in the loop, with the ideal plant fed the same commands beside it (`--plant both`).
struct SideBySide {
    twin: TwinPlant,
    ideal: Option<IdealPlant>,
    ideal_cues: Vec<[f64; 6]>,
}

impl Plant for SideBySide {
    fn measure(&self) -> PlatformState {
        self.twin.measure()
    }

    fn step(&mut self, cmd: &[f64; 8]) -> Result<PlantTick, CueingError> {
        if let Some(ideal) = &mut self.ideal {
            self.ideal_cues.push(Plant::step(ideal, cmd)?.cue);
        }
        self.twin.step(cmd)
    }

    fn name(&self) -> &'static str {
        "twin"
    }
}

/// What the twin adds to `summary.json`.
#[derive(Debug, serde::Serialize)]
pub struct TwinReport {
    pub collisions: usize,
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
    /// `--plant both`: RMSE between the twin's and the ideal plant's perceived cues, per axis
    /// (f_x, f_y, f_z − g in m/s²; ω_x, ω_y, ω_z in rad/s).
    pub twin_vs_ideal_perceived_rmse: Option<[f64; 6]>,
    #[serde(skip)]
    pub events: Vec<Event>,
    #[serde(skip)]
    pub leg_log: Vec<[f64; 12]>,
}

pub fn run_twin(
    trace: &VehicleTrace,
    cfg: &CueingConfig,
    mech: &Mechanism,
    faults: &[(Fault, f64)],
    both: bool,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(RunResult, TwinReport)> {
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
    let mut plant = SideBySide {
        twin: TwinPlant::new(mech, config, trace.ts_s)?,
        ideal: if both {
            Some(IdealPlant::new(cfg.plant_lag_s, trace.ts_s)?)
        } else {
            None
        },
        ideal_cues: Vec::new(),
    };
    for &(f, t) in faults {
        plant.twin.inject(f, t);
    }
    let start = Instant::now();
    let result = cueing::run_on(trace, cfg, &mut plant, 0, progress)?.0;
    let wall = start.elapsed().as_secs_f64();
    let events = plant.twin.events();
    let mut breaches = BTreeMap::new();
    for e in &events {
        *breaches.entry(e.kind.name().to_string()).or_insert(0) += 1;
    }
    let twin_vs_ideal = if both {
        let mut per = vestibular::Perception::new(&cfg.vestibular.model(), trace.ts_s)?;
        let mut sq = [0.0; 6];
        for (tick, cue) in result.ticks.iter().zip(&plant.ideal_cues) {
            let (f, w) = per.step([cue[0], cue[1], cue[2]], [cue[3], cue[4], cue[5]]);
            let ideal = [f[0], f[1], f[2], w[0], w[1], w[2]];
            for a in 0..6 {
                sq[a] += (tick.sim_perceived[a] - ideal[a]).powi(2);
            }
        }
        let n = result.ticks.len().max(1) as f64;
        Some(sq.map(|s| (s / n).sqrt()))
    } else {
        None
    };
    let timing = plant.twin.twin.timing;
    let report = TwinReport {
        time_physics_s: timing.physics_s,
        time_servo_s: timing.servo_s,
        time_monitor_s: timing.monitor_s,
        time_mpc_solve_s: result
            .ticks
            .iter()
            .flat_map(|t| t.channels.iter())
            .map(|c| c.solve_time_s)
            .sum(),
        wall_s: wall,
        collisions: events
            .iter()
            .filter(|e| e.kind == twin::BreachKind::Collision)
            .count(),
        breaches,
        max_tracking_error_m: plant.twin.max_tracking_error_m,
        max_loop_closure_error_m: plant.twin.max_loop_gap_m,
        realtime_factor: result.ticks.len() as f64 * trace.ts_s / wall.max(1e-9),
        twin_vs_ideal_perceived_rmse: twin_vs_ideal,
        events,
        leg_log: std::mem::take(&mut plant.twin.leg_log),
    };
    Ok((result, report))
}

pub fn leg_columns() -> Vec<String> {
    let mut h: Vec<String> = (1..=6).map(|i| format!("twin_leg{i}_length_m")).collect();
    h.extend((1..=6).map(|i| format!("twin_leg{i}_force_n")));
    h
}

pub fn leg_rows(report: &TwinReport) -> Vec<Vec<f64>> {
    report.leg_log.iter().map(|r| r.to_vec()).collect()
}

pub fn physics_dt_s() -> f64 {
    TwinConfig::default().physics_dt_s
}
