//! The coupled hexapod MPC (`constraints = "legs"`): the four channel MPCs of [`crate::mpc`]
//! in one QP, coupled through the machine's own workspace.
//!
//! Each channel keeps its model, cost, Table I boxes and strategy rows exactly as in `boxes`
//! mode; the decision vector stacks the channels' variables. The coupling rows, per prediction
//! step `i` and leg `l`, with `ℓ(p)` the leg length of hexapod pose `p = [x, y, z, φ, θ, ψ]` and
//! `J = ∂ℓ/∂p` from the mechanism's exact inverse kinematics:
//!
//! ```text
//! stroke   ℓ_l(p̄ᵢ) + J_l(p̄ᵢ)(pᵢ − p̄ᵢ)          ∈ [ℓ_min + m, ℓ_max − m]     i = 1..=Np
//! speed    J_l(p̄ᵢ) ṗᵢ                          ∈ [−s·v_max, s·v_max]         i = 1..=Np
//! braking  ℓ_l(b̄ᵢ) + J_l(b̄ᵢ)(bᵢ − b̄ᵢ)          ∈ [ℓ_min + m, ℓ_max − m]     i = 0..Np−1
//!          bᵢ = pᵢ + c_v·T·ṗᵢ + c_a·T²/2·p̈ᵢ₊₁
//! tilt     ω_a(p̄ᵢ, ṗ̄ᵢ) + ∇ω_a (pᵢ − p̄ᵢ, ṗᵢ − ṗ̄ᵢ)  ∈ [−(1 − μ)ω_t, (1 − μ)ω_t]    i = 1..=Np
//! ```
//!
//! The tilt rows bound the body rates the driver's head feels, roll and pitch (`a` = x, y),
//! with ZYX Euler angles ([`body_rates`]): ω_x = φ̇ − ψ̇ sin θ and
//! ω_y = θ̇ cos φ + ψ̇ sin φ cos θ. The channels bound the Euler rates φ̇ and θ̇ by the tilt
//! threshold ω_t; the yaw rate's coupling would take the felt rate past it. `μ` is the share
//! left to the servos' overshoot.
//!
//! The braking row is the paper's braking law (20)–(21) taken to leg space: the pose at which
//! the braking law projects the platform to stop must have every leg inside its stroke, so from
//! every planned state a stop inside the stroke exists, as the per-axis law guarantees inside
//! Table I's boxes. `m` ([`LegConstraints::margin_m`]) is the room left for the linearisation
//! error, `s` the planned fraction of the leg speed limit.
//!
//! Real-time iteration: the nominal `p̄ᵢ` (and its velocity and acceleration, for `b̄ᵢ`) is the
//! last solved plan at the same absolute time — the plan shifted by one tick, linear between
//! its steps and held past its end; on the first tick, the free response (the held input, no
//! moves). After a fallback the last solved plan stays the nominal until it runs out: the
//! fallback flies it (shifted plan), and the free response of 7 s of held acceleration is no
//! nominal at all — linearised about it, the rows stayed infeasible for 2 s after one failed
//! tick on the twin's slalom. One linearisation, one QP per tick. Leg rows are rewritten in the
//! active-set solver every tick ([`QpSolver::replace_rows`]); H stays factorised.
//!
//! Recorded as four [`ChannelOutput`]s like `boxes` mode: the one solve's time and iterations
//! on the first (longitudinal), zero on the others, so per-tick sums are the tick's.

use std::time::Instant;

use mechanism::{Mechanism, Pose6};
use nalgebra::{DMatrix, DVector};

use crate::channel::ChannelKind;
use crate::config::{Constraints, CueingConfig, LegConstraints, QpBackend};
use crate::mpc::{ChannelMpc, ChannelOutput};
use crate::qp::{build_solver, QpProblem, QpSolution, QpSolver, QpStatus};
use crate::CueingError;

const LEGS: usize = 6;
/// A stroke or braking row enters the QP when its nominal leg length is within this of a
/// bound, m; a speed row when its nominal leg speed is beyond this fraction of its bound. A
/// plan moves far less from one tick to the next (`cuetwin study margin --constraints legs`
/// measures the linearisation error, which grows with the square of that move).
const GATE_LENGTH_M: f64 = 0.1;
const GATE_SPEED_FRACTION: f64 = 0.5;
/// Tilt rows per step (roll, pitch), and the fraction of the tilt threshold beyond which a
/// nominal body rate brings its row into the QP.
const TILT_ROWS: usize = 2;
const GATE_TILT_FRACTION: f64 = 0.5;
/// The share of the tilt threshold the tilt rows leave to the servos: the twin's legs
/// overshoot a planned body rate by up to 0.052 °/s (1.7 % of 3 °/s, emergency_braking's
/// pitch), and the head's rate is judged against the threshold + 0.05 °/s.
const TILT_MARGIN_FRACTION: f64 = 0.03;

/// The body rates about x and y of a ZYX Euler pose `[.., φ, θ, ψ]` moving at `vel`, rad/s,
/// and their gradients as `(coordinate, 0 position | 1 velocity, ∂ω/∂·)` terms.
pub fn body_rates(pose: &[f64; 6], vel: &[f64; 6]) -> [(f64, [(usize, usize, f64); 4]); 2] {
    let (sf, cf) = pose[3].sin_cos();
    let (st, ct) = pose[4].sin_cos();
    let (df, dt, dp) = (vel[3], vel[4], vel[5]);
    [
        (
            df - dp * st,
            [(3, 1, 1.0), (5, 1, -st), (4, 0, -dp * ct), (0, 0, 0.0)],
        ),
        (
            dt * cf + dp * sf * ct,
            [
                (4, 1, cf),
                (5, 1, sf * ct),
                (3, 0, -dt * sf + dp * cf * ct),
                (4, 0, -dp * sf * st),
            ],
        ),
    ]
}

/// Where a hexapod pose coordinate lives: channel, DOF index in the channel.
#[derive(Debug, Clone, Copy)]
struct Coord {
    channel: usize,
    dof: usize,
}

/// Position, velocity and the acceleration of the next step of the six hexapod DOFs at one
/// instant of a plan.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlanPoint {
    pub t_s: f64,
    pub pos: [f64; 6],
    pub vel: [f64; 6],
    /// Acceleration applied from this instant on (the next step's input).
    pub acc: [f64; 6],
}

/// A plan's point at time `t_s`: linear between its points, held past its ends.
pub fn plan_at(plan: &[PlanPoint], t_s: f64) -> PlanPoint {
    let k = plan.partition_point(|p| p.t_s <= t_s);
    let mut out = if k == 0 {
        plan[0]
    } else if k == plan.len() {
        plan[k - 1]
    } else {
        let (a, b) = (&plan[k - 1], &plan[k]);
        let w = (t_s - a.t_s) / (b.t_s - a.t_s);
        let lerp = |x: &[f64; 6], y: &[f64; 6]| std::array::from_fn(|i| x[i] + w * (y[i] - x[i]));
        PlanPoint {
            t_s,
            pos: lerp(&a.pos, &b.pos),
            vel: lerp(&a.vel, &b.vel),
            acc: lerp(&a.acc, &b.acc),
        }
    };
    out.t_s = t_s;
    out
}

/// The leg lengths and their pose Jacobian at one nominal pose.
#[derive(Debug, Clone, Copy)]
struct Linearisation {
    pose: [f64; 6],
    lengths_m: [f64; 6],
    jacobian: [[f64; 6]; 6],
}

impl Linearisation {
    fn at(mech: &Mechanism, pose: [f64; 6]) -> Self {
        let (legs, j) = mech.legs_and_pose_jacobian(&Pose6::from_array(&pose));
        Self {
            pose,
            lengths_m: legs.lengths_m,
            jacobian: std::array::from_fn(|l| std::array::from_fn(|c| j[(l, c)])),
        }
    }

    /// ℓ_l(p̄) − J_l p̄: the constant of the linearised leg length.
    fn offset(&self, leg: usize) -> f64 {
        self.lengths_m[leg]
            - (0..6)
                .map(|c| self.jacobian[leg][c] * self.pose[c])
                .sum::<f64>()
    }

    fn linear(&self, leg: usize, pose: &[f64; 6]) -> f64 {
        self.offset(leg) + (0..6).map(|c| self.jacobian[leg][c] * pose[c]).sum::<f64>()
    }
}

/// The prediction of one quantity (position, velocity or held acceleration) of one hexapod
/// coordinate at one step: `value = φ · x_channel + γ · z[z0..]` (γ over the channel's moves).
#[derive(Debug, Clone)]
struct Prediction {
    channel: usize,
    z0: usize,
    phi: Vec<f64>,
    gamma: Vec<f64>,
}

impl Prediction {
    fn of_z(&self, z: &[f64]) -> f64 {
        self.gamma
            .iter()
            .zip(&z[self.z0..])
            .map(|(g, x)| g * x)
            .sum()
    }
}

/// The coupling rows (legs, then tilt), row-major over the stacked variables, and which of
/// them this tick's QP holds.
struct CouplingRows {
    nz: usize,
    rows: Vec<f64>,
    in_qp: Vec<bool>,
    /// Rows rewritten this tick (entered, changed or left).
    dirty: Vec<usize>,
    /// Rows in this tick's QP (the others are gated out).
    active: usize,
}

impl CouplingRows {
    fn new(n: usize, nz: usize) -> Self {
        Self {
            nz,
            rows: vec![0.0; n * nz],
            in_qp: vec![false; n],
            dirty: Vec::with_capacity(n),
            active: 0,
        }
    }

    /// A new tick: no row rewritten yet, none counted in.
    fn start(&mut self) {
        self.dirty.clear();
        self.active = 0;
    }

    /// Gates row `r` into this tick's QP or out of it. Out: no bounds and a zero row,
    /// rewritten in the solver only if it was in (a row far inside its bounds cannot be
    /// reached by this tick's plan and costs nothing left out). In: the row zeroed for the
    /// caller to write, marked for rewriting.
    fn gate(
        &mut self,
        r: usize,
        enters: bool,
        (lo, hi): (&mut f64, &mut f64),
    ) -> Option<&mut [f64]> {
        let row = &mut self.rows[r * self.nz..(r + 1) * self.nz];
        if !enters {
            (*lo, *hi) = (f64::NEG_INFINITY, f64::INFINITY);
            if self.in_qp[r] {
                row.iter_mut().for_each(|x| *x = 0.0);
                self.in_qp[r] = false;
                self.dirty.push(r);
            }
            return None;
        }
        row.iter_mut().for_each(|x| *x = 0.0);
        self.in_qp[r] = true;
        self.dirty.push(r);
        self.active += 1;
        Some(row)
    }

    fn row(&self, r: usize) -> &[f64] {
        &self.rows[r * self.nz..(r + 1) * self.nz]
    }
}

/// The coupled hexapod MPC.
pub struct HexapodMpc {
    channels: Vec<ChannelMpc>,
    mech: Mechanism,
    settings: LegConstraints,
    /// c_v·T and c_a·T²/2 of the braking law.
    brake_v_s: f64,
    brake_a_s2: f64,
    /// The tilt threshold the body rates are held to, rad/s.
    tilt_limit_radps: f64,
    step_end_s: Vec<f64>,
    /// Offset of each channel's variables in the stacked z, and the total.
    z_offset: Vec<usize>,
    /// First row of each channel's rows, the first coupling row (legs, then tilt), and the
    /// number of leg rows.
    row_offset: Vec<usize>,
    leg_row0: usize,
    n_leg_rows: usize,
    /// `[step 0..=Np][coordinate][position, velocity, acceleration]`.
    predictions: Vec<[[Prediction; 3]; 6]>,
    backend: QpBackend,
    problem: QpProblem,
    solver: Box<dyn QpSolver>,
    solution: QpSolution,
    /// The last solved plan: step 0 (now) to Np; and whether this tick's solve made it.
    plan: Vec<PlanPoint>,
    plan_is_fresh: bool,
    /// This tick's linearisations: per step 0..=Np at the nominal pose, per step 0..Np at the
    /// nominal braking point.
    at_pose: Vec<Linearisation>,
    at_brake: Vec<Linearisation>,
    /// The nominal hexapod velocities per step 0..=Np (for the gate of the speed rows).
    nominal_vel: Vec<[f64; 6]>,
    coupling: CouplingRows,
    // scratch
    f: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    free: Vec<[[f64; 3]; 6]>,
}

/// Where each hexapod coordinate `[x, y, z, roll, pitch, yaw]` is driven.
fn coordinates(channels: &[ChannelMpc]) -> Result<[Coord; 6], CueingError> {
    let mut out: [Option<Coord>; 6] = [None; 6];
    for (c, m) in channels.iter().enumerate() {
        for (j, d) in m.channel.dofs.iter().enumerate() {
            if let Some(q) = d.hexapod_index() {
                out[q] = Some(Coord { channel: c, dof: j });
            }
        }
    }
    let mut coords = [Coord { channel: 0, dof: 0 }; 6];
    for (q, c) in out.iter().enumerate() {
        coords[q] =
            c.ok_or_else(|| CueingError::Model(format!("no channel drives pose coordinate {q}")))?;
    }
    Ok(coords)
}

impl HexapodMpc {
    /// The four channels of `cfg` coupled through `mech`'s legs.
    pub fn new(cfg: &CueingConfig, mech: &Mechanism) -> Result<Self, CueingError> {
        cfg.validate()?;
        if cfg.constraints != Constraints::Legs {
            return Err(CueingError::Config {
                field: "constraints".into(),
                problem: format!("`{}` asks for the per-channel MPCs", cfg.constraints.name()),
                fix: "build mpc::ChannelMpc per channel, or set constraints = \"legs\"".into(),
            });
        }
        let channels: Vec<ChannelMpc> = ChannelKind::ALL
            .iter()
            .map(|&k| ChannelMpc::new(k, cfg))
            .collect::<Result<_, _>>()?;
        let coords = coordinates(&channels)?;
        let np = cfg.prediction_steps();
        let mut z_offset = vec![0];
        let mut row_offset = vec![0];
        for m in &channels {
            z_offset.push(z_offset.last().unwrap() + m.n_vars());
            row_offset.push(row_offset.last().unwrap() + m.n_rows());
        }
        let nz = *z_offset.last().unwrap();
        let leg_row0 = *row_offset.last().unwrap();
        let n_leg_rows = 3 * np * LEGS;
        let n_coupling = n_leg_rows + TILT_ROWS * np;
        let m_rows = leg_row0 + n_coupling;

        let mut h = DMatrix::zeros(nz, nz);
        let mut a = DMatrix::zeros(m_rows, nz);
        let mut lower = vec![f64::NEG_INFINITY; m_rows];
        let mut upper = vec![f64::INFINITY; m_rows];
        for (c, m) in channels.iter().enumerate() {
            let (z0, r0) = (z_offset[c], row_offset[c]);
            let p = &m.problem;
            h.view_mut((z0, z0), (p.n_vars(), p.n_vars()))
                .copy_from(&p.h);
            a.view_mut((r0, z0), (p.n_rows(), p.n_vars()))
                .copy_from(&p.a);
            lower[r0..r0 + p.n_rows()].copy_from_slice(p.lower.as_slice());
            upper[r0..r0 + p.n_rows()].copy_from_slice(p.upper.as_slice());
        }
        let problem = QpProblem {
            h,
            a,
            lower: DVector::from_vec(lower.clone()),
            upper: DVector::from_vec(upper.clone()),
        };
        let solver = build_solver(cfg.qp, &problem)?;

        let predictions = (0..=np)
            .map(|i| {
                std::array::from_fn(|q| {
                    let Coord { channel, dof } = coords[q];
                    let m = &channels[channel];
                    let state_rows = [2 * dof, 2 * dof + 1, m.input_offset() + dof];
                    std::array::from_fn(|k| {
                        let row = state_rows[k];
                        let g = &m.gamma[i];
                        Prediction {
                            channel,
                            z0: z_offset[channel],
                            phi: m.phi[i].row(row).iter().copied().collect(),
                            gamma: (0..m.n_moves_vars()).map(|v| g[(row, v)]).collect(),
                        }
                    })
                })
            })
            .collect();
        let b = cfg.braking;
        Ok(Self {
            step_end_s: channels[0].step_end_s.clone(),
            channels,
            mech: mech.clone(),
            settings: cfg.legs,
            brake_v_s: b.c_v * b.t_s,
            brake_a_s2: b.c_a * b.t_s * b.t_s / 2.0,
            tilt_limit_radps: cfg.tilt_rate_limit_radps(),
            z_offset,
            row_offset,
            leg_row0,
            n_leg_rows,
            predictions,
            backend: cfg.qp,
            solver,
            solution: QpSolution::default(),
            plan: Vec::new(),
            plan_is_fresh: false,
            at_pose: Vec::with_capacity(np + 1),
            at_brake: Vec::with_capacity(np),
            nominal_vel: Vec::with_capacity(np + 1),
            coupling: CouplingRows::new(n_coupling, nz),
            f: vec![0.0; nz],
            lo: lower,
            hi: upper,
            free: vec![[[0.0; 3]; 6]; np + 1],
            problem,
        })
    }

    /// The channel MPCs (their states are assembled by the caller; their solutions are this
    /// MPC's, split per channel).
    pub fn channels(&self) -> &[ChannelMpc] {
        &self.channels
    }

    pub fn channels_mut(&mut self) -> &mut [ChannelMpc] {
        &mut self.channels
    }

    pub fn n_vars(&self) -> usize {
        self.problem.n_vars()
    }

    pub fn n_rows(&self) -> usize {
        self.problem.n_rows()
    }

    /// Coupling rows: the leg strokes, leg speeds, leg braking law and the body tilt rates
    /// (the rest are the channels').
    pub fn n_leg_rows(&self) -> usize {
        self.problem.n_rows() - self.leg_row0
    }

    /// Coupling rows in the last tick's QP: those near their bounds at the nominal trajectory.
    pub fn active_leg_rows(&self) -> usize {
        self.coupling.active
    }

    /// Solves this tick's coupled QP from the channels' assembled states; `reference(c, t, out)`
    /// gives channel `c`'s cue references `t` s from now (as [`ChannelMpc::solve`]'s).
    pub fn solve(
        &mut self,
        now_s: f64,
        reference: &dyn Fn(usize, f64, &mut [f64]),
    ) -> Vec<ChannelOutput> {
        let start = Instant::now();
        for (c, m) in self.channels.iter_mut().enumerate() {
            m.prepare(&|t, out: &mut [f64]| reference(c, t, out));
            let (f, lo, hi) = m.last_qp_vectors();
            let (z0, r0) = (self.z_offset[c], self.row_offset[c]);
            self.f[z0..z0 + f.len()].copy_from_slice(f);
            self.lo[r0..r0 + lo.len()].copy_from_slice(lo);
            self.hi[r0..r0 + hi.len()].copy_from_slice(hi);
        }
        self.free_response();
        self.linearise(now_s);
        self.leg_rows_and_bounds();
        self.tilt_rows_and_bounds();
        let status = self.solve_qp();
        let solve_time_s = start.elapsed().as_secs_f64();
        let iterations = self.solution.iterations;
        let held = self.solver.warm_start_held();
        let leg_conflicts = self.leg_conflicts(status);
        let mut outs = Vec::with_capacity(self.channels.len());
        for (c, m) in self.channels.iter_mut().enumerate() {
            let (z0, z1) = (self.z_offset[c], self.z_offset[c + 1]);
            let (r0, r1) = (self.row_offset[c], self.row_offset[c + 1]);
            let s = &mut m.last_solution;
            s.z.clear();
            s.z.extend_from_slice(&self.solution.z[z0..z1]);
            s.dual.clear();
            s.dual.extend_from_slice(&self.solution.dual[r0..r1]);
            s.objective = self.solution.objective;
            s.iterations = iterations;
            s.active.clear();
            let first = c == 0;
            let mut out = m.finish(
                now_s,
                status,
                if first { solve_time_s } else { 0.0 },
                if first { iterations } else { 0 },
                held,
            );
            if first {
                out.conflicts.extend(leg_conflicts.iter().cloned());
            }
            outs.push(out);
        }
        // a solve the channels refuse (non-finite) leaves the last plan the nominal, as a fallback
        self.plan_is_fresh =
            status == QpStatus::Solved && self.solution.z.iter().all(|x| x.is_finite());
        if self.plan_is_fresh {
            self.store_plan(now_s);
        }
        outs
    }

    /// Every prediction's value at z = 0 (the held input): `free[i][q][k]`.
    fn free_response(&mut self) {
        for (i, row) in self.predictions.iter().enumerate() {
            for q in 0..6 {
                for k in 0..3 {
                    let p = &row[q][k];
                    let x = self.channels[p.channel].state();
                    self.free[i][q][k] = p.phi.iter().zip(x.iter()).map(|(a, b)| a * b).sum();
                }
            }
        }
    }

    /// The nominal trajectory (previous plan shifted, or the free response) and its
    /// linearisations.
    fn linearise(&mut self, now_s: f64) {
        let np = self.step_end_s.len();
        self.at_pose.clear();
        self.at_brake.clear();
        self.nominal_vel.clear();
        // a plan that fallbacks have outlived says nothing of now
        let planned = self.plan.last().is_some_and(|p| p.t_s >= now_s);
        for i in 0..=np {
            let t = if i == 0 { 0.0 } else { self.step_end_s[i - 1] };
            let nominal = if i == 0 || !planned {
                // now: the measured state is exact; no plan: the free response
                let f = &self.free[i];
                let next = &self.free[(i + 1).min(np)];
                PlanPoint {
                    t_s: now_s + t,
                    pos: std::array::from_fn(|q| f[q][0]),
                    vel: std::array::from_fn(|q| f[q][1]),
                    acc: std::array::from_fn(|q| next[q][2]),
                }
            } else {
                plan_at(&self.plan, now_s + t)
            };
            self.at_pose
                .push(Linearisation::at(&self.mech, nominal.pos));
            self.nominal_vel.push(nominal.vel);
            if i < np {
                let b = std::array::from_fn(|q| {
                    nominal.pos[q]
                        + self.brake_v_s * nominal.vel[q]
                        + self.brake_a_s2 * nominal.acc[q]
                });
                self.at_brake.push(Linearisation::at(&self.mech, b));
            }
        }
    }

    /// Writes the leg rows (stroke, speed, braking; each `[step][leg]`) into the coupling rows and
    /// their bounds, shifted by the free response, into `lo`/`hi`.
    fn leg_rows_and_bounds(&mut self) {
        let np = self.step_end_s.len();
        let m = self.settings.margin_m;
        let legs = &self.mech.legs;
        let nominal_vel = &self.nominal_vel;
        self.coupling.start();
        for kind in 0..3 {
            for s in 0..np {
                for l in 0..LEGS {
                    let r = (kind * np + s) * LEGS + l;
                    let (range_lo, range_hi) = legs[l].length_range_m();
                    // (step, quantity, weight): position 0, velocity 1, held acceleration 2
                    let (lin, terms, lo, hi) = match kind {
                        0 => (
                            &self.at_pose[s + 1],
                            [(s + 1, 0, 1.0), (0, 0, 0.0), (0, 0, 0.0)],
                            range_lo + m,
                            range_hi - m,
                        ),
                        1 => {
                            let v = self.settings.speed_fraction * legs[l].velocity_limit_mps;
                            (
                                &self.at_pose[s + 1],
                                [(s + 1, 1, 1.0), (0, 0, 0.0), (0, 0, 0.0)],
                                -v,
                                v,
                            )
                        }
                        _ => (
                            &self.at_brake[s],
                            [
                                (s, 0, 1.0),
                                (s, 1, self.brake_v_s),
                                (s + 1, 2, self.brake_a_s2),
                            ],
                            range_lo + m,
                            range_hi - m,
                        ),
                    };
                    // a row whose nominal value is far inside its bounds cannot be reached by
                    // this tick's plan: left out (a zero row, no bounds), it costs nothing
                    let (nominal, gate) = match kind {
                        1 => {
                            let v: f64 = (0..6)
                                .map(|q| lin.jacobian[l][q] * nominal_vel[s + 1][q])
                                .sum();
                            (v, GATE_SPEED_FRACTION * hi)
                        }
                        _ => (lin.lengths_m[l], GATE_LENGTH_M),
                    };
                    let enters = !(nominal > lo + gate && nominal < hi - gate);
                    let i = self.leg_row0 + r;
                    let bounds = (&mut self.lo[i], &mut self.hi[i]);
                    let Some(row) = self.coupling.gate(r, enters, bounds) else {
                        continue;
                    };
                    let mut at_zero = if kind == 1 { 0.0 } else { lin.offset(l) };
                    for &(step, k, w) in terms.iter().filter(|t| t.2 != 0.0) {
                        for q in 0..6 {
                            let jw = lin.jacobian[l][q] * w;
                            if jw == 0.0 {
                                continue;
                            }
                            let p = &self.predictions[step][q][k];
                            at_zero += jw * self.free[step][q][k];
                            for (o, g) in row[p.z0..].iter_mut().zip(&p.gamma) {
                                *o += jw * g;
                            }
                        }
                    }
                    self.lo[self.leg_row0 + r] = lo - at_zero;
                    self.hi[self.leg_row0 + r] = hi - at_zero;
                }
            }
        }
    }

    /// Writes the tilt rows (`[step][roll, pitch]`, after the leg rows) and their bounds,
    /// linearised about the nominal trajectory and shifted by the free response.
    fn tilt_rows_and_bounds(&mut self) {
        let np = self.step_end_s.len();
        let w = self.tilt_limit_radps * (1.0 - TILT_MARGIN_FRACTION);
        for s in 0..np {
            let (pose, vel) = (self.at_pose[s + 1].pose, self.nominal_vel[s + 1]);
            for (axis, (rate, grad)) in body_rates(&pose, &vel).into_iter().enumerate() {
                let r = self.n_leg_rows + TILT_ROWS * s + axis;
                let enters = rate.abs() >= GATE_TILT_FRACTION * w;
                let i = self.leg_row0 + r;
                let bounds = (&mut self.lo[i], &mut self.hi[i]);
                let Some(row) = self.coupling.gate(r, enters, bounds) else {
                    continue;
                };
                // ω ≈ ω̄ + Σ g (v − v̄), v = free + γ·z
                let mut at_zero = rate;
                for &(q, k, g) in grad.iter().filter(|t| t.2 != 0.0) {
                    let nominal = if k == 0 { pose[q] } else { vel[q] };
                    at_zero += g * (self.free[s + 1][q][k] - nominal);
                    let p = &self.predictions[s + 1][q][k];
                    for (o, gm) in row[p.z0..].iter_mut().zip(&p.gamma) {
                        *o += g * gm;
                    }
                }
                self.lo[self.leg_row0 + r] = -w - at_zero;
                self.hi[self.leg_row0 + r] = w - at_zero;
            }
        }
    }

    fn solve_qp(&mut self) -> QpStatus {
        let nz = self.f.len();
        let mut replaced = true;
        for &r in &self.coupling.dirty {
            let row = self.coupling.row(r);
            if self.solver.replace_rows(self.leg_row0 + r, row).is_err() {
                replaced = false;
                break;
            }
        }
        if !replaced {
            // a backend with a fixed A (clarabel, the certifying reference) is rebuilt
            for (r, row) in self.coupling.rows.chunks_exact(nz).enumerate() {
                for (c, v) in row.iter().enumerate() {
                    self.problem.a[(self.leg_row0 + r, c)] = *v;
                }
            }
            // the backend decides from the bounds which rows exist (gated rows have none)
            self.problem.lower.copy_from_slice(&self.lo);
            self.problem.upper.copy_from_slice(&self.hi);
            match build_solver(self.backend, &self.problem) {
                Ok(s) => self.solver = s,
                Err(_) => return QpStatus::NumericalError,
            }
        }
        let status = self
            .solver
            .solve(&self.f, &self.lo, &self.hi, &mut self.solution);
        self.solution.dual.resize(self.problem.n_rows(), 0.0);
        self.solution.z.resize(nz, 0.0);
        status
    }

    /// Coupling rows in the last infeasibility certificate, as `leg_<n>.stroke|speed|braking`
    /// or `tilt.roll_rate|pitch_rate`.
    fn leg_conflicts(&self, status: QpStatus) -> Vec<String> {
        if status != QpStatus::Infeasible {
            return Vec::new();
        }
        let y = &self.solution.dual;
        let big = y.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let np = self.step_end_s.len();
        let mut names: Vec<String> = (self.leg_row0..y.len())
            .filter(|&i| big > 0.0 && y[i].abs() > 1e-9 * big)
            .map(|i| {
                let r = i - self.leg_row0;
                if r >= self.n_leg_rows {
                    let axis = ["roll_rate", "pitch_rate"][(r - self.n_leg_rows) % TILT_ROWS];
                    return format!("tilt.{axis}");
                }
                let kind = ["stroke", "speed", "braking"][r / (np * LEGS)];
                format!("{}.{kind}", self.mech.legs[r % LEGS].name)
            })
            .collect();
        names.sort();
        names.dedup();
        names
    }

    /// The solved plan's pose, velocity and next acceleration at steps 0..=Np.
    fn store_plan(&mut self, now_s: f64) {
        let np = self.step_end_s.len();
        let z = &self.solution.z;
        let value =
            |i: usize, q: usize, k: usize| self.free[i][q][k] + self.predictions[i][q][k].of_z(z);
        self.plan = (0..=np)
            .map(|i| PlanPoint {
                t_s: now_s + if i == 0 { 0.0 } else { self.step_end_s[i - 1] },
                pos: std::array::from_fn(|q| value(i, q, 0)),
                vel: std::array::from_fn(|q| value(i, q, 1)),
                acc: std::array::from_fn(|q| value((i + 1).min(np), q, 2)),
            })
            .collect();
    }

    /// The last solved plan (kept through fallbacks; empty before the first solve).
    pub fn plan(&self) -> &[PlanPoint] {
        &self.plan
    }

    /// For the last solved plan: the largest difference between the linearised and the exact
    /// leg length over the horizon, m, and the same within the first `within_s` seconds.
    pub fn linearisation_error_m(&self, within_s: f64) -> Option<(f64, f64)> {
        // the linearisations are this tick's: only a plan this tick solved pairs with them
        if !self.plan_is_fresh {
            return None;
        }
        let now = self.plan[0].t_s;
        let (mut all, mut early) = (0.0f64, 0.0f64);
        for (p, lin) in self.plan.iter().zip(&self.at_pose).skip(1) {
            let exact = self.mech.inverse(&Pose6::from_array(&p.pos)).lengths_m;
            for l in 0..LEGS {
                let e = (lin.linear(l, &p.pos) - exact[l]).abs();
                all = all.max(e);
                if p.t_s - now <= within_s + 1e-9 {
                    early = early.max(e);
                }
            }
        }
        Some((all, early))
    }
}
