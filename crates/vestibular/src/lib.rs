//! Vestibular perception models as exact linear time-invariant systems.
//!
//! Two sense organs, one model each, applied per head axis:
//!
//! * **Otoliths** sense specific force `f` (m/s²) and report the perceived specific force
//!   `f̂ = G (τa s + 1) / ((τL s + 1)(τs s + 1)) · f`.
//! * **Semicircular canals** sense angular rate `ω` (rad/s) and report the perceived rate
//!   `ω̂ = G τL τa s² (1 + τl s) / ((1 + τa s)(1 + τL s)(1 + τs s)) · ω`.
//!
//! Every transfer function is realised in observable canonical form (the form of eq. (9) of the
//! reference paper) and discretised with an exact zero-order hold: the matrix exponential of the
//! augmented block `[A B; 0 0]·ts`. No Euler step is used anywhere, so a model is exact at its
//! sample instants for piecewise-constant inputs, whatever the step.
//!
//! Units are SI: seconds for time constants, m/s² for specific force, rad/s for rates. Axes are
//! head axes (x forward, y left, z up); the models are linear, so signals may be deviations from
//! any operating point (the cueing layer feeds the vertical otolith the deviation from 1 g).

mod lti;
mod model;

pub use lti::{zoh, DiscreteStateSpace, LtiError, StateSpace, TransferFunction};
pub use model::{
    CanalParams, OrganModels, OtolithParams, Perception, PerceptionState, Preset, VestibularModel,
};
