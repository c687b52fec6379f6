//! The 8-DOF simulator mechanism — a Gough–Stewart hexapod on X/Y rails — read from its URDF,
//! with exact inverse and forward kinematics and a reachability check.
//!
//! # Frames and signs
//!
//! Right-handed, x forward, y left, z up, SI units. The hexapod pose is given relative to its
//! neutral pose: the platform frame sits at `neutral + (x, y, z)` in the hexapod-base frame and is
//! rotated by `R = Rz(yaw)·Ry(pitch)·Rx(roll)` (URDF's rpy convention). The rails move the
//! hexapod base and do not change leg lengths.
//!
//! # What the URDF must contain
//!
//! Everything geometric is read from the file, never duplicated here: the rail joints `rail_x`
//! and `rail_y` (prismatic, with `<limit>`), the floating joint `platform_float` from
//! `hexapod_base` to `platform` (the neutral pose), and six legs `leg1`…`leg6`, each a chain
//! `leg{i}_ujoint_x` (revolute, at the base attachment point, oriented with z along the neutral
//! leg) → `leg{i}_ujoint_y` (revolute) → `leg{i}_actuator` (prismatic along z, q = leg length −
//! the fixed length) → `leg{i}_upper`, closed by a `<cuetwin:loop_joint name="leg{i}_spherical"
//! type="spherical" cone_limit="…">` whose `<parent link="leg{i}_upper" xyz="…"/>` gives the
//! upper joint centre on the rod and `<child link="platform" xyz="…"/>` the platform attachment
//! point. Standard URDF tools ignore the `cuetwin:` elements.
//!
//! The twin and the renderer also rely on these names, so loading requires them too: the root
//! link `world` (the ground, and the parent of `rail_x`); `rail_x` (`world` → `rail_x_carriage`,
//! axis x) and `rail_y` (`rail_x_carriage` → `rail_y_carriage`, axis y); the fixed joints
//! `hexapod_mount` (`rail_y_carriage` → `hexapod_base`), `cabin_mount`, `seat_mount` and
//! `head_mount` (`platform` → `cabin`, `seat`, `head`); `<inertial>`s on `rail_x_carriage`,
//! `rail_y_carriage`, `hexapod_base`, `platform` and every leg's `_cross`, `_lower` and `_upper`;
//! leg joints with the U-joint axes x then y and the actuator along z. The twin builds its bodies
//! from translations only, so those joints' `rpy` must be zero (except the `leg{i}_ujoint_x`
//! frames). Every number in the file is finite and within the ranges below ([`MAX_EXTENT_M`],
//! …); every joint type is one of [`JOINT_TYPES`]; the joints form one tree.

mod dynamics;
mod kinematics;
mod model;
mod validate;

pub use validate::JOINT_TYPES;

/// Largest |coordinate| of an origin, size of a geometry, or travel of a prismatic joint, m.
/// The simulator hall is ≈ 14 m across; 100 m catches unit slips (mm written as m).
pub const MAX_EXTENT_M: f64 = 100.0;
/// Largest |angle| of an `rpy` or a revolute joint limit, rad (two turns: beyond that it is a
/// typo or degrees written as radians).
pub const MAX_ANGLE_RAD: f64 = 4.0 * std::f64::consts::PI;
/// Largest mass of one link, kg (the ULTIMATE's heaviest, the X carriage, is 2.5 t).
pub const MAX_MASS_KG: f64 = 1.0e5;
/// Largest |inertia component| of one link, kg·m².
pub const MAX_INERTIA_KGM2: f64 = 1.0e6;
/// Largest joint speed limit, m/s or rad/s.
pub const MAX_JOINT_SPEED: f64 = 100.0;
/// Largest joint effort limit, N or N·m.
pub const MAX_EFFORT: f64 = 1.0e7;

pub use dynamics::{DynamicsError, InverseDynamics, LinkInertia, G_MPS2};
pub use kinematics::{
    DofRange, JointAngles, LegState, Pose6, Pose8, Twist, Violation, ViolationKind, REACH_TOLERANCE,
};
pub use model::{Leg, LoopJoint, Mechanism, RailLimits, BUNDLED_URDF, BUNDLED_URDF_PATH};
/// The workspace's one URDF model (the version rapier3d-urdf uses).
pub use urdf_rs;
/// urdf-rs's joint type, re-exported so callers share the workspace's one URDF model.
pub use urdf_rs::JointType as UrdfJointType;

use std::path::PathBuf;

/// A bad model or a failed kinematic computation.
#[derive(Debug, thiserror::Error)]
pub enum MechanismError {
    // the OS error is in the message, not also a `source`: a caller printing the chain
    // would say it twice
    #[error("{path}: cannot read: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{path}: not a valid URDF: {message}")]
    Urdf { path: PathBuf, message: String },
    #[error("{path}: {element}: {problem}; fix: {fix}")]
    Model {
        path: PathBuf,
        element: String,
        problem: String,
        fix: String,
    },
    #[error("forward kinematics: {0}")]
    ForwardKinematics(String),
}
