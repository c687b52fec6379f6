//! Random dense QPs for testing the backends against each other: the property tests draw their
//! seeds from proptest, `cuetwin bench --random-qps N` from [`SplitMix64`] (one fixed seed, so
//! a count of QPs is the same set on every machine).

use nalgebra::{DMatrix, DVector};

use super::{
    ActiveSetQp, ActiveSetSettings, ClarabelQp, QpProblem, QpSolution, QpSolver, QpStatus,
};

/// A small, fast, fully specified generator (Steele, Lea & Flood 2014): the same sequence on
/// every platform, no dependency.
#[derive(Debug, Clone)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [−1, 1).
    pub fn next_signed(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    /// Uniform in 0..n (0 for n = 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }

    /// A uniformly chosen element of a non-empty slice.
    pub fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }
}

/// A QP from a stream of numbers in [−1, 1]: `H = LLᵀ + 0.1 I`, random rows; `feasible` puts a
/// random point inside every row (some one-sided), otherwise the rows are random boxes that may
/// or may not intersect. `seed` is cycled when it runs out.
pub fn random_qp(n: usize, m: usize, seed: &[f64], feasible: bool) -> (QpProblem, Vec<f64>) {
    let mut it = seed.iter().cycle().copied();
    let mut next = move || it.next().unwrap_or(0.0);
    let l = DMatrix::from_fn(n, n, |_, _| next());
    let h = &l * l.transpose() + DMatrix::identity(n, n) * 0.1;
    let a = DMatrix::from_fn(m, n, |_, _| next());
    let z0 = DVector::from_fn(n, |_, _| next());
    let az0 = &a * &z0;
    let mut lower = Vec::new();
    let mut upper = Vec::new();
    for i in 0..m {
        let w1 = next().abs();
        let w2 = next().abs();
        if feasible {
            lower.push(if next() > 0.6 {
                f64::NEG_INFINITY
            } else {
                az0[i] - w1
            });
            upper.push(az0[i] + w2);
        } else {
            let c = next() * 2.0;
            lower.push(c - w1 * 0.3);
            upper.push(c + w2 * 0.3);
        }
    }
    let f: Vec<f64> = (0..n).map(|_| next() * 5.0).collect();
    let p = QpProblem {
        h,
        a,
        lower: DVector::from_vec(lower),
        upper: DVector::from_vec(upper),
    };
    (p, f)
}

/// Solves `p` with both backends (clarabel at `1e-10`).
pub fn solve_both(p: &QpProblem, f: &[f64]) -> ((QpStatus, QpSolution), (QpStatus, QpSolution)) {
    let (mut sa, mut sc) = (QpSolution::default(), QpSolution::default());
    let l: Vec<f64> = p.lower.iter().copied().collect();
    let u: Vec<f64> = p.upper.iter().copied().collect();
    let st_a = match ActiveSetQp::new(p, ActiveSetSettings::default()) {
        Ok(mut a) => a.solve(f, &l, &u, &mut sa),
        Err(_) => QpStatus::NumericalError,
    };
    let st_c = match ClarabelQp::with_tolerance(p, 1e-10) {
        Ok(mut c) => c.solve(f, &l, &u, &mut sc),
        Err(_) => QpStatus::NumericalError,
    };
    ((st_a, sa), (st_c, sc))
}

/// Status agreement of the two backends on random possibly-infeasible QPs.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct StatusAgreement {
    pub qps: u64,
    /// clarabel decisive (solved or infeasible) and the active set agrees.
    pub agree: u64,
    /// clarabel decisive and the active set says otherwise (first few kept in `examples`).
    pub disagree: u64,
    /// clarabel not decisive at 1e-10 (near-empty sets it can call either way).
    pub undecided: u64,
    pub active_set_iteration_limit: u64,
    pub max_active_set_iterations: u32,
    /// (index, n, m, active-set status, clarabel status) of the first disagreements.
    pub examples: Vec<(u64, usize, usize, String, String)>,
}

/// The random possibly-infeasible QPs `range` of the family seeded by `seed` (n in 1..5, m in
/// 1..16, like the property test). QP k has a generator of its own, so any split of a count
/// into ranges (threads) gives the same QPs.
pub fn status_agreement(seed: u64, range: std::ops::Range<u64>) -> StatusAgreement {
    let mut r = StatusAgreement::default();
    for k in range {
        let (p, f) = family_qp(seed, k);
        let (n, m) = (p.n_vars(), p.n_rows());
        let ((sa, a), (sc, _)) = solve_both(&p, &f);
        r.qps += 1;
        r.max_active_set_iterations = r.max_active_set_iterations.max(a.iterations);
        r.active_set_iteration_limit += u64::from(sa == QpStatus::IterationLimit);
        if !matches!(sc, QpStatus::Solved | QpStatus::Infeasible) {
            r.undecided += 1;
        } else if sa == sc {
            r.agree += 1;
        } else {
            r.disagree += 1;
            if r.examples.len() < 10 {
                r.examples
                    .push((k, n, m, sa.name().to_string(), sc.name().to_string()));
            }
        }
    }
    r
}

impl StatusAgreement {
    /// Adds the counts of another range (examples kept in QP order, ten at most).
    pub fn merge(&mut self, o: StatusAgreement) {
        self.qps += o.qps;
        self.agree += o.agree;
        self.disagree += o.disagree;
        self.undecided += o.undecided;
        self.active_set_iteration_limit += o.active_set_iteration_limit;
        self.max_active_set_iterations = self
            .max_active_set_iterations
            .max(o.max_active_set_iterations);
        self.examples.extend(o.examples);
        self.examples.sort();
        self.examples.truncate(10);
    }
}

/// The QP `k` of the family seeded by `seed` (to reproduce an example of [`status_agreement`]).
pub fn family_qp(seed: u64, k: u64) -> (QpProblem, Vec<f64>) {
    let mut rng = SplitMix64(seed ^ k.wrapping_mul(0xD1B5_4A32_D192_ED03));
    let n = 1 + (rng.next_u64() % 4) as usize;
    let m = 1 + (rng.next_u64() % 15) as usize;
    let len = 64 + (rng.next_u64() % 136) as usize;
    let numbers: Vec<f64> = (0..len).map(|_| rng.next_signed()).collect();
    random_qp(n, m, &numbers, false)
}
