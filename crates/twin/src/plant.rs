//! The twin as a [`cueing::Plant`]: the 8-DOF acceleration command is integrated into a pose
//! and velocity setpoint (a motion system's setpoint generator), the servos track it for one
//! cueing tick, and the measured state and head cue come back. The setpoint is not re-anchored
//! on the measurement: doing so removes the servos' position feedback (measured here: the
//! platform then sags under its own weight without bound).

use cueing::{CueingError, Plant, PlantTick, PlatformState};
use mechanism::{Mechanism, Pose8};

use crate::{Fault, Twin, TwinConfig, TwinError, TwinMeasurement};

const G_MPS2: f64 = 9.806_65;

pub struct TwinPlant {
    pub twin: Twin,
    tick_s: f64,
    setpoint_pos: [f64; 8],
    setpoint_vel: [f64; 8],
    last: TwinMeasurement,
    last_cmd: [f64; 8],
    /// Once set, the safe stop: every DOF's setpoint braked to rest within these accelerations
    /// (m/s², rad/s²), whatever is commanded or frozen.
    safe_stop_max_acc: Option<[f64; 8]>,
    /// Largest loop-closure gap seen, m.
    pub max_loop_gap_m: f64,
    /// Largest tracking error of a translation DOF (setpoint − measured), m.
    pub max_tracking_error_m: f64,
    /// Per tick: the six leg lengths (m) then the six actuator forces (N).
    pub leg_log: Vec<[f64; 12]>,
    /// Per tick, the world pose of every link (in the order of `Twin::link_poses`).
    pub link_log: Vec<Vec<nalgebra::Isometry3<f64>>>,
    /// Twin time at which the run started (after settling), s.
    start_s: f64,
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
            link_log: Vec::new(),
            start_s,
            last,
            last_cmd: [0.0; 8],
            safe_stop_max_acc: None,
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

    /// Engages the safe stop (a motion controller's, ahead of the command path and its
    /// faults): from the next tick every DOF's setpoint brakes to rest within `max_acc`.
    pub fn engage_safe_stop(&mut self, max_acc: [f64; 8]) {
        self.safe_stop_max_acc = Some(max_acc);
    }

    /// The command that brings every DOF's setpoint to rest as fast as `max_acc` (per DOF,
    /// m/s² or rad/s²) allows: within one tick where that suffices.
    fn braking_command(&self, max_acc: &[f64; 8]) -> [f64; 8] {
        std::array::from_fn(|d| {
            (-self.setpoint_vel[d] / self.tick_s).clamp(-max_acc[d], max_acc[d])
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
        let used = match self.safe_stop_max_acc {
            // the stop is ahead of the command path: nothing sent there is stale any more
            Some(max_acc) => {
                self.twin.stale_command = None;
                self.braking_command(&max_acc)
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
        self.advance(&used)
    }

    fn name(&self) -> &'static str {
        "twin"
    }
}

impl TwinPlant {
    /// One tick of the servos and the physics on the setpoint generator's acceleration `used`.
    fn advance(&mut self, used: &[f64; 8]) -> Result<PlantTick, CueingError> {
        let ts = self.tick_s;
        let before = self.last.rates;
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
        let mut acc = [0.0; 8];
        for d in 0..8 {
            acc[d] = (m.rates[d] - before[d]) / ts;
        }
        let forces = self.twin.actuator_forces_n();
        let mut row = [0.0; 12];
        row[..6].copy_from_slice(&m.leg_lengths_m);
        row[6..].copy_from_slice(&forces[2..8]);
        self.leg_log.push(row);
        self.link_log
            .push(self.twin.link_poses().into_iter().map(|(_, p)| p).collect());
        let f = m.head_specific_force_mps2;
        let w = m.head_angular_velocity_radps;
        self.last = m;
        Ok(PlantTick {
            state: PlatformState {
                pos: dofs(&m),
                vel: m.rates,
                acc,
            },
            cue: [f.x, f.y, f.z - G_MPS2, w.x, w.y, w.z],
        })
    }
}
