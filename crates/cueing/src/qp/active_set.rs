//! A warm-started dual active-set QP solver (the Goldfarb–Idnani / DAQP family).
//!
//! # Method
//!
//! With the upper Cholesky factor `H = RᵀR` (computed once, by nalgebra's Cholesky, after
//! checking H is symmetric; it fails loudly if H is not positive definite) and
//! `u = R z + R⁻ᵀ f`, the QP becomes the least-distance problem
//! `min ½‖u‖²  s.t.  l ≤ M u − A H⁻¹ f ≤ u`, `M = A R⁻¹`. Each two-sided row is two half-spaces
//! of which at most one is active. The dual iterate λ ≥ 0 lives on a working set W whose rows of
//! M are linearly independent; `K = M_W M_Wᵀ = L D Lᵀ` is kept up to date by appending a row and
//! column when a constraint enters and by a rank-one update of the trailing block when one
//! leaves, so an iteration costs O(|W|·n + |W|²) plus one pass over A to find the most violated
//! row. The rows of M are scaled to unit norm at build time, so all tolerances below are absolute
//! in the u-space (whose squared norm is twice the objective).
//!
//! Each iteration either (a) finds the dual minimiser λ* on W dual-feasible, then adds the most
//! violated half-space (or stops: optimal), or (b) steps from λ towards λ* until a multiplier
//! reaches zero and drops it. A violated half-space that depends linearly on W moves λ along the
//! null-space direction; if nothing in W can block that move the dual is unbounded and the
//! problem is infeasible — the direction is a Farkas certificate `y ≥ 0, Aᵀy = 0, bᵀy < 0`,
//! returned in [`QpSolution::dual`] (rows that conflict are its non-zeros).
//!
//! # Tolerance policy
//!
//! * primal: a half-space is violated when its scaled slack is below `−primal_tol` (1e-9);
//! * dual: λ*ᵢ < `−dual_tol` (1e-12) counts as negative;
//! * dependence: a row enters as dependent when its pivot `dₖ < dependence_tol · ‖M_j‖²`
//!   (1e-10, with unit rows), and always once W already holds n rows;
//! * at the optimum, two steps of iterative refinement recompute λ's residual from the rows
//!   themselves (the normal equations square the conditioning of nearly parallel rows);
//! * ties between equally violated rows go to the lowest index (Bland's rule);
//! * anti-cycling on dependent rows: a violated row that depends on W drops blockers along the
//!   dual ray one after another until it is independent of what remains or nothing blocks
//!   (infeasible), never stopping half-way (see `drop_until_independent`: stopping after one
//!   drop let a numerically spurious blocker and the row swap places forever — 4 of 10⁶
//!   random infeasible QPs hit the iteration limit that way); `max_iter` (1000) caps the rest
//!   with its own status;
//! * anti-cycling on degenerate swaps: a row that such a swap drops does not re-enter in the
//!   same solve on a violation below `degenerate_tol` (1e-7). Two rows that are the same
//!   constraint on W's span (dependent both ways) can each look violated by rounding once the
//!   other binds: z comes from u through R⁻¹ and the slacks are taken on A z, so they disagree
//!   with u-space by ~1e-9 when ‖u‖ is large. On the twin's slalom with the `manoeuvre`
//!   preview two braking rows swapped places 1 000 times that way (1.4e-9 each), where a cold
//!   start solved in 15 iterations.
//!
//! # Warm start
//!
//! The working set of the previous solve, mapped through a caller-given row shift (the receding
//! horizon moves every predicted step one tick closer), seeds the next solve. Rows that became
//! dependent are skipped and multipliers that came out negative are dropped by (b), so any seed
//! is safe. No heap allocation happens in `solve`: every buffer is sized at build time.

use nalgebra::DMatrix;

use super::{QpError, QpProblem, QpSolution, QpSolver, QpStatus};
use crate::config::QpBackend;

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActiveSetSettings {
    pub primal_tol: f64,
    pub dual_tol: f64,
    pub dependence_tol: f64,
    pub degenerate_tol: f64,
    pub max_iter: u32,
}

impl Default for ActiveSetSettings {
    fn default() -> Self {
        Self {
            primal_tol: 1e-9,
            dual_tol: 1e-12,
            dependence_tol: 1e-10,
            degenerate_tol: 1e-7,
            max_iter: 1000,
        }
    }
}

/// A half-space: row index and side (+1 upper bound, −1 lower bound). Whether the row is an
/// equality (multiplier of free sign, never dropped) is a property of the row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Half {
    row: usize,
    side: i8,
}

pub struct ActiveSetQp {
    settings: ActiveSetSettings,
    n: usize,
    m: usize,
    /// R (upper Cholesky factor of H), for z = R⁻¹(u − R⁻ᵀ f).
    r: DMatrix<f64>,
    /// R⁻¹ row-major, kept for rows replaced between solves (a linearisation that moves every
    /// tick), and one past the last non-zero of each of its rows (R⁻¹ is block diagonal when H
    /// is, as for coupled channels).
    r_inv_rows: Vec<f64>,
    r_inv_end: Vec<usize>,
    /// M = A R⁻¹ with unit rows, row-major.
    mrows: Vec<f64>,
    /// A with rows scaled like M, row-major: the slack pass works on z.
    arows: Vec<f64>,
    /// Per row of A, the columns from its first to one past its last non-zero: the slack pass
    /// skips the rest (a coupled QP's channel rows touch only their channel's variables).
    a_span: Vec<(usize, usize)>,
    /// 1/‖A_i R⁻¹‖ per row; 0 for a zero row.
    scale: Vec<f64>,
    equality: Vec<bool>,
    // working set and LDLᵀ of K = M_W M_Wᵀ (dense, capacity n)
    w: Vec<Half>,
    l: Vec<f64>,
    d: Vec<f64>,
    lambda: Vec<f64>,
    lambda_star: Vec<f64>,
    // scratch
    bw: Vec<f64>,
    tmp: Vec<f64>,
    tmp2: Vec<f64>,
    u: Vec<f64>,
    v0: Vec<f64>,
    z: Vec<f64>,
    az: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    warm: Vec<Half>,
    warm_next: Vec<Half>,
    in_w: Vec<i8>,
    /// Rows a dependent swap dropped in this solve (see the degenerate-swap rule), as flags
    /// and as a list to clear them by.
    swapped_out: Vec<bool>,
    swapped: Vec<usize>,
    shift: Vec<Option<usize>>,
    /// Whether the last solve ended on the working set it was seeded with.
    pub warm_start_held: bool,
}

impl ActiveSetQp {
    pub fn new(p: &QpProblem, settings: ActiveSetSettings) -> Result<Self, QpError> {
        let n = p.n_vars();
        let m = p.n_rows();
        let asym = (&p.h - p.h.transpose()).amax();
        if asym > 1e-9 * p.h.amax().max(1.0) {
            return Err(QpError::Setup {
                backend: "active-set",
                message: format!("H is not symmetric (max |H − Hᵀ| = {asym:e})"),
            });
        }
        let chol = p.h.clone().cholesky().ok_or_else(|| QpError::Setup {
            backend: "active-set",
            message: "H is not positive definite".into(),
        })?;
        // H = L Lᵀ, so R = Lᵀ.
        let r = chol.l().transpose();
        let r_inv = r.clone().try_inverse().ok_or_else(|| QpError::Setup {
            backend: "active-set",
            message: "Cholesky factor is singular".into(),
        })?;
        let mfull = &p.a * &r_inv;
        let mut mrows = vec![0.0; m * n];
        let mut arows = vec![0.0; m * n];
        let mut scale = vec![0.0; m];
        for i in 0..m {
            let norm = mfull.row(i).norm();
            let s = if norm > 1e-14 { 1.0 / norm } else { 0.0 };
            scale[i] = s;
            for j in 0..n {
                mrows[i * n + j] = mfull[(i, j)] * s;
                arows[i * n + j] = p.a[(i, j)] * s;
            }
        }
        let equality = (0..m).map(|i| p.lower[i] == p.upper[i]).collect();
        let a_span = if n == 0 {
            vec![(0, 0); m]
        } else {
            arows.chunks_exact(n).map(nonzero_span).collect()
        };
        Ok(Self {
            settings,
            n,
            m,
            r,
            r_inv_end: (0..n)
                .map(|k| {
                    (0..n)
                        .rev()
                        .find(|&j| r_inv[(k, j)] != 0.0)
                        .map_or(k, |j| j + 1)
                })
                .collect(),
            r_inv_rows: (0..n * n).map(|i| r_inv[(i / n, i % n)]).collect(),
            mrows,
            arows,
            a_span,
            scale,
            equality,
            w: Vec::with_capacity(n + 1),
            l: vec![0.0; (n + 1) * (n + 1)],
            d: vec![0.0; n + 1],
            lambda: vec![0.0; n + 1],
            lambda_star: vec![0.0; n + 1],
            bw: vec![0.0; n + 1],
            tmp: vec![0.0; n + 1],
            tmp2: vec![0.0; n + 1],
            u: vec![0.0; n],
            v0: vec![0.0; n],
            z: vec![0.0; n],
            az: vec![0.0; m],
            lo: vec![0.0; m],
            hi: vec![0.0; m],
            warm: Vec::with_capacity(n + 1),
            warm_next: Vec::with_capacity(n + 1),
            in_w: vec![0; m],
            swapped_out: vec![false; m],
            swapped: Vec::with_capacity(m),
            shift: Vec::new(),
            warm_start_held: false,
        })
    }

    /// Sets row `i` of A (and of M = A R⁻¹, scaled to a unit row) from `a_row`.
    fn set_row(&mut self, i: usize, a_row: &[f64]) {
        let n = self.n;
        let m_row = &mut self.mrows[i * n..(i + 1) * n];
        m_row.iter_mut().for_each(|x| *x = 0.0);
        // A_i R⁻¹ = Σ_k a_k (row k of R⁻¹), upper triangular: columns k..end_k
        for (k, &a) in a_row.iter().enumerate() {
            if a != 0.0 {
                let r = &self.r_inv_rows[k * n..(k + 1) * n];
                for j in k..self.r_inv_end[k] {
                    m_row[j] += a * r[j];
                }
            }
        }
        let norm = m_row.iter().map(|x| x * x).sum::<f64>().sqrt();
        let s = if norm > 1e-14 { 1.0 / norm } else { 0.0 };
        m_row.iter_mut().for_each(|x| *x *= s);
        self.scale[i] = s;
        for (out, a) in self.arows[i * n..(i + 1) * n].iter_mut().zip(a_row) {
            *out = a * s;
        }
        self.a_span[i] = nonzero_span(&self.arows[i * n..(i + 1) * n]);
    }

    fn mrow(&self, i: usize) -> &[f64] {
        &self.mrows[i * self.n..(i + 1) * self.n]
    }

    /// Scaled bound of a half-space in u-space: side·M_i u ≤ bound.
    fn bound(&self, h: Half) -> f64 {
        let s = self.scale[h.row];
        let mv0: f64 = dot(self.mrow(h.row), &self.v0);
        if h.side < 0 {
            -(self.lo[h.row] * s + mv0)
        } else {
            self.hi[h.row] * s + mv0
        }
    }

    fn sign(h: Half) -> f64 {
        if h.side < 0 {
            -1.0
        } else {
            1.0
        }
    }

    /// Tries to append half-space `h` to W. Returns false if it depends linearly on W; then
    /// `tmp[..k]` holds c with M_h = Σ c_i M_{W_i} (in signed rows).
    fn append(&mut self, h: Half) -> bool {
        let k = self.w.len();
        let n = self.n;
        let sh = Self::sign(h);
        // b_i = (σ_i M_{W_i}) · (σ_h M_h)
        for (i, wi) in self.w.iter().enumerate() {
            self.bw[i] = Self::sign(*wi)
                * sh
                * dot(
                    &self.mrows[wi.row * n..(wi.row + 1) * n],
                    &self.mrows[h.row * n..(h.row + 1) * n],
                );
        }
        // y = L⁻¹ b (unit lower triangular), row k of L = D⁻¹ y
        let cap = n + 1;
        for i in 0..k {
            let mut s = self.bw[i];
            for j in 0..i {
                s -= self.l[i * cap + j] * self.tmp[j];
            }
            self.tmp[i] = s;
        }
        let mut dk = 1.0; // unit rows: ‖M_h‖² = 1
        for i in 0..k {
            dk -= self.tmp[i] * self.tmp[i] / self.d[i];
        }
        // n independent rows already span u-space: a further row is dependent whatever its pivot
        if dk < self.settings.dependence_tol || k >= n {
            // c = L⁻ᵀ D⁻¹ y
            for i in 0..k {
                self.tmp[i] /= self.d[i];
            }
            for i in (0..k).rev() {
                let mut s = self.tmp[i];
                for j in i + 1..k {
                    s -= self.l[j * cap + i] * self.tmp[j];
                }
                self.tmp[i] = s;
            }
            return false;
        }
        for i in 0..k {
            self.l[k * cap + i] = self.tmp[i] / self.d[i];
        }
        self.l[k * cap + k] = 1.0;
        self.d[k] = dk;
        self.w.push(h);
        self.lambda[k] = 0.0;
        self.in_w[h.row] = h.side;
        true
    }

    /// Removes W[r] and restores L D Lᵀ of the remaining rows by a rank-one update.
    fn remove(&mut self, r: usize) {
        let k = self.w.len();
        let cap = self.n + 1;
        let removed = self.w.remove(r);
        self.in_w[removed.row] = 0;
        // w = column r below the diagonal, α = d_r: trailing block gets + α w wᵀ
        let mut alpha = self.d[r];
        for i in r + 1..k {
            self.tmp2[i] = self.l[i * cap + r];
        }
        for i in r..k - 1 {
            self.lambda[i] = self.lambda[i + 1];
        }
        // shift rows/cols > r up-left by one
        for i in r + 1..k {
            for j in 0..r {
                self.l[(i - 1) * cap + j] = self.l[i * cap + j];
            }
            for j in r + 1..i {
                self.l[(i - 1) * cap + (j - 1)] = self.l[i * cap + j];
            }
            self.l[(i - 1) * cap + (i - 1)] = 1.0;
            self.d[i - 1] = self.d[i];
            self.tmp2[i - 1] = self.tmp2[i];
        }
        // rank-one update of the trailing block (Gill, Golub, Murray & Saunders, method C1)
        for j in r..k - 1 {
            let p = self.tmp2[j];
            let dn = self.d[j] + alpha * p * p;
            let beta = p * alpha / dn;
            alpha *= self.d[j] / dn;
            self.d[j] = dn;
            for i in j + 1..k - 1 {
                self.tmp2[i] -= p * self.l[i * cap + j];
                self.l[i * cap + j] += beta * self.tmp2[i];
            }
        }
    }

    /// λ* = −K⁻¹ b_W.
    fn solve_lambda_star(&mut self) {
        let k = self.w.len();
        let cap = self.n + 1;
        for i in 0..k {
            self.bw[i] = -self.bound(self.w[i]);
        }
        for i in 0..k {
            let mut s = self.bw[i];
            for j in 0..i {
                s -= self.l[i * cap + j] * self.lambda_star[j];
            }
            self.lambda_star[i] = s;
        }
        for i in 0..k {
            self.lambda_star[i] /= self.d[i];
        }
        for i in (0..k).rev() {
            let mut s = self.lambda_star[i];
            for j in i + 1..k {
                s -= self.l[j * cap + i] * self.lambda_star[j];
            }
            self.lambda_star[i] = s;
        }
    }

    /// x ← K⁻¹ x through the factors, for the first k entries.
    fn ldl_solve(&self, x: &mut [f64]) {
        let k = self.w.len();
        let cap = self.n + 1;
        for i in 0..k {
            for j in 0..i {
                x[i] -= self.l[i * cap + j] * x[j];
            }
        }
        for i in 0..k {
            x[i] /= self.d[i];
        }
        for i in (0..k).rev() {
            for j in i + 1..k {
                x[i] -= self.l[j * cap + i] * x[j];
            }
        }
    }

    /// Iterative refinement of λ on the final working set: the residual of K λ = −b_W with K
    /// recomputed from the rows, not from its factors. The normal equations square the rows'
    /// conditioning; on nearly dependent working sets this recovers the lost digits.
    fn refine_lambda(&mut self) {
        let k = self.w.len();
        let n = self.n;
        let mut r = std::mem::take(&mut self.tmp2);
        for _ in 0..2 {
            for i in 0..k {
                let wi = self.w[i];
                let mut k_lambda = 0.0;
                for j in 0..k {
                    let wj = self.w[j];
                    let kij = Self::sign(wi)
                        * Self::sign(wj)
                        * dot(
                            &self.mrows[wi.row * n..(wi.row + 1) * n],
                            &self.mrows[wj.row * n..(wj.row + 1) * n],
                        );
                    k_lambda += kij * self.lambda[j];
                }
                r[i] = -self.bound(wi) - k_lambda;
            }
            self.ldl_solve(&mut r);
            for i in 0..k {
                self.lambda[i] += r[i];
            }
        }
        self.tmp2 = r;
    }

    /// u = −Σ λ_i σ_i M_{W_i}, then z = R⁻¹(u − v0) and the scaled A z.
    fn primal(&mut self) {
        let n = self.n;
        self.u.iter_mut().for_each(|x| *x = 0.0);
        for (i, h) in self.w.iter().enumerate() {
            let c = -self.lambda[i] * Self::sign(*h);
            let row = &self.mrows[h.row * n..(h.row + 1) * n];
            for j in 0..n {
                self.u[j] += c * row[j];
            }
        }
        for j in 0..n {
            self.z[j] = self.u[j] - self.v0[j];
        }
        back_substitute(&self.r, &mut self.z);
        for i in 0..self.m {
            // over the row's non-zero span only: a zero row (the coupled MPC's leg rows left
            // out this tick) costs a test, a channel row of a coupled QP its channel's columns
            let (c0, c1) = self.a_span[i];
            self.az[i] = dot(&self.arows[i * n + c0..i * n + c1], &self.z[c0..c1]);
        }
    }

    /// The most violated half-space outside W (lowest index on ties), if any.
    fn most_violated(&self) -> Option<(Half, f64)> {
        let mut best: Option<(Half, f64)> = None;
        for i in 0..self.m {
            if self.in_w[i] != 0 {
                continue;
            }
            let s = self.scale[i];
            let (over, under) = if s == 0.0 {
                // a zero row: its bounds must contain 0
                ((-self.hi[i]).max(0.0), self.lo[i].max(0.0))
            } else {
                (self.az[i] - self.hi[i] * s, self.lo[i] * s - self.az[i])
            };
            let (viol, side) = if over >= under {
                (over, 1)
            } else {
                (under, -1)
            };
            let tol = if self.swapped_out[i] {
                self.settings.degenerate_tol.max(self.settings.primal_tol)
            } else {
                self.settings.primal_tol
            };
            if viol > tol && best.is_none_or(|(_, b)| viol > b) {
                best = Some((Half { row: i, side }, viol));
            }
        }
        best
    }

    /// The blocking member for the dual ray of a dependent `h` (coefficients in `tmp`): W
    /// members with c_i > 0 can block, the smallest ratio λ_i / c_i first; among (near-)equal
    /// ratios the largest c_i, so that h is independent of what remains once it leaves.
    fn blocker(&self) -> Option<(usize, f64)> {
        let mut block: Option<(usize, f64, f64)> = None;
        for i in 0..self.w.len() {
            let c = self.tmp[i];
            if !self.equality[self.w[i].row] && c > self.settings.dual_tol {
                let t = self.lambda[i] / c;
                let better = match block {
                    None => true,
                    Some((_, bt, bc)) => {
                        t < bt - 1e-12 * bt.abs().max(1.0)
                            || (t <= bt + 1e-12 * bt.abs().max(1.0) && c > bc)
                    }
                };
                if better {
                    block = Some((i, t, c));
                }
            }
        }
        block.map(|(i, t, _)| (i, t))
    }

    /// A violated `h` that depends linearly on W (its coefficients c in `tmp`): move λ along
    /// the dual ray y = e_h − Σ c_i e_{W_i} and drop the member that blocks first; repeat
    /// until h is independent of what remains (it enters with the accumulated step) or nothing
    /// blocks (the dual is unbounded: infeasible, with y as the certificate in `out.dual`).
    ///
    /// Anti-cycling: every pass drops a row, so this ends within |W| passes. Stopping after one
    /// drop cycled: a numerically tiny c_r (1.8e-6 against others of 6) blocked, h stayed
    /// dependent on the rest, and the next iteration's λ* undid the step and re-added r.
    fn drop_until_independent(&mut self, h: Half, out: &mut QpSolution) -> Option<QpStatus> {
        let mut t_h = 0.0;
        loop {
            let k = self.w.len();
            let Some((r, t)) = self.blocker() else {
                // Farkas certificate in original row terms
                out.dual.clear();
                out.dual.resize(self.m, 0.0);
                out.dual[h.row] += Self::sign(h) * self.scale[h.row];
                for i in 0..k {
                    let wi = self.w[i];
                    out.dual[wi.row] -= self.tmp[i] * Self::sign(wi) * self.scale[wi.row];
                }
                return Some(QpStatus::Infeasible);
            };
            for i in 0..k {
                self.lambda[i] -= t * self.tmp[i];
            }
            t_h += t;
            self.lambda[r] = 0.0;
            let dropped = self.w[r].row;
            if !self.swapped_out[dropped] {
                self.swapped_out[dropped] = true;
                self.swapped.push(dropped);
            }
            self.remove(r);
            if self.append(h) {
                let last = self.w.len() - 1;
                self.lambda[last] = t_h;
                return None;
            }
            // still dependent: `append` left h's coefficients on the remaining rows in tmp
        }
    }

    fn write_out(&self, out: &mut QpSolution, status: QpStatus, iterations: u32) {
        out.z.clear();
        out.z.extend_from_slice(&self.z);
        out.dual.clear();
        out.dual.resize(self.m, 0.0);
        if status == QpStatus::Solved {
            for (i, h) in self.w.iter().enumerate() {
                out.dual[h.row] += Self::sign(*h) * self.lambda[i] * self.scale[h.row];
            }
            out.objective = 0.5 * dot(&self.u, &self.u) - 0.5 * dot(&self.v0, &self.v0);
        } else {
            out.objective = f64::NAN;
        }
        out.iterations = iterations;
        out.active.clear();
        for h in &self.w {
            out.active.push((h.row, h.side));
        }
    }
}

/// The columns from a row's first to one past its last non-zero (`(0, 0)` for a zero row).
fn nonzero_span(row: &[f64]) -> (usize, usize) {
    match row.iter().position(|&x| x != 0.0) {
        Some(c0) => (
            c0,
            row.iter().rposition(|&x| x != 0.0).map_or(c0, |c| c + 1),
        ),
        None => (0, 0),
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// x ← R⁻¹ x for upper triangular R.
fn back_substitute(r: &DMatrix<f64>, x: &mut [f64]) {
    let n = x.len();
    for i in (0..n).rev() {
        let mut s = x[i];
        for j in i + 1..n {
            s -= r[(i, j)] * x[j];
        }
        x[i] = s / r[(i, i)];
    }
}

/// x ← R⁻ᵀ x for upper triangular R.
fn forward_substitute_transpose(r: &DMatrix<f64>, x: &mut [f64]) {
    let n = x.len();
    for i in 0..n {
        let mut s = x[i];
        for j in 0..i {
            s -= r[(j, i)] * x[j];
        }
        x[i] = s / r[(i, i)];
    }
}

impl QpSolver for ActiveSetQp {
    fn solve(&mut self, f: &[f64], lower: &[f64], upper: &[f64], out: &mut QpSolution) -> QpStatus {
        self.lo.copy_from_slice(lower);
        self.hi.copy_from_slice(upper);
        self.v0.copy_from_slice(f);
        for &i in &self.swapped {
            self.swapped_out[i] = false;
        }
        self.swapped.clear();
        forward_substitute_transpose(&self.r, &mut self.v0);

        // Seed: equalities, then the previous working set shifted by the caller's map.
        self.warm.clear();
        for h in &self.warm_next {
            let row = if self.shift.is_empty() {
                Some(h.row)
            } else {
                self.shift[h.row]
            };
            if let Some(row) = row {
                if !self.warm.iter().any(|x| x.row == row) {
                    self.warm.push(Half { row, side: h.side });
                }
            }
        }
        for h in &self.w {
            self.in_w[h.row] = 0;
        }
        self.w.clear();
        for i in 0..self.m {
            // a dependent equality stays out; the primal check then tests its consistency
            if self.equality[i] && self.scale[i] != 0.0 {
                self.append(Half { row: i, side: 1 });
            }
        }
        for idx in 0..self.warm.len() {
            let h = self.warm[idx];
            // a row replaced since (zero now, or its side unbounded) says nothing any more
            let bounded = if h.side < 0 {
                self.lo[h.row].is_finite()
            } else {
                self.hi[h.row].is_finite()
            };
            if self.in_w[h.row] == 0 && !self.equality[h.row] && self.scale[h.row] != 0.0 && bounded
            {
                self.append(h);
            }
        }
        let seeded = self.w.len();
        let mut changed = false;
        let mut iterations = 0u32;
        let status = loop {
            if iterations >= self.settings.max_iter {
                break QpStatus::IterationLimit;
            }
            iterations += 1;
            self.solve_lambda_star();
            let k = self.w.len();
            // (b) dual step when an inequality multiplier of λ* is negative
            let mut blocking: Option<(usize, f64)> = None;
            for i in 0..k {
                if !self.equality[self.w[i].row] && self.lambda_star[i] < -self.settings.dual_tol {
                    let p = self.lambda_star[i] - self.lambda[i];
                    let alpha = if p < 0.0 { -self.lambda[i] / p } else { 0.0 };
                    if blocking.is_none_or(|(_, a)| alpha < a) {
                        blocking = Some((i, alpha));
                    }
                }
            }
            if let Some((r, alpha)) = blocking {
                let alpha = alpha.clamp(0.0, 1.0);
                for i in 0..k {
                    self.lambda[i] += alpha * (self.lambda_star[i] - self.lambda[i]);
                }
                self.remove(r);
                changed = true;
                continue;
            }
            self.lambda[..k].copy_from_slice(&self.lambda_star[..k]);
            // (a) primal check
            self.primal();
            let Some((h, _)) = self.most_violated() else {
                self.refine_lambda();
                self.primal();
                break QpStatus::Solved;
            };
            if self.scale[h.row] == 0.0 {
                // a zero row whose bounds exclude 0 is its own certificate
                out.dual.clear();
                out.dual.resize(self.m, 0.0);
                out.dual[h.row] = Self::sign(h);
                break QpStatus::Infeasible;
            }
            changed = true;
            if self.append(h) {
                continue;
            }
            if let Some(status) = self.drop_until_independent(h, out) {
                break status;
            }
        };
        self.warm_start_held = status == QpStatus::Solved && !changed && seeded == self.w.len();
        if status == QpStatus::Infeasible {
            out.z.clear();
            out.z.extend_from_slice(&self.z);
            out.objective = f64::NAN;
            out.iterations = iterations;
            out.active.clear();
            // restart cold next time: the infeasible set says nothing about the next tick
            self.warm_next.clear();
            return status;
        }
        self.write_out(out, status, iterations);
        self.warm_next.clear();
        for i in 0..self.w.len() {
            let h = self.w[i];
            if !self.equality[h.row] {
                self.warm_next.push(h);
            }
        }
        status
    }

    fn backend(&self) -> QpBackend {
        QpBackend::ActiveSet
    }

    fn set_row_shift(&mut self, shift: Vec<Option<usize>>) {
        self.shift = shift;
    }

    fn replace_rows(&mut self, first: usize, rows: &[f64]) -> Result<(), QpError> {
        let n = self.n;
        let count = rows.len() / n.max(1);
        if rows.len() != count * n || first + count > self.m {
            return Err(QpError::Setup {
                backend: "active-set",
                message: format!(
                    "{} values do not make whole rows {first}.. of a {} × {n} A",
                    rows.len(),
                    self.m
                ),
            });
        }
        if let Some(k) = (first..first + count).find(|&i| self.equality[i]) {
            return Err(QpError::Setup {
                backend: "active-set",
                message: format!("row {k} is an equality: it cannot be replaced"),
            });
        }
        for (k, row) in rows.chunks_exact(n).enumerate() {
            self.set_row(first + k, row);
        }
        Ok(())
    }

    fn warm_start_held(&self) -> bool {
        self.warm_start_held
    }
}
