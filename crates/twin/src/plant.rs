//! The twin as a [`cueing::Plant`]: the 8-DOF acceleration command is integrated into a pose
//! and velocity setpoint (a motion system's setpoint generator), the servos track it for one
//! cueing tick, and the measured state and head cue come back. The setpoint is not re-anchored
//! on the measurement: doing so removes the servos' position feedback (measured here: the
//! platform then sags under its own weight without bound).

use cueing::{CueingError, Plant, PlantTick, PlatformState};
use mechanism::{Mechanism, Pose8};

use crate::{Fault, Twin, TwinConfig, TwinError, TwinMeasurement};

use mechanism::G_MPS2;

pub struct TwinPlant {
    pub twin: Twin,
    tick_s: f64,
    setpoint_pos: [f64; 8],
    setpoint_vel: [f64; 8],
    last: TwinMeasurement,
    last_cmd: [f64; 8],
    /// Once set, the safe stop: ahead of whatever is commanded or frozen.
    safe_stop: Option<SafeStop>,
    /// The servo-rate setpoint generator ([`TwinPlant::step_servo`]): physics steps into the
    /// current tick, the head's world velocity and the DOF rates when the tick began.
    servo_tick: Option<ServoTick>,
    /// Largest loop-closure gap seen, m.
    pub max_loop_gap_m: f64,
    /// Largest tracking error of a translation DOF (setpoint − measured), m.
    pub max_tracking_error_m: f64,
    /// Per tick: the six leg lengths (m) then the six actuator forces (N, over the tick's last
    /// physics step, positive pushing the leg longer).
    pub leg_log: Vec<[f64; 12]>,
    /// Per tick: the X and Y rail drives' forces (N, over the tick's last physics step, positive
    /// driving the carriage towards +x / +y).
    pub rail_log: Vec<[f64; 2]>,
    /// Per tick, the world pose of every link (in the order of `Twin::link_poses`).
    pub link_log: Vec<Vec<nalgebra::Isometry3<f64>>>,
    /// Twin time at which the run started (after settling), s.
    start_s: f64,
}

/// A motion controller's safe stop, acting in the setpoint generator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SafeStop {
    /// Every DOF braked to rest within these accelerations (m/s², rad/s²), where it is.
    Brake { max_acc: [f64; 8] },
    /// Every DOF braked and then brought back to neutral within these accelerations and
    /// velocities (m/s, rad/s), coming to rest there.
    ToNeutral {
        max_acc: [f64; 8],
        max_vel: [f64; 8],
    },
}

/// A DOF's return to neutral ends as an exponential approach with this time constant, s: a
/// pure braking profile would chatter at the target from one step to the next.
const NEUTRAL_APPROACH_S: f64 = 0.1;

/// The return to neutral plans with this share of the braking acceleration, so the braking
/// into neutral never needs more than the limit.
const NEUTRAL_BRAKING_SHARE: f64 = 0.5;

#[derive(Debug, Clone, Copy)]
struct ServoTick {
    steps_done: usize,
    head_velocity_mps: nalgebra::Vector3<f64>,
    rates_before: [f64; 8],
}

fn dofs(m: &TwinMeasurement) -> [f64; 8] {
    m.pose.dofs()
}

impl TwinPlant {
    pub fn new(mechanism: &Mechanism, config: TwinConfig, tick_s: f64) -> Result<Self, TwinError> {
        let mut twin = Twin::new(mechanism, config)?;
        // settle under gravity at neutral before the run starts
        let mut last = twin.measure();
        for _ in 0..(1.0 / tick_s).round() as usize {
            last = twin.run_command(&Pose8::default(), &[0.0; 8], tick_s)?;
        }
        let start_s = twin.time_s();
        Ok(Self {
            twin,
            tick_s,
            setpoint_pos: [0.0; 8],
            setpoint_vel: [0.0; 8],
            max_loop_gap_m: last.loop_gap_m,
            max_tracking_error_m: 0.0,
            leg_log: Vec::new(),
            rail_log: Vec::new(),
            link_log: Vec::new(),
            start_s,
            last,
            last_cmd: [0.0; 8],
            safe_stop: None,
            servo_tick: None,
        })
    }
}

impl TwinPlant {
    /// Schedules a fault at `run_time_s` seconds into the run.
    pub fn inject(&mut self, fault: Fault, run_time_s: f64) {
        self.twin.inject(fault, self.start_s + run_time_s);
    }

    /// The tick, s.
    pub fn tick_s(&self) -> f64 {
        self.tick_s
    }

    /// Engages a safe stop (a motion controller's, ahead of the command path and its faults)
    /// from the next setpoint step on.
    pub fn engage(&mut self, stop: SafeStop) {
        self.safe_stop = Some(stop);
    }

    /// Engages the safe stop that brakes every DOF to rest within `max_acc`.
    pub fn engage_safe_stop(&mut self, max_acc: [f64; 8]) {
        self.engage(SafeStop::Brake { max_acc });
    }

    /// A live loop's watchdog found the latest command `age_s` old, past its `limit_s`: the
    /// command-stale event, and `stop` engaged.
    pub fn watchdog_stop(&mut self, age_s: f64, limit_s: f64, stop: SafeStop) {
        let t = self.twin.time_s();
        self.twin.monitor.flag(
            t,
            crate::BreachKind::CommandStale,
            "watchdog",
            age_s,
            limit_s,
        );
        self.engage(stop);
    }

    /// The safe stop engaged, if any.
    pub fn safe_stop(&self) -> Option<SafeStop> {
        self.safe_stop
    }

    /// The setpoint generator's position (m, rad) and velocity (m/s, rad/s) per DOF.
    pub fn setpoint(&self) -> ([f64; 8], [f64; 8]) {
        (self.setpoint_pos, self.setpoint_vel)
    }

    /// The acceleration the safe stop commands for a setpoint step of `dt_s`.
    fn stop_command(&self, stop: &SafeStop, dt_s: f64) -> [f64; 8] {
        std::array::from_fn(|d| {
            let (p, v) = (self.setpoint_pos[d], self.setpoint_vel[d]);
            let (max_acc, wanted_vel) = match stop {
                SafeStop::Brake { max_acc } => (max_acc[d], 0.0),
                SafeStop::ToNeutral { max_acc, max_vel } => {
                    let braking = (2.0 * NEUTRAL_BRAKING_SHARE * max_acc[d] * p.abs()).sqrt();
                    let speed = braking.min(max_vel[d]).min(p.abs() / NEUTRAL_APPROACH_S);
                    (max_acc[d], -p.signum() * speed)
                }
            };
            ((wanted_vel - v) / dt_s).clamp(-max_acc, max_acc)
        })
    }

    /// Monitor events with times relative to the start of the run.
    pub fn events(&self) -> Vec<crate::Event> {
        let t0 = self.start_s;
        self.twin
            .monitor
            .events()
            .into_iter()
            .map(|mut e| {
                e.start_s -= t0;
                e.end_s = e.end_s.map(|t| t - t0);
                e
            })
            .collect()
    }
}

impl Plant for TwinPlant {
    fn measure(&self) -> PlatformState {
        PlatformState {
            pos: dofs(&self.last),
            vel: self.last.rates,
            acc: [0.0; 8],
        }
    }

    fn step(&mut self, cmd: &[f64; 8]) -> Result<PlantTick, CueingError> {
        let before = self.last.rates;
        let used = self.take_command(cmd, self.tick_s);
        let m = self.advance(&used, self.tick_s)?;
        let f = m.head_specific_force_mps2;
        Ok(self.finish_tick(m, before, f))
    }

    fn name(&self) -> &'static str {
        "twin"
    }
}

impl TwinPlant {
    /// What the setpoint generator takes for a step of `dt_s` when `cmd` is commanded: the
    /// safe stop's command once engaged, the last command while the command path is frozen,
    /// else `cmd`.
    fn take_command(&mut self, cmd: &[f64; 8], dt_s: f64) -> [f64; 8] {
        let used = match self.safe_stop {
            // the stop is ahead of the command path: nothing sent there is stale any more
            Some(stop) => {
                self.twin.stale_command = None;
                self.stop_command(&stop, dt_s)
            }
            None => {
                // a frozen cueing output: the setpoint generator keeps integrating its last
                // command
                let frozen = self.twin.fault_active(Fault::CommandFreeze);
                let used = if frozen { self.last_cmd } else { *cmd };
                // the watchdog compares what the MCA sent with what the setpoint generator took
                self.twin.stale_command = (used != *cmd).then(|| {
                    used.iter()
                        .zip(cmd)
                        .map(|(a, b)| (a - b).abs())
                        .fold(0.0, f64::max)
                });
                used
            }
        };
        self.last_cmd = used;
        used
    }

    /// One physics step of the servo-rate setpoint generator, as a live motion controller
    /// runs it: `cmd` (the latest acceleration command) is taken for this physics step only,
    /// so a new command acts from the next step on. Returns the tick's record when this step
    /// ends a cueing tick (every `tick_s / physics_dt_s` steps).
    pub fn step_servo(&mut self, cmd: &[f64; 8]) -> Result<Option<PlantTick>, CueingError> {
        let dt = self.twin.config.physics_dt_s;
        let steps_per_tick = (self.tick_s / dt).round().max(1.0) as usize;
        let tick = match self.servo_tick {
            Some(t) => t,
            None => ServoTick {
                steps_done: 0,
                head_velocity_mps: self.twin.head_velocity_mps(),
                rates_before: self.last.rates,
            },
        };
        let used = self.take_command(cmd, dt);
        let m = self.advance(&used, dt)?;
        self.last = m;
        if tick.steps_done + 1 < steps_per_tick {
            self.servo_tick = Some(ServoTick {
                steps_done: tick.steps_done + 1,
                ..tick
            });
            return Ok(None);
        }
        self.servo_tick = None;
        let f = self
            .twin
            .mean_specific_force_since(tick.head_velocity_mps, steps_per_tick as f64 * dt);
        Ok(Some(self.finish_tick(m, tick.rates_before, f)))
    }

    /// Servos and physics for `duration_s` on the setpoint generator's acceleration `used`;
    /// the setpoint moves on by the same span.
    fn advance(
        &mut self,
        used: &[f64; 8],
        duration_s: f64,
    ) -> Result<TwinMeasurement, CueingError> {
        let ts = duration_s;
        let m = self
            .twin
            .run_trajectory(&self.setpoint_pos, &self.setpoint_vel, used, ts)
            .map_err(|e| CueingError::Model(e.to_string()))?;
        for d in 0..8 {
            self.setpoint_pos[d] += self.setpoint_vel[d] * ts + 0.5 * used[d] * ts * ts;
            self.setpoint_vel[d] += used[d] * ts;
        }
        self.max_loop_gap_m = self.max_loop_gap_m.max(m.loop_gap_m);
        let meas = dofs(&m);
        for d in 0..5 {
            self.max_tracking_error_m = self
                .max_tracking_error_m
                .max((self.setpoint_pos[d] - meas[d]).abs());
        }
        // anti-windup: the setpoint may lead the machine by at most twice the monitor's
        // tracking limit; beyond it the servos are saturated and integrating further only
        // winds up the loop (measured: setpoints hundreds of metres away on urban/invariant)
        let cfg = &self.twin.config;
        for d in 0..8 {
            let band = 2.0
                * match d {
                    0 | 1 => cfg.tracking_limit_rail_m,
                    2..=4 => cfg.tracking_limit_m,
                    _ => cfg.tracking_limit_rad,
                };
            self.setpoint_pos[d] = meas[d] + (self.setpoint_pos[d] - meas[d]).clamp(-band, band);
        }
        Ok(m)
    }

    /// The end of a cueing tick measured as `m`, the DOF rates `before` it began and the
    /// head's specific force `f` over it: the logs, and the tick's state and cue.
    fn finish_tick(
        &mut self,
        m: TwinMeasurement,
        before: [f64; 8],
        f: nalgebra::Vector3<f64>,
    ) -> PlantTick {
        let ts = self.tick_s;
        let mut acc = [0.0; 8];
        for d in 0..8 {
            acc[d] = (m.rates[d] - before[d]) / ts;
        }
        let forces = self.twin.actuator_forces_n();
        let mut row = [0.0; 12];
        row[..6].copy_from_slice(&m.leg_lengths_m);
        row[6..].copy_from_slice(&forces[2..8]);
        self.leg_log.push(row);
        self.rail_log.push([forces[0], forces[1]]);
        self.link_log
            .push(self.twin.link_poses().into_iter().map(|(_, p)| p).collect());
        let w = m.head_angular_velocity_radps;
        self.last = m;
        PlantTick {
            state: PlatformState {
                pos: dofs(&m),
                vel: m.rates,
                acc,
            },
            cue: [f.x, f.y, f.z - G_MPS2, w.x, w.y, w.z],
        }
    }
}
