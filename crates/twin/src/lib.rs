//! Physics-in-the-loop twin: the URDF mechanism simulated in Rapier, legs and rails driven by
//! servo models, measured where the driver sits.
//!
//! # Model
//!
//! One rigid body per moving link group (links joined by fixed joints are merged), with the
//! URDF's mass and inertia: the X carriage, the Y carriage with the hexapod base, per leg the
//! lower leg (carrying its U-joint cross) and the upper leg, and the platform with cabin, seat
//! and head. Joints are Rapier impulse joints: prismatic rails, one two-axis universal joint per
//! leg (centre and spin locked), a prismatic actuator per leg, and the six loop-closing spherical
//! joints at the platform. Gravity is on. A 1 kg cross as a body of its own between the base and
//! a 24 kg leg made each closed chain ill-conditioned: with it, eight substeps per step left
//! 67 µm of static sag and 5.6 µm of loop-closure gap; without it (2 ms steps of three
//! substeps) 0.4 µm and about 1 µm. Reported cross and leg frames are the exact Hooke-joint
//! ones for the simulated leg axis.
//!
//! # Servos
//!
//! Every leg actuator and rail is a Rapier force-based motor — an implicit PD on position and
//! velocity with its force capped at the URDF effort — whose targets come from the command
//! (inverse kinematics of the `mechanism` crate for the legs): the position target moves towards
//! the command no faster than the URDF velocity limit, the velocity target is the command's
//! velocity clamped to that limit, and a slow integral term on the position error removes the
//! static sag under the cabin's weight. Stroke limits are the joints' hard limits (end stops),
//! handed to the solver only while a joint is within reach of them (`end_stops`: the same
//! result, a fifth fewer joint rows).
//!
//! # Measurement
//!
//! Frames and signs as everywhere in cuetwin (x forward, y left, z up, SI). The head point's
//! velocity is read from the platform body each physics step; its acceleration over a cueing
//! tick is the velocity change over the tick divided by its length (the mean acceleration, the
//! same zero-order-hold sense as the MPC's model), and the specific force in the head frame is
//! `f = Rᵀ(a − g_vec)` with the exact platform rotation R.
//!
//! The DOF rates are the positions' change over the physics step plus half the velocity change
//! over it: Rapier's own velocities come out of its stabilisation sweeps, which take the
//! joints' position corrections out after the positions moved, and under load they read off
//! (+3.3 mm/s of heave at rest, up to 15 mm/s in a 2 Hz heave).
//!
//! Actuator forces (`Twin::actuator_forces_n`, the monitor's force checks, the per-tick logs)
//! are each drive's and end stop's impulse over the whole physics step divided by the step,
//! positive pushing a leg longer or a carriage towards +x / +y: from the bodies' momentum
//! changes over the step (Newton–Euler through the workless joints, `momentum`), or, while a
//! contact or an end stop can act, from the drives' own impulses summed with the substeps run
//! one Rapier step each. Against the rigid-body inverse dynamics of the measured motion
//! (`mechanism::InverseDynamics`) they agree within 65 N on a 2 Hz heave at the legs' speed
//! limit and 95 N per step on urban, statics to 0.01 %; Rapier's last-substep impulse, read
//! before, was off by −7 300 N·s/m × the leg's own extension rate.

mod end_stops;
mod momentum;
mod monitor;
mod plant;
mod session;
mod world;

pub use monitor::{BreachKind, Event, Monitor};
pub use plant::{SafeStop, TwinPlant};
pub use session::{
    fault_after_end, package, parse_fault, plant_for, replay_commands, run_closed_loop,
    FaultSpecError, TwinRun, TwinRunError,
};
pub use world::{Fault, ServoGains, Twin, TwinConfig, TwinError, TwinMeasurement, TwinTiming};
