//! The scripted MCA (`mca = "scripted"`): the whole-drive offline optimum, planned before the
//! drive starts inside the machine's real workspace, then played tick by tick. Not causal: it
//! knows the drive's future, which only a scripted drive has (review videos, passive-passenger
//! studies, the reference of a regression suite). It does not read the plant back: what the
//! plant does with its commands is what the run measures.
//!
//! The plan is [`crate::optimum::solve_in_workspace`] on the MCA's own cost and Table I
//! limits, with margins for the plant that follows it: positions [`BOX_MARGIN`] inside
//! Table I's boxes and legs and joints [`STROKE_MARGIN_M`] / [`JOINT_MARGIN_RAD`] inside their
//! limits, outside the safety filter's own 1 mm / 1 mrad. The filter still judges every
//! command: its stop (each DOF braking at Table I) and the legs' speed limits are not the
//! plan's constraints, so it may intervene (on the bundled drives it never did). After an
//! intervention the plan is played on as planned, from wherever the platform then is: the
//! filter keeps it safe, not on its plan.

use mechanism::Mechanism;
use scenario::VehicleTrace;

use crate::config::CueingConfig;
use crate::optimum::{problems, solve_in_workspace, LegIterations};
use crate::workspace::MechanismWorkspace;
use crate::CueingError;

/// The share of each Table I position limit the plan leaves free.
pub const BOX_MARGIN: f64 = 0.02;

/// The share of each Table I acceleration limit the plan leaves free.
pub const ACCELERATION_MARGIN: f64 = 0.1;

/// The share of the tilt-rate limit the plan leaves free: the plan bounds the roll and pitch
/// Euler rates, the driver feels body rates, which add the yaw rate's coupling.
pub const TILT_RATE_MARGIN: f64 = 0.1;

/// How far inside each leg's stroke ends the plan keeps the legs, m: twice the safety
/// filter's margin.
pub const STROKE_MARGIN_M: f64 = 2e-3;

/// How far inside the U-joint limits and spherical cones the plan keeps the joints, rad.
pub const JOINT_MARGIN_RAD: f64 = 2e-3;

/// Sequential convex iterations allowed to bring the plan inside the workspace.
pub const MAX_ITERATIONS: usize = 30;

/// clarabel's tolerance for the plan.
pub const EPS: f64 = 1e-8;

/// A planned drive.
#[derive(Debug, Clone)]
pub struct ScriptedPlan {
    /// Per tick, the 8-DOF acceleration command (m/s², rad/s²).
    pub commands: Vec<[f64; 8]>,
    /// How the workspace iterations converged.
    pub iterations: LegIterations,
}

/// Plans the whole `trace` for `machine` with `cfg`'s cost and limits (see the module docs).
pub fn plan(
    trace: &VehicleTrace,
    cfg: &CueingConfig,
    machine: &Mechanism,
) -> Result<ScriptedPlan, CueingError> {
    let mut inner = cfg.clone();
    for l in [
        &mut inner.limits.rail_x,
        &mut inner.limits.rail_y,
        &mut inner.limits.x,
        &mut inner.limits.y,
        &mut inner.limits.z,
        &mut inner.limits.roll,
        &mut inner.limits.pitch,
        &mut inner.limits.yaw,
    ] {
        l.position *= 1.0 - BOX_MARGIN;
        l.acceleration *= 1.0 - ACCELERATION_MARGIN;
    }
    inner.tilt_rate_limit_dps *= 1.0 - TILT_RATE_MARGIN;
    let shrunk = machine.with_margins(STROKE_MARGIN_M, JOINT_MARGIN_RAD);
    let problems = problems(trace, &inner)?;
    let (optimum, iterations) =
        solve_in_workspace(&problems, &MechanismWorkspace(&shrunk), EPS, MAX_ITERATIONS)?;
    if iterations.ticks_outside.last().is_some_and(|&n| n > 0) {
        return Err(CueingError::Model(format!(
            "the scripted plan left the workspace on {} ticks after {MAX_ITERATIONS} iterations (worst {:.2e}); fix: a gentler drive, or mca = \"mpc\"",
            iterations.ticks_outside.last().copied().unwrap_or(0),
            iterations.max_overshoot
        )));
    }
    Ok(ScriptedPlan {
        commands: optimum.commands,
        iterations,
    })
}
