//! The safety filter between every cuetwin MCA and the plant.
//!
//! A tick's 8-DOF acceleration command is *admissible* from a state (DOF positions and
//! velocities) when the pose it leads to at the end of the tick, and every tick's pose of the
//! braking that follows it, are poses the mechanism can reach with a margin for the servos'
//! overshoot, with every leg within its URDF speed limit there: exact inverse kinematics (leg strokes, U-joint and spherical-joint cones, rails;
//! [`Mechanism::violations`], the test the `unreachable_ticks` criterion applies, on limits
//! moved [`STROKE_MARGIN_M`] and [`JOINT_MARGIN_RAD`] inwards). Braking is, per DOF and tick, the acceleration
//! that stops the DOF soonest within its Table I acceleration limit ([`braking_command`]).
//!
//! Checking the stop as well as the next pose is what makes the filter recursive: a command
//! whose next pose is reachable can still leave the platform moving so fast towards a limit
//! that nothing within Table I stops it inside, while an admitted command leaves a state from
//! which braking is admissible (its poses are the checked ones), so an admissible command
//! exists at every later tick.
//!
//! An inadmissible command is replaced by the admissible one nearest to it on the segment from
//! the braking command to it (bisection, [`BISECTIONS`] halvings). When even braking is
//! inadmissible the state is already outside (a plant that strayed, a fault): the filter then
//! stops the platform and walks it back towards neutral, the workspace's centre, at
//! [`RECOVERY_RATE_PER_S`] of its offset — the way the MPC's own braking fallback creeps back
//! into its boxes — until a command is admissible again. Both are interventions, counted per
//! run. The state the filter judges is the one the MCA
//! planned from (the observer's estimate) and the motion its model predicts (the double
//! integrators of the ideal plant), so a lagged or physical plant can still stray: what it did
//! is judged by `unreachable_ticks` and the twin's monitor, not here.

use mechanism::{Mechanism, Pose8};
use serde::{Deserialize, Serialize};

use crate::config::{Dof, Limits};
use crate::plant::PlatformState;

/// How far inside each leg's stroke ends the filter keeps the legs, m. The twin's servos
/// overshoot a pose planned onto a stroke end by up to 37 µm (country_road, roundabout_exit:
/// `leg_stroke` breaches of 37 and 18 µm with no margin); a millimetre is 27 times that and
/// 0.3 % of the 360 mm stroke.
pub const STROKE_MARGIN_M: f64 = 1e-3;

/// How far inside the U-joint limits and the spherical cones the filter keeps the joints,
/// rad (0.057°: at the legs' 1.2–1.5 m length, the angle a millimetre of stroke margin makes).
pub const JOINT_MARGIN_RAD: f64 = 1e-3;

/// The speed of the walk back towards neutral from outside the workspace, per second of the
/// offset (the MPC's braking fallback creeps back into its boxes at the same rate).
pub const RECOVERY_RATE_PER_S: f64 = 0.5;

/// Halvings of the segment from braking to the MCA's command: the command kept to 1/4 096.
pub const BISECTIONS: usize = 12;

/// Fewest ticks of braking checked after the command's tick before a state counts as not
/// stoppable. At Table I's limits the slowest stop (rail Y, 3 m/s at 5 m/s²) takes 60 ticks of
/// 10 ms; limits whose stop from twice their velocity takes longer raise it to that, up to
/// 20 000 ticks.
pub const MAX_STOP_TICKS: usize = 2_000;

/// What the filter did with one tick's command.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "action", rename_all = "snake_case")]
pub enum Admission {
    /// The MCA's command was admissible and went to the plant unchanged.
    Passed,
    /// Replaced by braking + `kept` × (command − braking), the admissible command nearest the
    /// MCA's on that segment (0 ≤ kept < 1).
    Blended { kept: f64 },
    /// Even braking was inadmissible (the state was outside): the stop and walk back towards
    /// neutral went to the plant.
    Recovering,
}

impl Admission {
    /// Whether the filter changed the command.
    pub fn intervened(self) -> bool {
        self != Admission::Passed
    }
}

/// Per DOF, the acceleration that stops the DOF soonest within `max_acc` over a tick of `ts_s`.
pub fn braking_command(vel: &[f64; 8], max_acc: &[f64; 8], ts_s: f64) -> [f64; 8] {
    std::array::from_fn(|d| (-vel[d] / ts_s).clamp(-max_acc[d], max_acc[d]))
}

/// The filter: the mechanism, the DOFs' acceleration limits and the tick.
#[derive(Debug, Clone)]
pub struct SafetyFilter {
    machine: Mechanism,
    max_acc: [f64; 8],
    ts_s: f64,
    stop_ticks: usize,
}

impl SafetyFilter {
    /// A filter for `machine` braking within `limits`' accelerations at ticks of `ts_s`,
    /// keeping the legs [`STROKE_MARGIN_M`] and the joints [`JOINT_MARGIN_RAD`] inside their
    /// limits (the rails none: the MCA's boxes plan them onto the URDF's travel, and the
    /// twin's rail stops are judged by its own monitor).
    pub fn new(machine: &Mechanism, limits: &Limits, ts_s: f64) -> Self {
        let inner = machine.with_margins(STROKE_MARGIN_M, JOINT_MARGIN_RAD);
        let max_acc = Dof::ALL.map(|d| limits.get(d).acceleration);
        let slowest = Dof::ALL
            .iter()
            .map(|&d| 2.0 * limits.get(d).velocity / (max_acc[d.index()] * ts_s))
            .fold(0.0, f64::max);
        Self {
            machine: inner,
            max_acc,
            ts_s,
            // validated limits are finite and positive; a stop of over 200 s (limits no machine
            // has) is not followed to its end, the state then counts as not stoppable
            stop_ticks: (slowest.ceil() as usize + 2).clamp(MAX_STOP_TICKS, 20_000),
        }
    }

    /// The command that goes to the plant from `state` when the MCA commands `cmd`, and what
    /// the filter did.
    pub fn admit(&self, state: &PlatformState, cmd: &[f64; 8]) -> ([f64; 8], Admission) {
        if state.pos.iter().chain(&state.vel).any(|x| !x.is_finite()) {
            // nothing to judge from: command no acceleration rather than pass a NaN on
            return ([0.0; 8], Admission::Recovering);
        }
        if self.admissible(state, cmd) {
            return (*cmd, Admission::Passed);
        }
        let brake = braking_command(&state.vel, &self.max_acc, self.ts_s);
        if !self.admissible(state, &brake) {
            return (self.recovery_command(state), Admission::Recovering);
        }
        let blend = |kept: f64| -> [f64; 8] {
            std::array::from_fn(|d| brake[d] + kept * (cmd[d] - brake[d]))
        };
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..BISECTIONS {
            let mid = 0.5 * (lo + hi);
            if self.admissible(state, &blend(mid)) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        // braking itself when nothing of the command can be kept (0 × a NaN command is NaN)
        let out = if lo == 0.0 { brake } else { blend(lo) };
        (out, Admission::Blended { kept: lo })
    }

    /// From outside the workspace: per DOF, the acceleration within its limit towards the
    /// velocity that walks it back to neutral at [`RECOVERY_RATE_PER_S`].
    pub fn recovery_command(&self, state: &PlatformState) -> [f64; 8] {
        std::array::from_fn(|d| {
            let wanted = -RECOVERY_RATE_PER_S * state.pos[d];
            ((wanted - state.vel[d]) / self.ts_s).clamp(-self.max_acc[d], self.max_acc[d])
        })
    }

    /// Whether `cmd` is admissible from `state`: the tick's end pose and each tick's pose of the
    /// braking after it are reachable.
    pub fn admissible(&self, state: &PlatformState, cmd: &[f64; 8]) -> bool {
        if cmd.iter().any(|a| !a.is_finite()) {
            return false;
        }
        let (mut pos, mut vel) = (state.pos, state.vel);
        let mut acc = *cmd;
        for _ in 0..=self.stop_ticks {
            self.advance(&mut pos, &mut vel, &acc);
            if !self.reachable(&pos) || !self.legs_within_speed(&pos, &vel) {
                return false;
            }
            if vel.iter().all(|&v| v == 0.0) {
                return true;
            }
            acc = braking_command(&vel, &self.max_acc, self.ts_s);
        }
        false
    }

    /// One tick of the MCA's model: double integrators under a zero-order-held acceleration.
    fn advance(&self, pos: &mut [f64; 8], vel: &mut [f64; 8], acc: &[f64; 8]) {
        let ts = self.ts_s;
        for d in 0..8 {
            pos[d] += vel[d] * ts + 0.5 * acc[d] * ts * ts;
            // braking by −v/ts must leave exactly 0, not a rounding residue
            let v = vel[d] + acc[d] * ts;
            vel[d] = if acc[d] == -vel[d] / ts { 0.0 } else { v };
        }
    }

    /// Every leg's extension rate within its URDF velocity limit (the twin's monitor allows
    /// 5 % more, for its servos' ripple).
    fn legs_within_speed(&self, pos: &[f64; 8], vel: &[f64; 8]) -> bool {
        let speeds = self.machine.leg_velocities_of_dofs(pos, vel);
        speeds
            .iter()
            .zip(&self.machine.legs)
            .all(|(v, leg)| v.abs() <= leg.velocity_limit_mps)
    }

    fn reachable(&self, pos: &[f64; 8]) -> bool {
        pos.iter().all(|p| p.is_finite())
            && self.machine.violations(&Pose8::from_dofs(pos)).is_empty()
    }
}
