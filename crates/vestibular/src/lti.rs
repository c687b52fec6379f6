//! Transfer functions, continuous state-space realisations and exact ZOH discretisation.

use nalgebra::{DMatrix, DVector};

/// Errors building or discretising an LTI model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LtiError {
    #[error(
        "transfer function is improper: numerator degree {num} exceeds denominator degree {den}"
    )]
    Improper { num: usize, den: usize },
    #[error("transfer function denominator has a zero leading coefficient")]
    ZeroLeadingDenominator,
    #[error("sample time must be finite and > 0 s, got {0}")]
    BadSampleTime(f64),
    #[error("coefficient {index} of the {which} is not finite ({value})")]
    NonFinite {
        which: &'static str,
        index: usize,
        value: f64,
    },
}

/// A SISO rational transfer function `num(s)/den(s)`, coefficients in descending powers of `s`.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferFunction {
    pub num: Vec<f64>,
    pub den: Vec<f64>,
}

impl TransferFunction {
    pub fn new(num: Vec<f64>, den: Vec<f64>) -> Self {
        Self { num, den }
    }

    /// Polynomial product of factors given in descending powers.
    pub fn poly_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; a.len() + b.len() - 1];
        for (i, x) in a.iter().enumerate() {
            for (j, y) in b.iter().enumerate() {
                out[i + j] += x * y;
            }
        }
        out
    }

    /// Evaluates the transfer function at a (real) point `s`.
    pub fn eval(&self, s: f64) -> f64 {
        let horner = |p: &[f64]| p.iter().fold(0.0, |acc, c| acc * s + c);
        horner(&self.num) / horner(&self.den)
    }

    /// Steady-state gain `H(0)`.
    pub fn dc_gain(&self) -> f64 {
        self.num.last().copied().unwrap_or(0.0) / self.den.last().copied().unwrap_or(f64::NAN)
    }

    /// Observable canonical realisation (`C = [1 0 … 0]`), the form of eq. (9) of the paper.
    pub fn realize(&self) -> Result<StateSpace, LtiError> {
        for (which, p) in [("numerator", &self.num), ("denominator", &self.den)] {
            if let Some((index, &value)) = p.iter().enumerate().find(|(_, c)| !c.is_finite()) {
                return Err(LtiError::NonFinite {
                    which,
                    index,
                    value,
                });
            }
        }
        let den = trim_leading_zeros(&self.den);
        let num = trim_leading_zeros(&self.num);
        if den.is_empty() {
            return Err(LtiError::ZeroLeadingDenominator);
        }
        let n = den.len() - 1;
        if num.len() > den.len() {
            return Err(LtiError::Improper {
                num: num.len() - 1,
                den: n,
            });
        }
        let lead = den[0];
        let a: Vec<f64> = den.iter().map(|c| c / lead).collect();
        // Pad the numerator to the denominator's length, normalised by the same leading term.
        let mut b = vec![0.0; n + 1 - num.len()];
        b.extend(num.iter().map(|c| c / lead));
        let d = b[0];
        let mut sa = DMatrix::zeros(n, n);
        let mut sb = DMatrix::zeros(n, 1);
        for i in 0..n {
            sa[(i, 0)] = -a[i + 1];
            if i + 1 < n {
                sa[(i, i + 1)] = 1.0;
            }
            sb[(i, 0)] = b[i + 1] - d * a[i + 1];
        }
        let mut sc = DMatrix::zeros(1, n);
        if n > 0 {
            sc[(0, 0)] = 1.0;
        }
        Ok(StateSpace {
            a: sa,
            b: sb,
            c: sc,
            d: DMatrix::from_element(1, 1, d),
        })
    }
}

fn trim_leading_zeros(p: &[f64]) -> Vec<f64> {
    p.iter().copied().skip_while(|c| *c == 0.0).collect()
}

/// A continuous-time state-space model `ẋ = A x + B u`, `y = C x + D u`.
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
}

impl StateSpace {
    pub fn n_states(&self) -> usize {
        self.a.nrows()
    }

    /// Exact zero-order-hold discretisation with step `ts_s`.
    pub fn discretize(&self, ts_s: f64) -> Result<DiscreteStateSpace, LtiError> {
        let (ad, bd) = zoh(&self.a, &self.b, ts_s)?;
        Ok(DiscreteStateSpace {
            a: ad,
            b: bd,
            c: self.c.clone(),
            d: self.d.clone(),
            ts_s,
        })
    }

    /// The state at which `ẋ = 0` for a constant input `u`; `None` when `A` is singular
    /// (the model has an integrator and no steady state).
    pub fn steady_state(&self, u: &DVector<f64>) -> Option<DVector<f64>> {
        let rhs = -(&self.b * u);
        self.a.clone().lu().solve(&rhs)
    }
}

/// Exact ZOH discretisation: `expm([A B; 0 0]·ts) = [Ad Bd; 0 I]`.
pub fn zoh(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    ts_s: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), LtiError> {
    if !(ts_s.is_finite() && ts_s > 0.0) {
        return Err(LtiError::BadSampleTime(ts_s));
    }
    let n = a.nrows();
    let m = b.ncols();
    let mut big = DMatrix::zeros(n + m, n + m);
    big.view_mut((0, 0), (n, n)).copy_from(a);
    big.view_mut((0, n), (n, m)).copy_from(b);
    let e = (big * ts_s).exp();
    Ok((
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    ))
}

/// A discrete-time model `x⁺ = A x + B u`, `y = C x + D u`, with its step.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteStateSpace {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
    pub ts_s: f64,
}

impl DiscreteStateSpace {
    /// One step of a SISO model: returns `y(k)` and advances `x` to `x(k+1)`.
    pub fn step_siso(&self, x: &mut DVector<f64>, u: f64) -> f64 {
        let y = (&self.c * &*x)[(0, 0)] + self.d[(0, 0)] * u;
        let next = &self.a * &*x + self.b.column(0) * u;
        x.copy_from(&next);
        y
    }
}
