//! MPC motion cueing for an 8-DOF driving simulator (hexapod on X/Y rails), after Rengifo et al.,
//! *Feasibility Analysis for Constrained MPC-Based Motion Cueing Algorithm*, and the classical
//! washout it is compared with.
//!
//! # Frames and signs (stated once, for the whole crate)
//!
//! Head frame, right-handed: x forward, y left, z up. Roll φ, pitch θ, yaw ψ are right-handed
//! rotations about x, y, z: positive pitch is nose **down**, positive roll is the right side down.
//! Specific force is `f = Rᵀ(a − g_vec)` with `g_vec = (0, 0, −g)`; for small angles
//!
//! ```text
//! f_x = a_x − g·θ        f_y = a_y + g·φ        f_z − g = a_z
//! ```
//!
//! The paper writes eqs. (4)–(7) as `f_x = a_x + g sin θ`, `f_y = a_y − g sin φ cos θ`,
//! `f_z = a_z − g cos θ cos φ`: those are the same physics in the z-down vehicle frame (x forward,
//! y right, z down, pitch positive nose up), i.e. `θ_paper = −θ`, `y_paper = −y`. Tilting nose
//! **up** (θ < 0 here) therefore cues forward acceleration (f_x > 0), as in the paper's Fig. 1.
//! The vertical channel works on the deviation of f_z from 1 g.
//!
//! Units: SI everywhere (m, m/s, m/s², rad, rad/s, rad/s², s); cue vectors are ordered
//! `[f_x, f_y, f_z − g, ω_x, ω_y, ω_z]`, DOF arrays follow [`Dof::ALL`].
//!
//! # Structure
//!
//! * [`channel`]: the four channels (longitudinal/pitch, lateral/roll, vertical, yaw) and their
//!   continuous platform ⊕ vestibular models.
//! * [`mpc`]: one channel's MPC — exact discretisation of the non-uniform horizon, embedded
//!   integrator, move blocking, condensed QP (17), the six strategies, fallbacks.
//! * [`coupled`]: the four channels in one QP with the machine's leg strokes, leg speeds and a
//!   leg-space braking law along the horizon (`constraints = "legs"`).
//! * [`preview`]: the reference the MPC expects over its horizon (`--preview`).
//! * [`qp`]: the [`QpSolver`] trait and its backends.
//! * [`safety_filter`]: between every MCA and the plant, each command admitted only if the
//!   mechanism can reach the pose it leads to and every pose of the stop after it.
//! * [`sim`]: the closed loop on the ideal plant, the replay of given commands, the run
//!   summary; [`study`]: the paper's studies.
//! * [`optimum`]: the whole-drive offline optimum (one sparse clarabel QP per channel);
//!   [`bound`]: from it, a lower bound on any resting MCA's perceived error; [`scripted`]: the
//!   optimum inside the workspace, planned before the drive and played as an MCA;
//!   [`workspace`]: the mechanism's limits as the optimum sees them.

pub mod bound;
pub mod channel;
pub mod classical;
pub mod config;
pub mod coupled;
pub mod crosscheck;
pub mod live;
pub mod metrics;
pub mod mpc;
pub mod optimum;
pub mod plant;
pub mod preview;
pub mod qp;
pub mod riccati;
pub mod safety_filter;
pub mod scripted;
pub mod sim;
pub mod study;
pub mod workspace;

pub use channel::{ChannelKind, CueAxis};
pub use config::{Constraints, CueingConfig, Dof, Mca, Preview, QpBackend, Strategy};
pub use plant::{Plant, PlantTick, PlatformState};
pub use qp::{QpProblem, QpSolution, QpSolver, QpStatus};
pub use sim::{
    replay, run, run_logged, run_observed, run_on, QpLog, QpRecord, RunResult, RunSummary,
};

/// Errors of the cueing layer.
#[derive(Debug, thiserror::Error)]
pub enum CueingError {
    #[error("cueing config field `{field}`: {problem}; fix: {fix}")]
    Config {
        field: String,
        problem: String,
        fix: String,
    },
    #[error("model: {0}")]
    Model(String),
    #[error(transparent)]
    Lti(#[from] vestibular::LtiError),
    #[error(transparent)]
    Qp(#[from] qp::QpError),
}
