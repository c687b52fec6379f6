//! One channel's MPC: non-uniform horizon, move blocking, condensed QP (17), strategies,
//! infeasibility fallback.
//!
//! Model (11): the channel model discretised exactly per horizon segment, augmented with the
//! embedded integrator of the paper's appendix — state `[x_m; u(k−1)]`, input `Δu`. Predicted
//! states over the horizon are affine in the decision vector, `X_i = Φ_i x(k) + Γ_i ΔU` (13);
//! everything that does not depend on `x(k)` or the reference is built once here, so a tick
//! costs two matrix–vector products and one QP solve.

use std::collections::HashMap;
use std::time::Instant;

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use vestibular::{zoh, PerceptionState};

use crate::channel::{Channel, ChannelKind, ChannelModel, CueAxis};
use crate::config::{CueingConfig, Dof, DofLimits, Preview, WarmStart};
use crate::qp::{build_solver, QpProblem, QpSolution, QpSolver, QpStatus};
use crate::riccati::solve_dare;
use crate::CueingError;

/// What the channel applied when its QP gave no usable solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fallback {
    /// The QP was solved; its first move was applied.
    None,
    /// The previous plan, shifted to the current time, still keeps the platform stoppable.
    ShiftedPlan,
    /// Per DOF, the acceleration that stops the DOF soonest within its acceleration limit.
    Braking,
}

impl Fallback {
    pub fn name(self) -> &'static str {
        match self {
            Fallback::None => "none",
            Fallback::ShiftedPlan => "shifted_plan",
            Fallback::Braking => "braking",
        }
    }
}

/// One channel's result for one tick (also what the run records per channel and tick).
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelOutput {
    /// Commanded acceleration per DOF of the channel (m/s² or rad/s²).
    pub accel: Vec<f64>,
    pub status: QpStatus,
    pub fallback: Fallback,
    pub solve_time_s: f64,
    pub iterations: u32,
    /// The solve ended on the working set it was warm-started with.
    pub warm_start_held: bool,
    /// For an infeasible QP: the constraints in the backend's infeasibility certificate, as
    /// `dof.quantity` names (e.g. `rail_x.position`, `pitch.braking`).
    pub conflicts: Vec<String>,
}

/// Names a constraint family of [`constraint_rows`].
fn family_name(dofs: &[Dof], family: usize) -> String {
    if family > usize::MAX / 2 {
        return "slack".into();
    }
    let (j, q) = if family >= 1000 {
        ((family - 1000) / 10, "invariant_chord")
    } else {
        let q = match family % 10 {
            0 => "position",
            1 => "velocity",
            2 => "acceleration",
            3 => "braking",
            4 => "terminal_position",
            5 => "terminal_velocity",
            _ => "invariant_velocity",
        };
        (family / 10, q)
    };
    format!("{}.{q}", dofs.get(j).map_or("?", |d| d.name()))
}

/// One constraint row over predicted states: `lo ≤ Σ coef · x_step[state] ≤ hi`.
#[derive(Debug, Clone)]
struct RowSpec {
    terms: Vec<(usize, usize, f64)>,
    lo: f64,
    hi: f64,
    slack: Option<usize>,
    /// Which constraint this is a step of (same family = same quantity and DOF), and the step:
    /// together they say which row takes its place one tick later.
    family: usize,
    step: usize,
}

/// The exact discrete augmented model of one prediction step.
#[derive(Debug, Clone)]
pub struct StepModel {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub step_s: f64,
}

/// The diagonal weights of cost (14) for one channel, per DOF and cue, in the units the
/// states carry: platform weights divided by the squared limit (position and velocity by
/// Table I, acceleration and moves by the planning limits), cue weights as configured.
#[derive(Debug, Clone, PartialEq)]
pub struct CostWeights {
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub acceleration: Vec<f64>,
    /// On each input increment Δu.
    pub moves: Vec<f64>,
    pub cues: Vec<f64>,
}

impl CostWeights {
    /// `limits`: the planning limits of the channel's DOFs (see [`ChannelMpc::limits`]).
    pub fn of(channel: &Channel, cfg: &CueingConfig, limits: &[DofLimits]) -> Self {
        let w = &cfg.weights;
        let mut cw = CostWeights {
            position: Vec::new(),
            velocity: Vec::new(),
            acceleration: Vec::new(),
            moves: Vec::new(),
            cues: Vec::new(),
        };
        for (&dof, lim) in channel.dofs.iter().zip(limits) {
            let (wp, wv, wm) = if dof.is_rail() {
                (w.rail_position, w.rail_velocity, w.rail_move)
            } else if matches!(dof, Dof::Roll | Dof::Pitch | Dof::Yaw) {
                (w.rotation_angle, w.rotation_rate, w.hexapod_move)
            } else {
                (w.hexapod_position, w.hexapod_velocity, w.hexapod_move)
            };
            let full = cfg.limits.get(dof);
            cw.position.push(wp / (full.position * full.position));
            cw.velocity.push(wv / (full.velocity * full.velocity));
            cw.acceleration
                .push(w.acceleration / (lim.acceleration * lim.acceleration));
            cw.moves.push(wm / (lim.acceleration * lim.acceleration));
        }
        for cue in &channel.cues {
            cw.cues.push(if cue.axis.is_specific_force() {
                w.specific_force
            } else {
                w.angular_rate
            });
        }
        cw
    }
}

/// The limits a channel plans with: Table I, tilt rates under the tilt-rate threshold.
pub fn planning_limits(channel: &Channel, cfg: &CueingConfig) -> Vec<DofLimits> {
    channel
        .dofs
        .iter()
        .map(|&d| {
            let mut l = cfg.limits.get(d);
            l.velocity = cfg.limits.planning_velocity(d, cfg.tilt_rate_limit_radps());
            l
        })
        .collect()
}

/// A channel MPC with its QP built once.
pub struct ChannelMpc {
    pub channel: Channel,
    /// DOF limits the MPC plans with (tilt rates under the tilt threshold).
    pub limits: Vec<DofLimits>,
    nx_m: usize,
    nx: usize,
    nu: usize,
    ny: usize,
    n_du: usize,
    /// Per-step augmented models, steps 0..Np−1.
    pub steps: Vec<StepModel>,
    /// Output matrix of the augmented state.
    pub c: DMatrix<f64>,
    /// Φ_i and Γ_i for i = 0..=Np.
    pub phi: Vec<DMatrix<f64>>,
    pub gamma: Vec<DMatrix<f64>>,
    /// Offsets of the prediction steps' ends from now, s.
    pub step_end_s: Vec<f64>,
    moves: Vec<usize>,
    /// (family, step, side of a soft pair) per QP row.
    row_tags: Vec<(usize, usize, usize)>,
    fx: DMatrix<f64>,
    fr: DMatrix<f64>,
    row_m: DMatrix<f64>,
    row_lo: DVector<f64>,
    row_hi: DVector<f64>,
    pub problem: QpProblem,
    solver: Box<dyn QpSolver>,
    preview: Preview,
    u_prev: Vec<f64>,
    /// The last solved plan: (absolute start time, input) per predicted step.
    plan: Vec<(f64, Vec<f64>)>,
    tick_s: f64,
    // scratch, reused every tick
    x0: DVector<f64>,
    f: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    r: DVector<f64>,
    f_state: DVector<f64>,
    f_ref: DVector<f64>,
    row_shift: DVector<f64>,
    pub last_solution: QpSolution,
}

impl ChannelMpc {
    pub fn new(kind: ChannelKind, cfg: &CueingConfig) -> Result<Self, CueingError> {
        cfg.validate()?;
        let channel = Channel::new(kind, cfg.rails);
        let model = ChannelModel::build(&channel, cfg)?;
        let nd = channel.dofs.len();
        let nx_m = model.n_states();
        let nx = nx_m + nd;
        let nu = nd;
        let ny = channel.cues.len();
        let moves = cfg.moves.clone();
        let n_du = moves.len() * nu;
        let limits = planning_limits(&channel, cfg);

        // Exact discretisation per distinct step length, then the embedded integrator.
        let lengths = cfg.step_lengths_s();
        let np = lengths.len();
        let mut cache: HashMap<u64, StepModel> = HashMap::new();
        let mut steps = Vec::with_capacity(np);
        for &ts in &lengths {
            let key = ts.to_bits();
            if !cache.contains_key(&key) {
                let (ad, bd) = zoh(&model.a, &model.b, ts)?;
                let mut a = DMatrix::zeros(nx, nx);
                a.view_mut((0, 0), (nx_m, nx_m)).copy_from(&ad);
                a.view_mut((0, nx_m), (nx_m, nu)).copy_from(&bd);
                a.view_mut((nx_m, nx_m), (nu, nu)).fill_with_identity();
                let mut b = DMatrix::zeros(nx, nu);
                b.view_mut((0, 0), (nx_m, nu)).copy_from(&bd);
                b.view_mut((nx_m, 0), (nu, nu)).fill_with_identity();
                cache.insert(key, StepModel { a, b, step_s: ts });
            }
            steps.push(cache[&key].clone());
        }
        let mut c = DMatrix::zeros(ny, nx);
        c.view_mut((0, 0), (ny, nx_m)).copy_from(&model.c);

        // Prediction (13) with move blocking: Δu is non-zero only at the move steps.
        let mut phi = vec![DMatrix::identity(nx, nx)];
        let mut gamma = vec![DMatrix::zeros(nx, n_du)];
        for (i, s) in steps.iter().enumerate() {
            let mut g = &s.a * &gamma[i];
            if let Some(j) = moves.iter().position(|&m| m == i) {
                let mut blk = g.view_mut((0, j * nu), (nx, nu));
                blk += &s.b;
            }
            phi.push(&s.a * &phi[i]);
            gamma.push(g);
        }
        let mut step_end_s = Vec::with_capacity(np);
        let mut t = 0.0;
        for &ts in &lengths {
            t += ts;
            step_end_s.push(t);
        }

        // Weights.
        let cw = CostWeights::of(&channel, cfg, &limits);
        let mut qq = DMatrix::zeros(nx, nx);
        let mut ql = DMatrix::zeros(nu, nu);
        for j in 0..nd {
            qq[(2 * j, 2 * j)] = cw.position[j];
            qq[(2 * j + 1, 2 * j + 1)] = cw.velocity[j];
            qq[(nx_m + j, nx_m + j)] = cw.acceleration[j];
            ql[(j, j)] = cw.moves[j];
        }
        let qd = DMatrix::from_diagonal(&DVector::from_vec(cw.cues.clone()));
        let terminal = if cfg.strategy.terminal_weight() {
            let coarse = steps.last().expect("horizon is not empty");
            Some(solve_dare(&coarse.a, &coarse.b, &qq, &ql)?)
        } else {
            None
        };

        // Condensed cost: J = ½ zᵀ H z + fᵀ z with f = fx·x(k) + fr·R.
        // The cue weight of step i is scaled by the preview's confidence in its forecast there
        // (1 on every step but for `manoeuvre:TAU:CONF`, see [`Preview::confidence_at`]).
        let ctqc = c.transpose() * &qd * &c;
        let mut h_u = DMatrix::zeros(n_du, n_du);
        let mut fx_u = DMatrix::zeros(n_du, nx);
        let mut fr_u = DMatrix::zeros(n_du, np * ny);
        let ctqd = c.transpose() * &qd;
        for i in 1..=np {
            let confidence = cfg.preview.confidence_at(step_end_s[i - 1]);
            let stage = &ctqc * confidence + &qq;
            let gt = gamma[i].transpose();
            h_u += &gt * &stage * &gamma[i];
            fx_u += &gt * &stage * &phi[i];
            fr_u.view_mut((0, (i - 1) * ny), (n_du, ny))
                .copy_from(&(-(&gt * &ctqd) * confidence));
        }
        if let Some(p) = &terminal {
            let gt = gamma[np].transpose();
            h_u += &gt * p * &gamma[np];
            fx_u += &gt * p * &phi[np];
        }
        for j in 0..moves.len() {
            let mut blk = h_u.view_mut((j * nu, j * nu), (nu, nu));
            blk += &ql;
        }
        h_u *= 2.0;
        fx_u *= 2.0;
        fr_u *= 2.0;
        if cfg.preview.weight_at(0.0).is_some() {
            // R_s = w(t_s)·r(k) on every step (16; w = 1 constant, e^(−t/τ) decay): fold the
            // per-step columns together with their weights
            let mut folded = DMatrix::zeros(n_du, ny);
            for (i, &t) in step_end_s.iter().enumerate() {
                let w = cfg.preview.weight_at(t).unwrap_or(1.0);
                folded += fr_u.view((0, i * ny), (n_du, ny)) * w;
            }
            fr_u = folded;
        }
        let preview = cfg.preview;

        // Constraint rows.
        let rows = constraint_rows(cfg, &channel, &limits, nx_m, np);
        let n_slack = if cfg.soft.enabled { 2 * nd } else { 0 };
        let nz = n_du + n_slack;
        let n_rows: usize = rows
            .iter()
            .map(|r| if r.slack.is_some() { 2 } else { 1 })
            .sum::<usize>()
            + n_slack;
        let mut a = DMatrix::zeros(n_rows, nz);
        let mut row_m = DMatrix::zeros(n_rows, nx);
        let mut row_lo = DVector::zeros(n_rows);
        let mut row_hi = DVector::zeros(n_rows);
        let mut r_i = 0;
        // (family, step, side of a soft pair) per QP row, for the warm-start shift
        let mut tags: Vec<(usize, usize, usize)> = Vec::with_capacity(n_rows);
        for spec in &rows {
            let mut ar = DVector::zeros(n_du);
            let mut mr = DVector::zeros(nx);
            for &(step, state, coef) in &spec.terms {
                ar += gamma[step].row(state).transpose() * coef;
                mr += phi[step].row(state).transpose() * coef;
            }
            let sides: &[(f64, f64, f64)] = match spec.slack {
                None => &[(spec.lo, spec.hi, 0.0)],
                // soft row: a·z + s ≥ lo and a·z − s ≤ hi
                Some(_) => &[
                    (spec.lo, f64::INFINITY, 1.0),
                    (f64::NEG_INFINITY, spec.hi, -1.0),
                ],
            };
            for (sub, &(lo, hi, s_coef)) in sides.iter().enumerate() {
                tags.push((spec.family, spec.step, sub));
                a.view_mut((r_i, 0), (1, n_du)).copy_from(&ar.transpose());
                if let Some(s) = spec.slack {
                    a[(r_i, n_du + s)] = s_coef;
                }
                row_m.row_mut(r_i).copy_from(&mr.transpose());
                row_lo[r_i] = lo;
                row_hi[r_i] = hi;
                r_i += 1;
            }
        }
        for s in 0..n_slack {
            tags.push((usize::MAX - s, 0, 0));
            a[(r_i, n_du + s)] = 1.0;
            row_lo[r_i] = 0.0;
            row_hi[r_i] = f64::INFINITY;
            r_i += 1;
        }
        // One tick later, the row of step i is the row of the step nearest to t_i − ts.
        let start_s: Vec<f64> = std::iter::once(0.0)
            .chain(step_end_s.iter().copied())
            .collect();
        let shifted_step = |i: usize| -> usize {
            let t = start_s[i] - lengths[0];
            (0..start_s.len())
                .min_by(|&a, &b| (start_s[a] - t).abs().total_cmp(&(start_s[b] - t).abs()))
                .unwrap_or(0)
        };
        let index: HashMap<(usize, usize, usize), usize> =
            tags.iter().enumerate().map(|(r, t)| (*t, r)).collect();
        let row_shift: Vec<Option<usize>> = tags
            .iter()
            .map(|&(fam, step, sub)| {
                if fam > usize::MAX / 2 {
                    index.get(&(fam, step, sub)).copied()
                } else {
                    index.get(&(fam, shifted_step(step), sub)).copied()
                }
            })
            .collect();
        let mut h = DMatrix::zeros(nz, nz);
        h.view_mut((0, 0), (n_du, n_du)).copy_from(&h_u);
        let mut fx = DMatrix::zeros(nz, nx);
        fx.view_mut((0, 0), (n_du, nx)).copy_from(&fx_u);
        let mut fr = DMatrix::zeros(nz, fr_u.ncols());
        fr.view_mut((0, 0), (n_du, fr_u.ncols())).copy_from(&fr_u);
        for s in 0..n_slack {
            h[(n_du + s, n_du + s)] = 2.0 * cfg.soft.l2;
        }
        let h = (&h + h.transpose()) * 0.5;
        let problem = QpProblem {
            h,
            a,
            lower: row_lo.clone(),
            upper: row_hi.clone(),
        };
        let mut solver = build_solver(cfg.qp, &problem).map_err(|e| CueingError::Config {
            field: "weights".into(),
            problem: format!(
                "the {} channel's QP cannot be built: {e}",
                channel.kind.name()
            ),
            fix: "make weights.acceleration, weights.hexapod_move and weights.rail_move > 0 \
                  (they make the cost strictly convex) and the other weights ≥ 0"
                .into(),
        })?;
        if cfg.warm_start == WarmStart::TimeShifted {
            solver.set_row_shift(row_shift);
        }
        let soft_l1 = cfg.soft.l1;
        let mut f = vec![0.0; nz];
        for s in 0..n_slack {
            f[n_du + s] = soft_l1;
        }
        let n_ref = fr.ncols();
        Ok(Self {
            limits,
            nx_m,
            nx,
            nu,
            ny,
            n_du,
            c,
            phi,
            gamma,
            step_end_s,
            moves,
            row_tags: tags,
            fx,
            fr,
            row_m,
            row_lo,
            row_hi,
            solver,
            preview,
            u_prev: vec![0.0; nu],
            plan: Vec::new(),
            tick_s: lengths[0],
            x0: DVector::zeros(nx),
            lo: vec![0.0; n_rows],
            hi: vec![0.0; n_rows],
            r: DVector::zeros(n_ref),
            f_state: DVector::zeros(nz),
            f_ref: DVector::zeros(nz),
            row_shift: DVector::zeros(n_rows),
            f,
            last_solution: QpSolution::default(),
            problem,
            steps,
            channel,
        })
    }

    pub fn n_vars(&self) -> usize {
        self.problem.n_vars()
    }

    pub fn n_inputs(&self) -> usize {
        self.nu
    }

    pub fn n_rows(&self) -> usize {
        self.problem.n_rows()
    }

    pub fn n_states(&self) -> usize {
        self.nx
    }

    pub fn n_moves(&self) -> usize {
        self.moves.len()
    }

    /// Whether the last solve ended on the working set it was warm-started with.
    pub fn warm_start_held(&self) -> bool {
        self.solver.warm_start_held()
    }

    /// The last applied input (the u(k−1) part of the state).
    pub fn u_prev(&self) -> &[f64] {
        &self.u_prev
    }

    /// Assembles x(k) = [p, v per DOF; organ states; u(k−1)] from measurements.
    pub fn assemble_state(&mut self, pos: &[f64], vel: &[f64], perception: &PerceptionState) {
        let nd = self.nu;
        for j in 0..nd {
            self.x0[2 * j] = pos[j];
            self.x0[2 * j + 1] = vel[j];
        }
        let mut off = 2 * nd;
        for cue in &self.channel.cues {
            let s = match cue.axis {
                CueAxis::Fx => &perception.otolith[0],
                CueAxis::Fy => &perception.otolith[1],
                CueAxis::Fz => &perception.otolith[2],
                CueAxis::Wx => &perception.canals[0],
                CueAxis::Wy => &perception.canals[1],
                CueAxis::Wz => &perception.canals[2],
            };
            self.x0.rows_mut(off, s.len()).copy_from(s);
            off += s.len();
        }
        debug_assert_eq!(off, self.nx_m);
        for j in 0..nd {
            self.x0[self.nx_m + j] = self.u_prev[j];
        }
    }

    /// The `f`, `l`, `u` of the last solved QP.
    pub fn last_qp_vectors(&self) -> (&[f64], &[f64], &[f64]) {
        (&self.f, &self.lo, &self.hi)
    }

    pub fn state(&self) -> &DVector<f64> {
        &self.x0
    }

    /// The last solve's predicted position of every DOF of the channel at the end of every
    /// prediction step (`step_end_s` from now): `[step][dof]`, from `X_i = Φ_i x + Γ_i ΔU`.
    pub fn predicted_positions(&self) -> Vec<Vec<f64>> {
        let n_du = self.n_du;
        if self.last_solution.z.len() < n_du {
            return Vec::new();
        }
        let du = DVector::from_column_slice(&self.last_solution.z[..n_du]);
        (1..self.phi.len())
            .map(|i| {
                let x = &self.phi[i] * &self.x0 + &self.gamma[i] * &du;
                (0..self.nu).map(|j| x[2 * j]).collect()
            })
            .collect()
    }

    /// Solves this tick's QP from the assembled state.
    ///
    /// `reference(t)` gives the perceived reference of this channel's cues `t` seconds from now
    /// (only `t = 0` is asked for with the constant preview).
    pub fn solve(&mut self, now_s: f64, reference: &dyn Fn(f64, &mut [f64])) -> ChannelOutput {
        self.prepare(reference);
        let start = Instant::now();
        let status = self
            .solver
            .solve(&self.f, &self.lo, &self.hi, &mut self.last_solution);
        let solve_time_s = start.elapsed().as_secs_f64();
        let iterations = self.last_solution.iterations;
        let held = self.solver.warm_start_held();
        self.finish(now_s, status, solve_time_s, iterations, held)
    }

    /// This tick's QP vectors from the assembled state and the reference: `f`, and the row
    /// bounds shifted by the state (see [`ChannelMpc::last_qp_vectors`]).
    pub(crate) fn prepare(&mut self, reference: &dyn Fn(f64, &mut [f64])) {
        let ny = self.ny;
        // a channel tracks at most two cues
        let mut cue_buf = [0.0; 6];
        let buf = &mut cue_buf[..ny];
        match self.preview {
            Preview::Constant | Preview::Decay { .. } => {
                reference(0.0, buf);
                for c in 0..ny {
                    self.r[c] = buf[c];
                }
            }
            Preview::Stop { .. }
            | Preview::Oracle
            | Preview::Route { .. }
            | Preview::Manoeuvre { .. } => {
                for (i, &t) in self.step_end_s.iter().enumerate() {
                    reference(t, buf);
                    for c in 0..ny {
                        self.r[i * ny + c] = buf[c];
                    }
                }
            }
        }
        // f = fx·x(k) + fr·R and the bound shift M·x(k), into buffers sized at build time;
        // slack entries of f keep their constant L1 weights
        self.fx.mul_to(&self.x0, &mut self.f_state);
        self.fr.mul_to(&self.r, &mut self.f_ref);
        for i in 0..self.n_du {
            self.f[i] = self.f_state[i] + self.f_ref[i];
        }
        self.row_m.mul_to(&self.x0, &mut self.row_shift);
        for i in 0..self.lo.len() {
            self.lo[i] = self.row_lo[i] - self.row_shift[i];
            self.hi[i] = self.row_hi[i] - self.row_shift[i];
        }
    }

    /// Applies the outcome of this tick's solve, whose solution is in `last_solution`: the
    /// first move and the stored plan when solved, else the fallback.
    pub(crate) fn finish(
        &mut self,
        now_s: f64,
        status: QpStatus,
        solve_time_s: f64,
        iterations: u32,
        warm_start_held: bool,
    ) -> ChannelOutput {
        // a solver that reports success with a non-finite move is not trusted with the platform
        let status = if status == QpStatus::Solved
            && !self.last_solution.z[..self.n_du]
                .iter()
                .all(|z| z.is_finite())
        {
            QpStatus::NumericalError
        } else {
            status
        };
        let (accel, fallback) = if status == QpStatus::Solved {
            let du = &self.last_solution.z[..self.nu];
            let u: Vec<f64> = self.u_prev.iter().zip(du).map(|(a, b)| a + b).collect();
            self.store_plan(now_s);
            (u, Fallback::None)
        } else {
            self.fallback(now_s)
        };
        self.u_prev.copy_from_slice(&accel);
        ChannelOutput {
            accel,
            status,
            fallback,
            solve_time_s,
            iterations,
            warm_start_held,
            conflicts: if status == QpStatus::Infeasible {
                self.conflicts()
            } else {
                Vec::new()
            },
        }
    }

    /// Offset of the held input u(k−1) in the augmented state (after platform and organs).
    pub(crate) fn input_offset(&self) -> usize {
        self.nx_m
    }

    /// Number of input-increment variables ΔU (the QP's variables before any slack).
    pub(crate) fn n_moves_vars(&self) -> usize {
        self.n_du
    }

    /// The constraint families with weight in the last infeasibility certificate.
    fn conflicts(&self) -> Vec<String> {
        let y = &self.last_solution.dual;
        let big = y.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let mut names: Vec<String> = y
            .iter()
            .enumerate()
            .filter(|(_, v)| big > 0.0 && v.abs() > 1e-9 * big)
            .map(|(i, _)| family_name(&self.channel.dofs, self.row_tags[i].0))
            .collect();
        names.sort();
        names.dedup();
        names
    }

    fn store_plan(&mut self, now_s: f64) {
        let nu = self.nu;
        let z = &self.last_solution.z;
        let mut u = self.u_prev.clone();
        self.plan.clear();
        let mut t = now_s;
        for (i, s) in self.steps.iter().enumerate() {
            if let Some(j) = self.moves.iter().position(|&m| m == i) {
                for d in 0..nu {
                    u[d] += z[j * nu + d];
                }
            }
            self.plan.push((t, u.clone()));
            t += s.step_s;
        }
    }

    /// The shifted previous plan when, simulated from the measured state over what is left of
    /// it (10 ms sampling, so between-sample excursions count), it keeps every DOF inside its
    /// limits and ends stoppable; else per-DOF braking with recovery.
    fn fallback(&mut self, now_s: f64) -> (Vec<f64>, Fallback) {
        let ts = self.tick_s;
        let nd = self.nu;
        let pos: Vec<f64> = (0..nd).map(|j| self.x0[2 * j]).collect();
        let vel: Vec<f64> = (0..nd).map(|j| self.x0[2 * j + 1]).collect();
        let current = self.plan.iter().rposition(|(t0, _)| *t0 <= now_s + 1e-9);
        if let Some(i0) = current {
            let tol = 1.0 + 1e-6;
            let end_s = self.plan.last().map_or(now_s, |(t, _)| {
                t + self.steps.last().map_or(0.0, |s| s.step_s)
            });
            let safe = (0..nd).all(|j| {
                let l = self.limits[j];
                let (mut p, mut v) = (pos[j], vel[j]);
                let mut t = now_s;
                let mut i = i0;
                while t < end_s - 1e-9 {
                    while i + 1 < self.plan.len() && self.plan[i + 1].0 <= t + 1e-9 {
                        i += 1;
                    }
                    let u = self.plan[i].1[j];
                    if u.abs() > l.acceleration * tol {
                        return false;
                    }
                    // the turning point inside the step, if any, is the extreme position
                    if u != 0.0 && v * (v + u * ts) < 0.0 {
                        let tp = -v / u;
                        if (p + v * tp + 0.5 * u * tp * tp).abs() > l.position * tol {
                            return false;
                        }
                    }
                    p += v * ts + 0.5 * u * ts * ts;
                    v += u * ts;
                    if p.abs() > l.position * tol || v.abs() > l.velocity * tol {
                        return false;
                    }
                    t += ts;
                }
                (p + v * v.abs() / (2.0 * l.acceleration)).abs() <= l.position * tol
            });
            if safe {
                return (self.plan[i0].1.clone(), Fallback::ShiftedPlan);
            }
        }
        let u = (0..nd)
            .map(|j| {
                let l = self.limits[j];
                // stop, then creep back to 98 % of the stroke at 0.5 1/s of the excess, so a
                // DOF that ended outside its box comes back in and the QP is feasible again
                let inner = 0.98 * l.position;
                let excess = pos[j] - pos[j].clamp(-inner, inner);
                let v_wanted = -0.5 * excess;
                ((v_wanted - vel[j]) / ts).clamp(-l.acceleration, l.acceleration)
            })
            .collect();
        (u, Fallback::Braking)
    }
}

/// The constraint rows of a strategy, over predicted steps 0..=Np.
fn constraint_rows(
    cfg: &CueingConfig,
    channel: &Channel,
    limits: &[DofLimits],
    nx_m: usize,
    np: usize,
) -> Vec<RowSpec> {
    let nd = channel.dofs.len();
    let pos = |j: usize| 2 * j;
    let vel = |j: usize| 2 * j + 1;
    let acc = |j: usize| nx_m + j;
    let soft = cfg.soft.enabled;
    let mut rows = Vec::new();
    let row =
        |family: usize, terms: Vec<(usize, usize, f64)>, lo: f64, hi: f64, slack: Option<usize>| {
            RowSpec {
                step: terms.iter().map(|t| t.0).max().unwrap_or(0),
                terms,
                lo,
                hi,
                slack,
                family,
            }
        };
    // Table I boxes on every predicted step; the state at step i carries u(k+i−1).
    for i in 1..=np {
        for (j, l) in limits.iter().enumerate() {
            rows.push(row(
                10 * j,
                vec![(i, pos(j), 1.0)],
                -l.position,
                l.position,
                soft.then_some(2 * j),
            ));
            rows.push(row(
                10 * j + 1,
                vec![(i, vel(j), 1.0)],
                -l.velocity,
                l.velocity,
                soft.then_some(2 * j + 1),
            ));
            rows.push(row(
                10 * j + 2,
                vec![(i, acc(j), 1.0)],
                -l.acceleration,
                l.acceleration,
                None,
            ));
        }
    }
    match cfg.strategy {
        crate::Strategy::Braking => {
            let b = cfg.braking;
            for i in 0..np {
                for (j, l) in limits.iter().enumerate() {
                    rows.push(row(
                        10 * j + 3,
                        vec![
                            (i, pos(j), 1.0),
                            (i, vel(j), b.c_v * b.t_s),
                            (i + 1, acc(j), b.c_a * b.t_s * b.t_s / 2.0),
                        ],
                        -l.position,
                        l.position,
                        None,
                    ));
                }
            }
        }
        crate::Strategy::ZeroTerminal => {
            for j in 0..nd {
                rows.push(row(10 * j + 4, vec![(np, pos(j), 1.0)], 0.0, 0.0, None));
                rows.push(row(10 * j + 5, vec![(np, vel(j), 1.0)], 0.0, 0.0, None));
            }
        }
        s if s.invariant_set() => {
            for (j, (&dof, l)) in channel.dofs.iter().zip(limits).enumerate() {
                let a_s = if matches!(dof, Dof::Roll | Dof::Pitch | Dof::Yaw) {
                    cfg.invariant.alpha_s_radps2
                } else {
                    cfg.invariant.a_s_mps2
                };
                // chords of p = p_max − v²/(2 a_s) on [0, v_end]: an inner polyhedral set
                let v_end = l.velocity.min((4.0 * a_s * l.position).sqrt());
                let n = cfg.invariant.chords.max(1);
                rows.push(row(
                    10 * j + 6,
                    vec![(np, vel(j), 1.0)],
                    -v_end,
                    v_end,
                    None,
                ));
                for c in 0..n {
                    let va = v_end * c as f64 / n as f64;
                    let vb = v_end * (c + 1) as f64 / n as f64;
                    let slope = (va + vb) / (2.0 * a_s);
                    let offset = va * vb / (2.0 * a_s);
                    rows.push(row(
                        1000 + 10 * j + c,
                        vec![(np, pos(j), 1.0), (np, vel(j), slope)],
                        -l.position - offset,
                        l.position + offset,
                        None,
                    ));
                }
            }
        }
        _ => {}
    }
    rows
}
