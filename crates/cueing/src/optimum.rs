//! The offline optimum: the best cue any algorithm could give on the ideal platform for a
//! given drive — full knowledge of the drive, the MPC's cost (14) and limits, the whole drive
//! as one sparse QP per channel, solved with clarabel. It is the measuring stick of every
//! fidelity table.
//!
//! # Model: the evaluation's own, exactly
//!
//! Per channel, state `s_k = [p_0, v_0, p_1, v_1, …, x_organ(cue 0), …]` at tick k (platform
//! DOF positions and velocities, then each cue's organ filter state), input `u_k` (the DOF
//! accelerations held over tick k). The ideal plant integrates `p̈ = u` exactly; the simulator
//! cue of tick k is the channel map of `(p_k, v_k, u_k)` (what [`crate::sim::simulator_cue`]
//! computes from the plant's tick state); the perceived cue is the discrete organ filter of
//! [`vestibular::Perception`], `ŷ_k = C x_k + D c_k`, `x_{k+1} = A x_k + B c_k`. So
//! `s_{k+1} = A_s s_k + B_s u_k` and `ŷ_k = C_y s_k + D_y u_k`, and replaying the optimal
//! accelerations through [`crate::sim::replay`] reproduces the optimum's perceived cue (tested
//! to 1e-8).
//!
//! # Problem (per channel)
//!
//! Variables per tick: `u_k`, `Δu_k`, `ŷ_k`, `s_{k+1}`. Equalities: the dynamics, `ŷ_k` as
//! above, `Δu_k = u_k − u_{k−1}` (`u_{−1} = 0`); start at rest in neutral (`s_0 = 0`).
//! Bounds on every tick: Table I position, velocity (tilt rates under the tilt-rate limit) and
//! acceleration. Cost, summed over the ticks, the MPC's (14) with its weights:
//! `(ŷ_k − r_k)ᵀQ_δ(ŷ_k − r_k) + Δu_kᵀQ_λΔu_k + q_kᵀQ_q q_k` with `q_k` the positions and
//! velocities of `s_{k+1}` and the acceleration `u_k`.

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};
use scenario::VehicleTrace;
use serde::Serialize;

use crate::channel::{organ_for, Channel, ChannelKind};
use crate::config::CueingConfig;
use crate::mpc::{planning_limits, CostWeights};
use crate::CueingError;

/// One channel's whole-drive problem in the evaluation's discrete model (see the module docs).
#[derive(Debug, Clone)]
pub struct ChannelProblem {
    pub kind: ChannelKind,
    pub channel: Channel,
    pub a_s: DMatrix<f64>,
    pub b_s: DMatrix<f64>,
    pub c_y: DMatrix<f64>,
    pub d_y: DMatrix<f64>,
    pub weights: CostWeights,
    /// Per DOF: position, velocity, acceleration bounds (symmetric).
    pub bounds: Vec<[f64; 3]>,
    /// Per tick, the reference of each cue of the channel (perceived vehicle motion).
    pub reference: Vec<Vec<f64>>,
    /// Ticks at the start of the drive during which the platform must stay at rest in neutral
    /// (every input zero); 0 for the optimum itself (see [`crate::bound`]).
    pub rest_ticks: usize,
}

impl ChannelProblem {
    pub fn n_dofs(&self) -> usize {
        self.b_s.ncols()
    }

    pub fn n_states(&self) -> usize {
        self.a_s.nrows()
    }

    pub fn n_cues(&self) -> usize {
        self.c_y.nrows()
    }

    /// Builds the problem of `kind` for a drive whose perceived vehicle motion is `perceived`
    /// (`[f_x, f_y, f_z − g, ω_x, ω_y, ω_z]` per tick) at tick `ts_s`.
    pub fn build(
        kind: ChannelKind,
        cfg: &CueingConfig,
        perceived: &[[f64; 6]],
        ts_s: f64,
    ) -> Result<Self, CueingError> {
        let channel = Channel::new(kind, cfg.rails);
        let organs = cfg.vestibular.model().organ_models()?;
        let nd = channel.dofs.len();
        let ny = channel.cues.len();
        let filters = channel
            .cues
            .iter()
            .map(|c| organ_for(&organs, c.axis).discretize(ts_s))
            .collect::<Result<Vec<_>, _>>()?;
        let ns = 2 * nd + filters.iter().map(|f| f.a.nrows()).sum::<usize>();
        let mut a_s = DMatrix::zeros(ns, ns);
        let mut b_s = DMatrix::zeros(ns, nd);
        let mut c_y = DMatrix::zeros(ny, ns);
        let mut d_y = DMatrix::zeros(ny, nd);
        for j in 0..nd {
            // the exact double integrator over one held tick
            a_s[(2 * j, 2 * j)] = 1.0;
            a_s[(2 * j, 2 * j + 1)] = ts_s;
            a_s[(2 * j + 1, 2 * j + 1)] = 1.0;
            b_s[(2 * j, j)] = 0.5 * ts_s * ts_s;
            b_s[(2 * j + 1, j)] = ts_s;
        }
        let mut off = 2 * nd;
        for (ci, (cue, f)) in channel.cues.iter().zip(&filters).enumerate() {
            let k = f.a.nrows();
            // the simulator cue c = Σ pos·p + vel·v + acc·u enters the filter
            let mut cue_s = DVector::zeros(ns);
            let mut cue_u = DVector::zeros(nd);
            for j in 0..nd {
                cue_s[2 * j] = cue.pos[j];
                cue_s[2 * j + 1] = cue.vel[j];
                cue_u[j] = cue.acc[j];
            }
            a_s.view_mut((off, off), (k, k)).copy_from(&f.a);
            let bcol = f.b.column(0);
            for r in 0..k {
                for c in 0..ns {
                    a_s[(off + r, c)] += bcol[r] * cue_s[c];
                }
                for j in 0..nd {
                    b_s[(off + r, j)] += bcol[r] * cue_u[j];
                }
            }
            let d = f.d[(0, 0)];
            c_y.view_mut((ci, off), (1, k)).copy_from(&f.c);
            for c in 0..ns {
                c_y[(ci, c)] += d * cue_s[c];
            }
            for j in 0..nd {
                d_y[(ci, j)] = d * cue_u[j];
            }
            off += k;
        }
        let limits = planning_limits(&channel, cfg);
        let weights = CostWeights::of(&channel, cfg, &limits);
        let bounds = limits
            .iter()
            .map(|l| [l.position, l.velocity, l.acceleration])
            .collect();
        let reference = perceived
            .iter()
            .map(|r| channel.cues.iter().map(|c| r[c.axis.index()]).collect())
            .collect();
        Ok(Self {
            kind,
            channel,
            a_s,
            b_s,
            c_y,
            d_y,
            weights,
            bounds,
            reference,
            rest_ticks: 0,
        })
    }

    /// The states and perceived cues of input sequence `u` from rest: `(s_1…s_N, ŷ_0…ŷ_{N−1})`.
    pub fn simulate(&self, u: &[Vec<f64>]) -> (Vec<DVector<f64>>, Vec<DVector<f64>>) {
        let mut s = DVector::zeros(self.n_states());
        let mut states = Vec::with_capacity(u.len());
        let mut cues = Vec::with_capacity(u.len());
        for uk in u {
            let uk = DVector::from_column_slice(uk);
            cues.push(&self.c_y * &s + &self.d_y * &uk);
            s = &self.a_s * &s + &self.b_s * &uk;
            states.push(s.clone());
        }
        (states, cues)
    }

    /// Cost (14) of an input sequence, summed over the ticks (the constant term included).
    pub fn cost(&self, u: &[Vec<f64>]) -> f64 {
        let (states, cues) = self.simulate(u);
        let w = &self.weights;
        let mut j = 0.0;
        let mut prev = vec![0.0; self.n_dofs()];
        for (k, uk) in u.iter().enumerate() {
            for (ci, y) in cues[k].iter().enumerate() {
                let e = y - self.reference[k][ci];
                j += w.cues[ci] * e * e;
            }
            for d in 0..self.n_dofs() {
                let (p, v) = (states[k][2 * d], states[k][2 * d + 1]);
                let du = uk[d] - prev[d];
                j += w.position[d] * p * p
                    + w.velocity[d] * v * v
                    + w.acceleration[d] * uk[d] * uk[d]
                    + w.moves[d] * du * du;
            }
            prev.clone_from(uk);
        }
        j
    }

    /// Largest amount by which an input sequence crosses a bound, in the bound's units.
    pub fn max_violation(&self, u: &[Vec<f64>]) -> f64 {
        let (states, _) = self.simulate(u);
        let mut worst: f64 = 0.0;
        for (k, uk) in u.iter().enumerate() {
            for (d, b) in self.bounds.iter().enumerate() {
                worst = worst
                    .max(states[k][2 * d].abs() - b[0])
                    .max(states[k][2 * d + 1].abs() - b[1])
                    .max(uk[d].abs() - b[2]);
            }
        }
        worst.max(0.0)
    }
}

/// How clarabel ended on a channel's whole-drive QP.
#[derive(Debug, Clone, Serialize)]
pub struct ChannelSolve {
    pub channel: ChannelKind,
    pub status: String,
    pub iterations: u32,
    pub solve_s: f64,
    pub variables: usize,
    pub constraints: usize,
    /// Cost (14) of the solution, recomputed by simulating its inputs.
    pub cost: f64,
    /// Largest bound crossing of the simulated solution (m, m/s, m/s² or rad, rad/s, rad/s²).
    pub max_violation: f64,
    /// Largest residual of the QP's own equality rows.
    pub max_equality_residual: f64,
}

/// Triplets of a sparse matrix under construction.
#[derive(Default)]
struct Triplets {
    rows: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
}

impl Triplets {
    fn push(&mut self, r: usize, c: usize, v: f64) {
        if v != 0.0 {
            self.rows.push(r);
            self.cols.push(c);
            self.vals.push(v);
        }
    }

    fn csc(self, m: usize, n: usize) -> CscMatrix<f64> {
        CscMatrix::new_from_triplets(m, n, self.rows, self.cols, self.vals)
    }
}

/// Variable layout of one tick: `[u (nd), Δu (nd), ŷ (ny), s_{k+1} (ns)]`, from `offset`.
#[derive(Debug, Clone, Copy)]
struct Layout {
    offset: usize,
    nd: usize,
    ny: usize,
    ns: usize,
}

impl Layout {
    fn of(p: &ChannelProblem, offset: usize) -> Self {
        Layout {
            offset,
            nd: p.n_dofs(),
            ny: p.n_cues(),
            ns: p.n_states(),
        }
    }
    fn block(&self) -> usize {
        2 * self.nd + self.ny + self.ns
    }
    fn u(&self, k: usize, j: usize) -> usize {
        self.offset + k * self.block() + j
    }
    fn du(&self, k: usize, j: usize) -> usize {
        self.offset + k * self.block() + self.nd + j
    }
    fn y(&self, k: usize, i: usize) -> usize {
        self.offset + k * self.block() + 2 * self.nd + i
    }
    /// Component `i` of `s_{k+1}`.
    fn s(&self, k: usize, i: usize) -> usize {
        self.offset + k * self.block() + 2 * self.nd + self.ny + i
    }
}

/// One sparse QP under construction: channels side by side, equality rows (zero cone) and
/// one-sided rows `a·z ≤ b` (non-negative cone).
#[derive(Default)]
struct Assembly {
    n: usize,
    p: Triplets,
    q: Vec<f64>,
    eq: Triplets,
    b_eq: Vec<f64>,
    ineq: Triplets,
    b_in: Vec<f64>,
}

/// A solved assembly.
struct Solved {
    x: Vec<f64>,
    status: &'static str,
    iterations: u32,
    solve_s: f64,
    max_equality_residual: f64,
}

impl Assembly {
    /// Appends a channel's variables, cost, dynamics and bounds; returns its layout.
    fn add_channel(&mut self, p: &ChannelProblem) -> Layout {
        let lay = Layout::of(p, self.n);
        let n_ticks = p.reference.len();
        self.n += n_ticks * lay.block();
        self.q.resize(self.n, 0.0);
        let w = &p.weights;
        let (nd, ny, ns) = (lay.nd, lay.ny, lay.ns);
        for k in 0..n_ticks {
            for j in 0..nd {
                self.p
                    .push(lay.u(k, j), lay.u(k, j), 2.0 * w.acceleration[j]);
                self.p.push(lay.du(k, j), lay.du(k, j), 2.0 * w.moves[j]);
                self.p
                    .push(lay.s(k, 2 * j), lay.s(k, 2 * j), 2.0 * w.position[j]);
                self.p.push(
                    lay.s(k, 2 * j + 1),
                    lay.s(k, 2 * j + 1),
                    2.0 * w.velocity[j],
                );
            }
            for i in 0..ny {
                self.p.push(lay.y(k, i), lay.y(k, i), 2.0 * w.cues[i]);
                self.q[lay.y(k, i)] = -2.0 * w.cues[i] * p.reference[k][i];
            }
            // s_{k+1} = A_s s_k + B_s u_k and ŷ_k = C_y s_k + D_y u_k
            for i in 0..ns {
                self.linear_row(lay, k, lay.s(k, i), (&p.a_s, &p.b_s), i);
            }
            for i in 0..ny {
                self.linear_row(lay, k, lay.y(k, i), (&p.c_y, &p.d_y), i);
            }
            // Δu_k − u_k + u_{k−1} = 0
            for j in 0..nd {
                let row = self.b_eq.len();
                self.eq.push(row, lay.du(k, j), 1.0);
                self.eq.push(row, lay.u(k, j), -1.0);
                if k > 0 {
                    self.eq.push(row, lay.u(k - 1, j), 1.0);
                }
                self.b_eq.push(0.0);
            }
            if k < p.rest_ticks {
                for j in 0..nd {
                    self.two_sided(&[(lay.u(k, j), 1.0)], 0.0, 0.0);
                }
            }
            for (j, bd) in p.bounds.iter().enumerate() {
                for (var, bound) in [
                    (lay.s(k, 2 * j), bd[0]),
                    (lay.s(k, 2 * j + 1), bd[1]),
                    (lay.u(k, j), bd[2]),
                ] {
                    self.two_sided(&[(var, 1.0)], -bound, bound);
                }
            }
        }
        lay
    }

    /// The equality `z_out − M_s[i] · s_k − M_u[i] · u_k = 0` of tick `k` (`s_0 = 0`).
    fn linear_row(
        &mut self,
        lay: Layout,
        k: usize,
        out: usize,
        (m_s, m_u): (&DMatrix<f64>, &DMatrix<f64>),
        i: usize,
    ) {
        let row = self.b_eq.len();
        self.eq.push(row, out, 1.0);
        if k > 0 {
            for c in 0..m_s.ncols() {
                self.eq.push(row, lay.s(k - 1, c), -m_s[(i, c)]);
            }
        }
        for j in 0..m_u.ncols() {
            self.eq.push(row, lay.u(k, j), -m_u[(i, j)]);
        }
        self.b_eq.push(0.0);
    }

    /// `lo ≤ Σ coef · z_var ≤ hi`.
    fn two_sided(&mut self, terms: &[(usize, f64)], lo: f64, hi: f64) {
        for (sign, bound) in [(1.0, hi), (-1.0, -lo)] {
            let row = self.b_in.len();
            for &(var, coef) in terms {
                self.ineq.push(row, var, sign * coef);
            }
            self.b_in.push(bound);
        }
    }

    fn solve(self, eps: f64, what: &str) -> Result<Solved, CueingError> {
        let (n, n_eq) = (self.n, self.b_eq.len());
        let m = n_eq + self.b_in.len();
        // the inequality rows below the equalities
        let mut a = self.eq;
        for ((r, c), v) in self
            .ineq
            .rows
            .iter()
            .zip(&self.ineq.cols)
            .zip(&self.ineq.vals)
        {
            a.push(n_eq + r, *c, *v);
        }
        let mut b = self.b_eq;
        b.extend(self.b_in);
        let cones = [
            SupportedConeT::ZeroConeT(n_eq),
            SupportedConeT::NonnegativeConeT(m - n_eq),
        ];
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(200)
            .tol_gap_abs(eps)
            .tol_gap_rel(eps)
            .tol_feas(eps)
            .build()
            .map_err(|e| CueingError::Model(format!("clarabel settings: {e:?}")))?;
        let start = Instant::now();
        let pcsc = self.p.csc(n, n);
        let acsc = a.csc(m, n);
        let mut solver = DefaultSolver::new(&pcsc, &self.q, &acsc, &b, &cones, settings)
            .map_err(|e| CueingError::Model(format!("clarabel setup of {what}: {e:?}")))?;
        solver.solve();
        let solve_s = start.elapsed().as_secs_f64();
        let sol = &solver.solution;
        let status = match sol.status {
            SolverStatus::Solved => "solved",
            SolverStatus::AlmostSolved => "almost_solved",
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => "infeasible",
            SolverStatus::MaxIterations => "iteration_limit",
            _ => "numerical_error",
        };
        if !matches!(status, "solved" | "almost_solved") {
            return Err(CueingError::Model(format!(
                "{what} ended {status} after {} iterations",
                sol.iterations
            )));
        }
        // the residual of the equality rows, from the matrix itself
        let mut ax = vec![0.0; m];
        for (col, w) in acsc.colptr.windows(2).enumerate() {
            for idx in w[0]..w[1] {
                ax[acsc.rowval[idx]] += acsc.nzval[idx] * sol.x[col];
            }
        }
        let residual = (0..n_eq).map(|r| (ax[r] - b[r]).abs()).fold(0.0, f64::max);
        Ok(Solved {
            x: sol.x.clone(),
            status,
            iterations: sol.iterations,
            solve_s,
            max_equality_residual: residual,
        })
    }
}

/// The accelerations of a channel from a solved assembly, and its figures.
fn channel_result(p: &ChannelProblem, lay: Layout, s: &Solved) -> (Vec<Vec<f64>>, ChannelSolve) {
    let u: Vec<Vec<f64>> = (0..p.reference.len())
        .map(|k| (0..lay.nd).map(|j| s.x[lay.u(k, j)]).collect())
        .collect();
    let report = ChannelSolve {
        channel: p.kind,
        status: s.status.into(),
        iterations: s.iterations,
        solve_s: s.solve_s,
        variables: p.reference.len() * lay.block(),
        constraints: p.reference.len() * (lay.ns + lay.ny + lay.nd + 6 * lay.nd),
        cost: p.cost(&u),
        max_violation: p.max_violation(&u),
        max_equality_residual: s.max_equality_residual,
    };
    (u, report)
}

/// Solves one channel's whole-drive QP; the optimal accelerations per tick and the solve's
/// figures. `eps`: clarabel's gap and feasibility tolerance.
pub fn solve_channel(
    p: &ChannelProblem,
    eps: f64,
) -> Result<(Vec<Vec<f64>>, ChannelSolve), CueingError> {
    let mut asm = Assembly::default();
    let lay = asm.add_channel(p);
    let what = format!("the {} channel's whole-drive optimum", p.kind.name());
    let solved = asm.solve(eps, &what)?;
    Ok(channel_result(p, lay, &solved))
}

/// One nonlinear limit of the mechanism at a hexapod pose: `lo ≤ value ≤ hi`, with the
/// value's gradient with respect to `[x, y, z, roll, pitch, yaw]` (m, rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NonlinearLimit {
    pub value: f64,
    pub gradient: [f64; 6],
    pub lo: f64,
    pub hi: f64,
    /// Within this of a bound the limit enters the QP (its units).
    pub margin: f64,
}

/// The machine's workspace as nonlinear limits of the hexapod pose (leg strokes, passive
/// joint angles) — the interface through which the optimum learns it
/// ([`crate::workspace::MechanismWorkspace`] for the mechanism).
pub trait WorkspaceModel: Sync {
    /// Every limit at a hexapod pose `[x, y, z, roll, pitch, yaw]` (m, rad), in a fixed order.
    fn limits(&self, pose: &[f64; 6]) -> Vec<NonlinearLimit>;
}

/// How the leg-constrained optimum converged.
#[derive(Debug, Clone, Serialize)]
pub struct LegIterations {
    /// Sequential convex iterations (each a coupled QP of the four channels).
    pub iterations: usize,
    /// Per iteration: ticks with a limit crossed (before that iteration's QP).
    pub ticks_outside: Vec<usize>,
    /// Largest crossing of the final trajectory, in the limit's units (m or rad; 0 when none).
    pub max_overshoot: f64,
    /// Largest difference between a linearised and the exact limit value at the solution
    /// (m or rad): the margin the linearisation needs.
    pub max_linearisation_error: f64,
}

/// The hexapod pose of every tick (states `s_{k+1}`) from the channels' accelerations.
fn poses(problems: &[ChannelProblem], u: &[Vec<Vec<f64>>]) -> Vec<[f64; 6]> {
    let n_ticks = problems.first().map_or(0, |p| p.reference.len());
    let mut out = vec![[0.0; 6]; n_ticks];
    for (p, uc) in problems.iter().zip(u) {
        let (states, _) = p.simulate(uc);
        for (j, d) in p.channel.dofs.iter().enumerate() {
            if let Some(i) = d.hexapod_index() {
                for (k, s) in states.iter().enumerate() {
                    out[k][i] = s[2 * j];
                }
            }
        }
    }
    out
}

/// The optimum inside the machine's real workspace (`--constraints legs`): the workspace's
/// limits are nonlinear in the pose, so sequential convex programming — the four channels
/// solved as one QP whose limit rows are linearised about the previous iterate on every tick
/// where a limit comes within its margin, until no tick crosses a limit (or `max_iter`).
/// Starts from the box-constrained optimum.
pub fn solve_in_workspace(
    problems: &[ChannelProblem],
    workspace: &dyn WorkspaceModel,
    eps: f64,
    max_iter: usize,
) -> Result<(Optimum, LegIterations), CueingError> {
    let n_ticks = problems.first().map_or(0, |p| p.reference.len());
    let mut u: Vec<Vec<Vec<f64>>> = Vec::new();
    let mut reports = Vec::new();
    for p in problems {
        let (uc, r) = solve_channel(p, eps)?;
        u.push(uc);
        reports.push(r);
    }
    // how far the worst limit is past its bound (negative: inside), and the nearest approach
    // relative to margin
    let crossing = |lims: &[NonlinearLimit]| {
        lims.iter()
            .map(|l| (l.lo - l.value).max(l.value - l.hi))
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let near = |lims: &[NonlinearLimit]| {
        lims.iter()
            .any(|l| (l.lo - l.value).max(l.value - l.hi) > -l.margin)
    };
    let mut log = LegIterations {
        iterations: 0,
        ticks_outside: Vec::new(),
        max_overshoot: 0.0,
        max_linearisation_error: 0.0,
    };
    let mut lin_at: Vec<Option<[f64; 6]>> = vec![None; n_ticks];
    loop {
        let pose = poses(problems, &u);
        let lims: Vec<Vec<NonlinearLimit>> = pose.iter().map(|p| workspace.limits(p)).collect();
        let over: Vec<f64> = lims.iter().map(|l| crossing(l)).collect();
        log.ticks_outside
            .push(over.iter().filter(|o| **o > 1e-7).count());
        log.max_overshoot = over.iter().copied().fold(0.0, f64::max);
        log.max_linearisation_error = 0.0;
        for (k, at) in lin_at.iter().enumerate() {
            if let Some(p0) = at {
                for (l0, l1) in workspace.limits(p0).iter().zip(&lims[k]) {
                    let lin = l0.value
                        + (0..6)
                            .map(|c| l0.gradient[c] * (pose[k][c] - p0[c]))
                            .sum::<f64>();
                    log.max_linearisation_error =
                        log.max_linearisation_error.max((lin - l1.value).abs());
                }
            }
        }
        if log.ticks_outside.last() == Some(&0) || log.iterations >= max_iter {
            break;
        }
        log.iterations += 1;
        // a tick once near a limit keeps its rows (re-linearised at the new iterate)
        for k in 0..n_ticks {
            if lin_at[k].is_some() || near(&lims[k]) {
                lin_at[k] = Some(pose[k]);
            }
        }
        let mut asm = Assembly::default();
        let lays: Vec<Layout> = problems.iter().map(|p| asm.add_channel(p)).collect();
        // where each pose coordinate lives: (layout, DOF index in its channel)
        let mut coord: [Option<(Layout, usize)>; 6] = [None; 6];
        for (p, lay) in problems.iter().zip(&lays) {
            for (j, d) in p.channel.dofs.iter().enumerate() {
                if let Some(i) = d.hexapod_index() {
                    coord[i] = Some((*lay, j));
                }
            }
        }
        for (k, at) in lin_at.iter().enumerate() {
            let Some(p0) = *at else { continue };
            for l in workspace.limits(&p0) {
                // lo ≤ v0 + g·(p − p0) ≤ hi  ⇔  lo − v0 + g·p0 ≤ g·p ≤ hi − v0 + g·p0
                let gp0: f64 = (0..6).map(|c| l.gradient[c] * p0[c]).sum();
                let terms: Vec<(usize, f64)> = (0..6)
                    .filter_map(|c| coord[c].map(|(lay, j)| (lay.s(k, 2 * j), l.gradient[c])))
                    .filter(|(_, g)| *g != 0.0)
                    .collect();
                asm.two_sided(&terms, l.lo - l.value + gp0, l.hi - l.value + gp0);
            }
        }
        let solved = asm.solve(eps, "the workspace-constrained optimum")?;
        u.clear();
        reports.clear();
        for (p, lay) in problems.iter().zip(&lays) {
            let (uc, r) = channel_result(p, *lay, &solved);
            u.push(uc);
            reports.push(r);
        }
    }
    let solved = problems
        .iter()
        .cloned()
        .zip(u)
        .zip(reports)
        .map(|((p, u), r)| (p, u, r))
        .collect();
    Ok((assemble(solved, n_ticks), log))
}

/// The optimum of a whole drive: every channel's QP (in parallel on the caller's threads if it
/// wishes), assembled into the 8-DOF acceleration command of every tick.
#[derive(Debug, Clone)]
pub struct Optimum {
    /// Per tick, the 8-DOF acceleration command (m/s², rad/s²).
    pub commands: Vec<[f64; 8]>,
    pub channels: Vec<ChannelSolve>,
}

/// The four channels' problems of a drive.
pub fn problems(
    trace: &VehicleTrace,
    cfg: &CueingConfig,
) -> Result<Vec<ChannelProblem>, CueingError> {
    let perceived = crate::sim::perceive_vehicle(trace, cfg)?;
    ChannelKind::ALL
        .iter()
        .map(|&k| ChannelProblem::build(k, cfg, &perceived, trace.ts_s))
        .collect()
}

/// Joins solved channels into 8-DOF commands.
pub fn assemble(
    solved: Vec<(ChannelProblem, Vec<Vec<f64>>, ChannelSolve)>,
    n_ticks: usize,
) -> Optimum {
    let mut commands = vec![[0.0; 8]; n_ticks];
    let mut channels = Vec::new();
    for (p, u, report) in solved {
        for (k, uk) in u.iter().enumerate() {
            for (d, a) in p.channel.dofs.iter().zip(uk) {
                commands[k][d.index()] = *a;
            }
        }
        channels.push(report);
    }
    Optimum { commands, channels }
}
