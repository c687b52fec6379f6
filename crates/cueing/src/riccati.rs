//! Discrete algebraic Riccati equation by the structure-preserving doubling algorithm.
//!
//! `P = Aᵀ P A − Aᵀ P B (R + Bᵀ P B)⁻¹ Bᵀ P A + Q`, the paper's eq. (23). Doubling converges
//! quadratically, which matters here: the vestibular adaptation poles sit at
//! `e^{−ts/τa} ≈ 0.9988`, where the plain Riccati iteration needs thousands of steps.

use nalgebra::DMatrix;

use crate::CueingError;

/// Solves the DARE; returns the stabilising solution P.
pub fn solve_dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>, CueingError> {
    let n = a.nrows();
    let r_inv = r
        .clone()
        .cholesky()
        .ok_or_else(|| CueingError::Model("DARE: R is not positive definite".into()))?
        .inverse();
    let mut ak = a.clone();
    let mut gk = b * r_inv * b.transpose();
    let mut hk = q.clone();
    let eye = DMatrix::<f64>::identity(n, n);
    for _ in 0..100 {
        let w = (&eye + &gk * &hk)
            .lu()
            .try_inverse()
            .ok_or_else(|| CueingError::Model("DARE: doubling step is singular".into()))?;
        let a_next = &ak * &w * &ak;
        let g_next = &gk + &ak * &w * &gk * ak.transpose();
        let h_next = &hk + ak.transpose() * &hk * &w * &ak;
        let change = (&h_next - &hk).amax() / h_next.amax().max(1e-300);
        ak = a_next;
        gk = (&g_next + g_next.transpose()) * 0.5;
        hk = (&h_next + h_next.transpose()) * 0.5;
        if change < 1e-13 {
            return Ok(hk);
        }
    }
    Err(CueingError::Model(
        "DARE: doubling did not converge in 100 steps (is (A, B) stabilisable?)".into(),
    ))
}

/// Residual of the DARE for a candidate P, relative to ‖P‖.
pub fn dare_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> f64 {
    let s = r + b.transpose() * p * b;
    let k = s
        .lu()
        .solve(&(b.transpose() * p * a))
        .expect("R + BᵀPB invertible");
    let rhs = a.transpose() * p * a - a.transpose() * p * b * k + q;
    (rhs - p).amax() / p.amax()
}
