//! A lower bound on the perceived-force error of a causal MCA.
//!
//! A time-invariant MCA whose neutral pose is an equilibrium and whose channels are decoupled
//! — each channel's motion driven by its own cues alone, as in the per-channel MPC (`boxes`)
//! and the classical washout — does not move a channel while that channel's perceived
//! references have not moved: the channel rests in neutral until its *onset*, the first tick
//! one of its references leaves zero. From the onset on, the best it could ever do is what an
//! algorithm that knows the whole rest of the drive does. So the whole-drive optimum of one
//! cue's squared perceived error alone, with the channel held at rest in neutral until its
//! onset and Table I's boxes and the tilt-rate limit on every tick, bounds that cue's RMSE
//! from below for every such MCA, whatever its prediction: a target below the bound cannot be
//! met by retuning. (An MCA that moves before the onset is outside the class: it must know
//! which way the drive will go; a coupled MCA may move a channel at any other channel's onset.)

use serde::Serialize;

use crate::channel::CueAxis;
use crate::config::Dof;
use crate::optimum::{solve_channel, ChannelProblem};
use crate::CueingError;

/// Weight of everything but the bounded cue's error: enough to make the QP strictly convex.
/// It and the solver's tolerance can only raise the computed value, so the bound holds to
/// within them (weight × the squared platform states, plus `eps`: far below 1e-6 m/s² RMSE
/// on the paper scenarios, the margin the tests allow).
const REGULARISATION: f64 = 1e-9;

/// A reference counts as moved once it is this far from zero (m/s² or rad/s).
const ONSET_THRESHOLD: f64 = 1e-9;

/// The bound on one cue axis of a drive.
#[derive(Debug, Clone, Serialize)]
pub struct CueBound {
    pub axis: CueAxis,
    /// The first tick a perceived reference of the axis's channel moves, s from the start.
    pub onset_s: f64,
    /// No MCA of the class does better than this RMSE on the axis (its units).
    pub rmse: f64,
    pub status: String,
    pub iterations: u32,
    pub solve_s: f64,
    /// The DOFs of the axis's channel and, per tick, their accelerations at the bound.
    #[serde(skip)]
    pub dofs: Vec<Dof>,
    #[serde(skip)]
    pub accelerations: Vec<Vec<f64>>,
}

impl CueBound {
    /// The bound's motion as 8-DOF commands (the channel's DOFs; every other DOF at rest), for
    /// replaying it like any run.
    pub fn commands(&self) -> Vec<[f64; 8]> {
        self.accelerations
            .iter()
            .map(|uk| {
                let mut c = [0.0; 8];
                for (d, a) in self.dofs.iter().zip(uk) {
                    c[d.index()] = *a;
                }
                c
            })
            .collect()
    }
}

/// The first tick at which one of the channel's perceived references moves (the drive's
/// length when none does).
pub fn onset_tick(problem: &ChannelProblem) -> usize {
    problem
        .reference
        .iter()
        .position(|r| r.iter().any(|v| v.abs() > ONSET_THRESHOLD))
        .unwrap_or(problem.reference.len())
}

/// The channel problem of `axis` with its cost reduced to that cue's squared perceived error
/// (every other weight a regularisation), and the cue's index in the channel; `None` when no
/// channel cues `axis`.
pub fn error_only(problems: &[ChannelProblem], axis: CueAxis) -> Option<(ChannelProblem, usize)> {
    let (p, cue) = problems.iter().find_map(|p| {
        let i = p.channel.cues.iter().position(|c| c.axis == axis)?;
        Some((p, i))
    })?;
    let mut bp = p.clone();
    let w = &mut bp.weights;
    for v in [
        &mut w.position,
        &mut w.velocity,
        &mut w.acceleration,
        &mut w.moves,
    ] {
        v.iter_mut().for_each(|x| *x = REGULARISATION);
    }
    for (i, c) in w.cues.iter_mut().enumerate() {
        *c = if i == cue { 1.0 } else { 0.0 };
    }
    Some((bp, cue))
}

/// RMSE of cue `cue` of `p` under the inputs `u` (per tick), simulated from rest.
pub fn cue_rmse(p: &ChannelProblem, cue: usize, u: &[Vec<f64>]) -> f64 {
    let (_, cues) = p.simulate(u);
    let sq: f64 = cues
        .iter()
        .zip(&p.reference)
        .map(|(y, r)| (y[cue] - r[cue]).powi(2))
        .sum();
    (sq / cues.len().max(1) as f64).sqrt()
}

/// The bound of cue `axis` for a drive given as its four channel problems
/// ([`crate::optimum::problems`]) at tick `ts_s`; `eps`: clarabel's tolerance.
pub fn rest_start_bound(
    problems: &[ChannelProblem],
    axis: CueAxis,
    ts_s: f64,
    eps: f64,
) -> Result<CueBound, CueingError> {
    let (mut bp, cue) = error_only(problems, axis)
        .ok_or_else(|| CueingError::Model(format!("no channel cues {}", axis.name())))?;
    let onset = onset_tick(&bp);
    bp.rest_ticks = onset;
    let (mut u, solve) = solve_channel(&bp, eps)?;
    // zero to the solver's tolerance by the rest rows; exactly zero as the class rests
    u[..onset].iter_mut().flatten().for_each(|a| *a = 0.0);
    Ok(CueBound {
        axis,
        onset_s: onset as f64 * ts_s,
        rmse: cue_rmse(&bp, cue, &u),
        status: solve.status,
        iterations: solve.iterations,
        solve_s: solve.solve_s,
        dofs: bp.channel.dofs.clone(),
        accelerations: u,
    })
}
