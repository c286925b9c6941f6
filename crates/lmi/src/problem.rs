//! The data of the terminal-set synthesis and its checks.

use nalgebra::{DMatrix, DVector};

use cesmpc_model::InvalidParameter;

use crate::LmiError;

/// The data of the terminal-set synthesis (ERRATA 13-14): the linear
/// coupling-error dynamics `δ(h+1) = A δ(h) + B v(h)` of the local law, the
/// stage weights `Q` (on δ) and `R` (on v), and the bound `|v_j| <= v_max_j`
/// that the local law must respect everywhere in Ω.
///
/// `state_scale` and `input_scale` define the change of variables
/// `δ = diag(state_scale) δ̃`, `v = diag(input_scale) ṽ` in which the SDP is
/// solved (an exact reformulation; it only conditions the numbers).
#[derive(Debug, Clone, PartialEq)]
pub struct TerminalSetProblem {
    /// `A` (`m x m`).
    pub a: DMatrix<f64>,
    /// `B` (`m x p`).
    pub b: DMatrix<f64>,
    /// `Q` (`m x m`, symmetric PSD).
    pub q: DMatrix<f64>,
    /// `R` (`p x p`, symmetric PSD).
    pub r: DMatrix<f64>,
    /// `v_max` (`p`), > 0.
    pub v_max: DVector<f64>,
    /// State scaling of the SDP (`m`), > 0.
    pub state_scale: DVector<f64>,
    /// Input scaling of the SDP (`p`), > 0.
    pub input_scale: DVector<f64>,
}

impl TerminalSetProblem {
    /// The local-law dynamics of the manipulator in δ coordinates (ERRATA 12):
    /// `A = [[I, T I], [0, I]]`, `B̄ = [T²/2 I; T I]` for `n` joints, with
    /// diagonal weights `Q = diag(q1, q2)`, `R = diag(r)` (on the
    /// acceleration `v`, (rad/s²)⁻²) and the bound `v_max` (rad/s²). The SDP
    /// is scaled to time units where `T = 1` and position units where the
    /// largest position weight is 1.
    ///
    /// # Errors
    /// [`LmiError::InvalidParameter`] for a non-positive period or `v_max`,
    /// negative or non-finite weights, or slices of the wrong length.
    pub fn double_integrator(period: f64, q1: &[f64], q2: &[f64], r: &[f64], v_max: &[f64]) -> Result<Self, LmiError> {
        let n = q1.len();
        let bad =
            |name: &str, value: f64, reason: &'static str| LmiError::from(InvalidParameter::new(name, value, reason));
        if !(period.is_finite() && period > 0.0) {
            return Err(bad("period", period, "must be finite and > 0"));
        }
        if n == 0 || q2.len() != n || r.len() != n || v_max.len() != n {
            return Err(bad("weights", n as f64, "q1, q2, r and v_max need one entry per joint"));
        }
        for (name, v) in [("q1", q1), ("q2", q2), ("r", r)] {
            if let Some(x) = v.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
                return Err(bad(name, *x, "must be finite and >= 0"));
            }
        }
        if let Some(x) = v_max.iter().find(|x| !(x.is_finite() && **x > 0.0)) {
            return Err(bad("v_max", *x, "must be finite and > 0"));
        }
        let t = period;
        let m = 2 * n;
        let mut a = DMatrix::identity(m, m);
        let mut b = DMatrix::zeros(m, n);
        for j in 0..n {
            a[(j, n + j)] = t;
            b[(j, j)] = 0.5 * t * t;
            b[(n + j, j)] = t;
        }
        let q = DMatrix::from_diagonal(&DVector::from_iterator(m, q1.iter().chain(q2).copied()));
        let r = DMatrix::from_diagonal(&DVector::from_column_slice(r));
        let position = 1.0
            / q1.iter()
                .chain(q2.iter().map(|x| x / (t * t)).collect::<Vec<_>>().iter())
                .fold(1e-12f64, |a, b| a.max(*b))
                .sqrt();
        let state_scale = DVector::from_fn(m, |i, _| if i < n { position } else { position / t });
        let input_scale = DVector::from_element(n, position / (t * t));
        Ok(Self { a, b, q, r, v_max: DVector::from_column_slice(v_max), state_scale, input_scale })
    }
}

/// Checks the problem's shapes and values.
pub(crate) fn validate(problem: &TerminalSetProblem) -> Result<(), LmiError> {
    let (m, p) = (problem.a.nrows(), problem.b.ncols());
    let shapes = problem.a.ncols() == m
        && problem.b.nrows() == m
        && problem.q.shape() == (m, m)
        && problem.r.shape() == (p, p)
        && problem.v_max.len() == p
        && problem.state_scale.len() == m
        && problem.input_scale.len() == p;
    if !shapes {
        return Err(LmiError::from(InvalidParameter::new(
            "dimensions",
            m as f64,
            "A, B, Q, R, v_max and scales do not fit",
        )));
    }
    let finite = |v: &DMatrix<f64>| v.iter().all(|x| x.is_finite());
    if !(finite(&problem.a) && finite(&problem.b) && finite(&problem.q) && finite(&problem.r)) {
        return Err(LmiError::from(InvalidParameter::new("data", f64::NAN, "must be finite")));
    }
    for (name, v) in
        [("v_max", &problem.v_max), ("state_scale", &problem.state_scale), ("input_scale", &problem.input_scale)]
    {
        if let Some(x) = v.iter().find(|x| !(x.is_finite() && **x > 0.0)) {
            return Err(LmiError::from(InvalidParameter::new(name, *x, "must be finite and > 0")));
        }
    }
    Ok(())
}
