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

mod kinematics;
mod model;

pub use kinematics::{DofRange, LegState, Pose6, Pose8, Twist, Violation, ViolationKind};
pub use model::{Leg, LoopJoint, Mechanism, RailLimits};
/// The workspace's one URDF model (the version rapier3d-urdf uses).
pub use urdf_rs;
/// urdf-rs's joint type, re-exported so callers share the workspace's one URDF model.
pub use urdf_rs::JointType as UrdfJointType;

use std::path::PathBuf;

/// A bad model or a failed kinematic computation.
#[derive(Debug, thiserror::Error)]
pub enum MechanismError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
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
