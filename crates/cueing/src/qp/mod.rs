//! Dense convex QPs with two-sided rows, and the solver backends behind one trait.
//!
//! Problem: `min ½ zᵀH z + fᵀz  s.t.  l ≤ A z ≤ u`, H symmetric positive definite; `H` and `A`
//! are fixed when a solver is built, `f`, `l`, `u` change per solve. Rows with `l = u` are
//! equalities; an infinite bound drops that side of the row. Which bounds are finite and which
//! rows are equalities is fixed by the template bounds given at build time.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::config::QpBackend;

mod active_set;
pub mod random;

pub use active_set::{ActiveSetQp, ActiveSetSettings};

/// The fixed part of a QP and its template bounds.
#[derive(Debug, Clone)]
pub struct QpProblem {
    pub h: DMatrix<f64>,
    pub a: DMatrix<f64>,
    pub lower: DVector<f64>,
    pub upper: DVector<f64>,
}

impl QpProblem {
    pub fn n_vars(&self) -> usize {
        self.h.nrows()
    }

    pub fn n_rows(&self) -> usize {
        self.a.nrows()
    }
}

/// Outcome of one solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QpStatus {
    Solved,
    /// The constraints have no common point (certified by the backend).
    Infeasible,
    IterationLimit,
    NumericalError,
}

impl QpStatus {
    pub fn name(self) -> &'static str {
        match self {
            QpStatus::Solved => "solved",
            QpStatus::Infeasible => "infeasible",
            QpStatus::IterationLimit => "iteration_limit",
            QpStatus::NumericalError => "numerical_error",
        }
    }
}

/// Solution of one solve; `dual[i] > 0` when row i pushes on its upper bound, `< 0` on its lower.
#[derive(Debug, Clone, Default)]
pub struct QpSolution {
    pub z: Vec<f64>,
    pub dual: Vec<f64>,
    pub objective: f64,
    pub iterations: u32,
    /// Active rows at the solution: (row, +1 upper / −1 lower); empty for interior-point backends.
    pub active: Vec<(usize, i8)>,
}

/// A QP solver with fixed H and (except through [`QpSolver::replace_rows`]) fixed A.
/// (`Send`: a live session solves on a thread of its own.)
pub trait QpSolver: Send {
    fn solve(&mut self, f: &[f64], lower: &[f64], upper: &[f64], out: &mut QpSolution) -> QpStatus;
    fn backend(&self) -> QpBackend;

    /// How rows move from one solve to the next (receding horizon): `shift[old_row]` is the row
    /// that takes its place, for backends that warm start from the previous active set.
    fn set_row_shift(&mut self, _shift: Vec<Option<usize>>) {}

    /// Whether the last solve finished on the working set it was warm-started with.
    fn warm_start_held(&self) -> bool {
        false
    }

    /// Replaces rows `first..` of A by `rows` (row-major, whole rows; equality rows stay), for
    /// a constraint linearised anew every solve. H and the row count stay fixed.
    fn replace_rows(&mut self, _first: usize, _rows: &[f64]) -> Result<(), QpError> {
        Err(QpError::Setup {
            backend: self.backend().name(),
            message: "this backend keeps A fixed: rebuild it for new rows".into(),
        })
    }
}

#[derive(Debug, thiserror::Error)]
pub enum QpError {
    #[error("QP setup failed in {backend}: {message}")]
    Setup {
        backend: &'static str,
        message: String,
    },
}

/// Builds the configured backend for a problem.
pub fn build_solver(backend: QpBackend, problem: &QpProblem) -> Result<Box<dyn QpSolver>, QpError> {
    match backend {
        QpBackend::Clarabel => Ok(Box::new(ClarabelQp::new(problem)?)),
        QpBackend::ActiveSet => Ok(Box::new(ActiveSetQp::new(
            problem,
            ActiveSetSettings::default(),
        )?)),
    }
}

/// Where each clarabel row comes from.
#[derive(Debug, Clone, Copy)]
enum RowMap {
    Eq(usize),
    Upper(usize),
    Lower(usize),
}

/// clarabel (interior point): no warm start, but certificates of infeasibility; the certifying
/// reference backend.
pub struct ClarabelQp {
    solver: DefaultSolver<f64>,
    rows: Vec<RowMap>,
    n: usize,
    m: usize,
    b: Vec<f64>,
}

fn csc_from_dense(m: &DMatrix<f64>, upper_triangle_only: bool) -> CscMatrix<f64> {
    let (nr, nc) = m.shape();
    let mut colptr = Vec::with_capacity(nc + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for j in 0..nc {
        let last = if upper_triangle_only { j + 1 } else { nr };
        for i in 0..last {
            let v = m[(i, j)];
            // keep the pattern fixed: structural zeros of the template stay structural
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(nr, nc, colptr, rowval, nzval)
}

impl ClarabelQp {
    /// clarabel with its default tolerances (1e-8).
    pub fn new(p: &QpProblem) -> Result<Self, QpError> {
        Self::with_tolerance(p, 1e-8)
    }

    /// clarabel with tightened gap and feasibility tolerances, for cross-checks.
    pub fn with_tolerance(p: &QpProblem, eps: f64) -> Result<Self, QpError> {
        let n = p.n_vars();
        let m = p.n_rows();
        let mut rows = Vec::new();
        for i in 0..m {
            if p.lower[i] == p.upper[i] {
                rows.push(RowMap::Eq(i));
            }
        }
        let n_eq = rows.len();
        for i in 0..m {
            if p.lower[i] == p.upper[i] {
                continue;
            }
            if p.upper[i].is_finite() {
                rows.push(RowMap::Upper(i));
            }
            if p.lower[i].is_finite() {
                rows.push(RowMap::Lower(i));
            }
        }
        let mut a = DMatrix::zeros(rows.len(), n);
        for (r, map) in rows.iter().enumerate() {
            match *map {
                RowMap::Eq(i) | RowMap::Upper(i) => a.row_mut(r).copy_from(&p.a.row(i)),
                RowMap::Lower(i) => a.row_mut(r).copy_from(&(-p.a.row(i))),
            }
        }
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .max_iter(200)
            .tol_gap_abs(eps)
            .tol_gap_rel(eps)
            .tol_feas(eps)
            .build()
            .map_err(|e| QpError::Setup {
                backend: "clarabel",
                message: format!("{e:?}"),
            })?;
        let mut cones = Vec::new();
        if n_eq > 0 {
            cones.push(SupportedConeT::ZeroConeT(n_eq));
        }
        if rows.len() > n_eq {
            cones.push(SupportedConeT::NonnegativeConeT(rows.len() - n_eq));
        }
        let h = csc_from_dense(&p.h, true);
        let ac = csc_from_dense(&a, false);
        let b = vec![0.0; rows.len()];
        let q = vec![0.0; n];
        let solver =
            DefaultSolver::new(&h, &q, &ac, &b, &cones, settings).map_err(|e| QpError::Setup {
                backend: "clarabel",
                message: format!("{e:?}"),
            })?;
        Ok(Self {
            solver,
            rows,
            n,
            m,
            b,
        })
    }
}

impl QpSolver for ClarabelQp {
    fn solve(&mut self, f: &[f64], lower: &[f64], upper: &[f64], out: &mut QpSolution) -> QpStatus {
        for (r, map) in self.rows.iter().enumerate() {
            self.b[r] = match *map {
                RowMap::Eq(i) | RowMap::Upper(i) => upper[i],
                RowMap::Lower(i) => -lower[i],
            };
        }
        if self.solver.update_q(&f.to_vec()).is_err() || self.solver.update_b(&self.b).is_err() {
            return QpStatus::NumericalError;
        }
        self.solver.solve();
        let sol = &self.solver.solution;
        out.z.clear();
        out.z.extend_from_slice(&sol.x[..self.n]);
        out.dual.clear();
        out.dual.resize(self.m, 0.0);
        for (r, map) in self.rows.iter().enumerate() {
            match *map {
                RowMap::Eq(i) | RowMap::Upper(i) => out.dual[i] += sol.z[r],
                RowMap::Lower(i) => out.dual[i] -= sol.z[r],
            }
        }
        out.objective = sol.obj_val;
        out.iterations = sol.iterations;
        match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => QpStatus::Solved,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                QpStatus::Infeasible
            }
            SolverStatus::MaxIterations | SolverStatus::MaxTime => QpStatus::IterationLimit,
            _ => QpStatus::NumericalError,
        }
    }

    fn backend(&self) -> QpBackend {
        QpBackend::Clarabel
    }
}
