//! Cross-checking a run's QPs against clarabel with tightened tolerances.
//!
//! Agreement policy (cond(H) is 1e6–1e7 on these problems, so the first move of two exact
//! solvers agrees to about 1e-5 and clarabel's to about 2e-4 at default tolerances): same
//! status; objectives within 1e-6 relative (to max(1, |J|)); first move within 1e-4 in its units
//! (m/s² or rad/s²). A first move that misses raw clarabel is compared again with clarabel's
//! solution polished on its own active rows: agreement there means the interior point, not the
//! backend, was off.

use serde::{Deserialize, Serialize};

use crate::qp::{ClarabelQp, QpSolution, QpSolver, QpStatus};
use crate::sim::QpLog;
use crate::CueingError;

pub const OBJECTIVE_REL_TOL: f64 = 1e-6;
pub const FIRST_MOVE_TOL: f64 = 1e-4;
/// clarabel's tolerances for the reference solve; where clarabel reports a numerical failure at
/// these (it does on a few per cent of these ill-conditioned QPs) the solve is repeated at its
/// default 1e-8.
pub const REFERENCE_EPS: f64 = 1e-10;

/// A QP where the two backends disagree, with the figures that show by how much.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Disagreement {
    pub tick: usize,
    pub channel: String,
    pub status: QpStatus,
    pub reference_status: QpStatus,
    pub objective_rel_error: f64,
    pub first_move_error: f64,
    /// Objectives of the backend and of clarabel (a lower one at equal feasibility is closer to
    /// the optimum).
    pub objective: f64,
    pub reference_objective: f64,
    /// Largest bound violation of each solution, in the rows' units.
    pub primal_violation: f64,
    pub reference_primal_violation: f64,
    /// First-move distance to clarabel's solution polished on its own active rows (an exact
    /// KKT solve), when the polish succeeds.
    pub polished_first_move_error: Option<f64>,
    /// Same status, and the backend's point is feasible (to 1e-9) with an objective no higher
    /// than clarabel's (to 1e-9 relative): for a convex QP it is then clarabel's point that is
    /// further from the optimum (its first move wanders along directions the objective barely
    /// sees, cond(H) ≈ 1e6–1e7).
    pub borderline: bool,
}

/// Polishes an interior-point solution: the rows it holds at a bound are solved as equalities
/// with H exactly (a dense KKT solve), which removes the interior-point residual. `None` when
/// those rows are dependent or the polished point leaves the feasible set.
pub fn polish(
    p: &crate::qp::QpProblem,
    f: &[f64],
    l: &[f64],
    u: &[f64],
    z: &[f64],
    dual: &[f64],
) -> Option<Vec<f64>> {
    use nalgebra::{DMatrix, DVector};
    let n = p.n_vars();
    let az = &p.a * DVector::from_column_slice(z);
    let mut rows = Vec::new();
    for i in 0..p.n_rows() {
        let tight_u = (u[i] - az[i]).abs() <= 1e-7 * (1.0 + u[i].abs());
        let tight_l = (az[i] - l[i]).abs() <= 1e-7 * (1.0 + l[i].abs());
        if dual[i] > 1e-9 && tight_u {
            rows.push((i, u[i]));
        } else if dual[i] < -1e-9 && tight_l {
            rows.push((i, l[i]));
        }
    }
    // keep a linearly independent subset (move blocking repeats rows exactly)
    let mut basis: Vec<DVector<f64>> = Vec::new();
    rows.retain(|&(i, _)| {
        let mut v = p.a.row(i).transpose().into_owned();
        let norm = v.norm();
        for b in &basis {
            let c = b.dot(&v);
            v -= b * c;
        }
        if v.norm() > 1e-9 * norm.max(1e-300) {
            let vn = v.norm();
            basis.push(v / vn);
            true
        } else {
            false
        }
    });
    let k = rows.len();
    let mut kkt = DMatrix::zeros(n + k, n + k);
    let mut rhs = DVector::zeros(n + k);
    kkt.view_mut((0, 0), (n, n)).copy_from(&p.h);
    for (j, &(i, b)) in rows.iter().enumerate() {
        for c in 0..n {
            kkt[(n + j, c)] = p.a[(i, c)];
            kkt[(c, n + j)] = p.a[(i, c)];
        }
        rhs[n + j] = b;
    }
    for c in 0..n {
        rhs[c] = -f[c];
    }
    let sol = kkt.lu().solve(&rhs)?;
    let zp: Vec<f64> = sol.rows(0, n).iter().copied().collect();
    (violation(p, &zp, l, u) <= 1e-8).then_some(zp)
}

fn violation(p: &crate::qp::QpProblem, z: &[f64], l: &[f64], u: &[f64]) -> f64 {
    if z.len() != p.n_vars() {
        return f64::NAN;
    }
    let az = &p.a * nalgebra::DVector::from_column_slice(z);
    (0..az.len())
        .map(|i| (l[i] - az[i]).max(az[i] - u[i]).max(0.0))
        .fold(0.0, f64::max)
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct CrosscheckReport {
    pub qps: usize,
    pub infeasible_both: usize,
    pub max_objective_rel_error: f64,
    pub max_first_move_error: f64,
    /// QPs clarabel could not solve at either tolerance (numerical error, iteration limit) while
    /// the backend returned a feasible solution: no reference, so no comparison.
    pub reference_failures: usize,
    /// QPs whose first move differs from raw clarabel by more than the tolerance but agrees
    /// with clarabel's polished solution: clarabel's own inaccuracy in a flat direction.
    pub resolved_by_polish: usize,
    pub disagreements: Vec<Disagreement>,
}

impl CrosscheckReport {
    pub fn merge(&mut self, other: CrosscheckReport) {
        self.qps += other.qps;
        self.infeasible_both += other.infeasible_both;
        self.max_objective_rel_error = self
            .max_objective_rel_error
            .max(other.max_objective_rel_error);
        self.max_first_move_error = self.max_first_move_error.max(other.max_first_move_error);
        self.resolved_by_polish += other.resolved_by_polish;
        self.reference_failures += other.reference_failures;
        self.disagreements.extend(other.disagreements);
    }
}

/// Solves every recorded QP with clarabel and compares.
pub fn crosscheck(log: &QpLog) -> Result<CrosscheckReport, CueingError> {
    let mut refs: Vec<(ClarabelQp, ClarabelQp)> = log
        .problems
        .iter()
        .map(|(_, p, _)| {
            Ok((
                ClarabelQp::with_tolerance(p, REFERENCE_EPS)?,
                ClarabelQp::new(p)?,
            ))
        })
        .collect::<Result<_, CueingError>>()?;
    let mut report = CrosscheckReport::default();
    let mut sol = QpSolution::default();
    for r in &log.records {
        let (kind, problem, nu) = &log.problems[r.channel];
        let (tight, default) = &mut refs[r.channel];
        let mut status = tight.solve(&r.f, &r.lower, &r.upper, &mut sol);
        if !matches!(status, QpStatus::Solved | QpStatus::Infeasible) {
            status = default.solve(&r.f, &r.lower, &r.upper, &mut sol);
        }
        report.qps += 1;
        if !matches!(status, QpStatus::Solved | QpStatus::Infeasible)
            && r.status == QpStatus::Solved
            && violation(problem, &r.z, &r.lower, &r.upper) <= 1e-9
        {
            report.reference_failures += 1;
            continue;
        }
        let (obj_err, move_err) = if status == QpStatus::Solved && r.status == QpStatus::Solved {
            let obj = (r.objective - sol.objective).abs() / sol.objective.abs().max(1.0);
            let mv = r.z[..*nu]
                .iter()
                .zip(&sol.z[..*nu])
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            (obj, mv)
        } else {
            (0.0, 0.0)
        };
        if status == QpStatus::Infeasible && r.status == QpStatus::Infeasible {
            report.infeasible_both += 1;
        }
        report.max_objective_rel_error = report.max_objective_rel_error.max(obj_err);
        let mut polished_err = None;
        let mut move_err = move_err;
        if status == r.status && move_err > FIRST_MOVE_TOL {
            if let Some(zp) = polish(problem, &r.f, &r.lower, &r.upper, &sol.z, &sol.dual) {
                let e = r.z[..*nu]
                    .iter()
                    .zip(&zp[..*nu])
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                polished_err = Some(e);
                if e <= FIRST_MOVE_TOL {
                    report.resolved_by_polish += 1;
                    move_err = e;
                }
            }
        }
        report.max_first_move_error = report.max_first_move_error.max(move_err);
        if status != r.status || obj_err > OBJECTIVE_REL_TOL || move_err > FIRST_MOVE_TOL {
            report.disagreements.push(Disagreement {
                tick: r.tick,
                channel: kind.name().into(),
                status: r.status,
                reference_status: status,
                objective_rel_error: obj_err,
                first_move_error: move_err,
                objective: r.objective,
                reference_objective: sol.objective,
                primal_violation: violation(problem, &r.z, &r.lower, &r.upper),
                reference_primal_violation: violation(problem, &sol.z, &r.lower, &r.upper),
                polished_first_move_error: polished_err,
                borderline: status == r.status
                    && violation(problem, &r.z, &r.lower, &r.upper) <= 1e-9
                    && r.objective <= sol.objective + 1e-9 * sol.objective.abs().max(1.0),
            });
        }
    }
    Ok(report)
}
