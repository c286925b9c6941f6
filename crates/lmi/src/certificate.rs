//! The certificate of a terminal set: the decrease inequality and the input
//! bound checked on the answer itself, with the smallest back-off of `P`
//! that makes both hold; the certified set and its diagnostics.

use clarabel::solver::SolverStatus;
use nalgebra::DMatrix;

use cesmpc_model::InvalidParameter;

use crate::problem::{TerminalSetProblem, validate};
use crate::sdp::SolveInfo;
use crate::{LmiError, Uncertified};

/// The certified result of the synthesis.
#[derive(Debug, Clone, PartialEq)]
pub struct TerminalSet {
    /// Terminal weight `P = S⁻¹` (after any back-off).
    pub p: DMatrix<f64>,
    /// Local gain `H = Y S⁻¹`: `v = H δ`.
    pub h: DMatrix<f64>,
    /// `S = P⁻¹`: `Ω = {δ : δᵀ P δ <= 1} = {S^{1/2} u : |u| <= 1}`.
    pub s: DMatrix<f64>,
    /// What the synthesis found and checked.
    pub diagnostics: Diagnostics,
}

/// Diagnostics of a synthesis.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostics {
    /// Clarabel's status at the end of each solve, distinct ones only, in
    /// the order of the blocks (one when the SDP was solved whole); empty
    /// for a set certified by [`certify_terminal_set`](crate::certify_terminal_set).
    pub solver_statuses: Vec<SolverStatus>,
    /// Independent SDPs solved ([`synthesize`](crate::synthesize) splits the problem into the
    /// groups that nothing couples); 0 for a set certified by
    /// [`certify_terminal_set`](crate::certify_terminal_set).
    pub blocks: usize,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Wall time of the SDP solve, s.
    pub solve_time: f64,
    /// Eigenvalues of `(A+BH)ᵀP(A+BH) - P + Q + HᵀRH` (all <= 0 when certified).
    pub decrease_eigenvalues: Vec<f64>,
    /// Spectral radius of `A + BH`.
    pub spectral_radius: f64,
    /// Semi-axes of the ellipsoid Ω (square roots of the eigenvalues of `S`).
    pub semi_axes: Vec<f64>,
    /// Half-width of Ω along each coordinate, `sqrt(S_ii)`.
    pub half_widths: Vec<f64>,
    /// Largest `|v_j|` of the local law over Ω, `sqrt(H_j S H_jᵀ)`.
    pub max_input: Vec<f64>,
    /// Factor applied to the solver's `P` so that the inequalities hold
    /// exactly (1 when none was needed).
    pub back_off: f64,
}

/// Slack that the certificate allows: the largest eigenvalue of the decrease
/// matrix may be at most this times the largest eigenvalue of `P`.
pub const CERTIFICATE_TOLERANCE: f64 = 1e-9;
/// Largest back-off factor accepted before the result is declared uncertified.
pub const MAX_BACK_OFF: f64 = 1.01;

/// Certifies given terminal ingredients `(P, H)` for `problem` (from
/// another design, e.g. a Riccati solution, or a perturbed synthesis):
/// checks the decrease inequality and the input bound over
/// `Ω = {δᵀPδ <= 1}`, backing `P` off by the smallest factor in
/// `[1, MAX_BACK_OFF]` that makes both hold, exactly as [`synthesize`](crate::synthesize) does
/// with the SDP's answer.
///
/// # Errors
/// [`LmiError::InvalidParameter`] for matrices of the wrong size or with
/// non-finite entries, [`LmiError::Uncertified`] when no back-off within
/// [`MAX_BACK_OFF`] makes both inequalities hold.
pub fn certify_terminal_set(
    problem: &TerminalSetProblem,
    p: DMatrix<f64>,
    h: DMatrix<f64>,
) -> Result<TerminalSet, LmiError> {
    validate(problem)?;
    let (m, inputs) = (problem.a.nrows(), problem.b.ncols());
    if p.shape() != (m, m) || h.shape() != (inputs, m) || p.iter().chain(h.iter()).any(|v| !v.is_finite()) {
        return Err(LmiError::from(InvalidParameter::new(
            "P, H",
            p.nrows() as f64,
            "must be finite, P m x m and H p x m for the problem's m states and p inputs",
        )));
    }
    certify(problem, p, h, SolveInfo { statuses: Vec::new(), iterations: 0, time: 0.0, blocks: 0 })
}

/// Checks the decrease inequality and the input bound, backing `P` off by
/// the smallest factor >= 1 that makes both hold.
pub(crate) fn certify(
    problem: &TerminalSetProblem,
    p: DMatrix<f64>,
    h: DMatrix<f64>,
    info: SolveInfo,
) -> Result<TerminalSet, LmiError> {
    let acl = &problem.a + &problem.b * &h;
    let n_mat = acl.transpose() * &p * &acl - &p;
    let w = &problem.q + h.transpose() * &problem.r * &h;
    // Scaling P by c turns the decrease matrix into c N + W (affine in c,
    // so its largest eigenvalue is convex in c). Look for the smallest c in
    // [1, MAX_BACK_OFF] that makes it negative semidefinite exactly; where the
    // solver left a null direction of N with a positive W-component that no c
    // removes, accept the residual within the tolerance.
    let tolerance = CERTIFICATE_TOLERANCE * p.clone().symmetric_eigen().eigenvalues.max();
    let worst = |c: f64| {
        let d = &n_mat * c + &w;
        ((&d + d.transpose()) * 0.5).symmetric_eigen().eigenvalues.max()
    };
    let bisect = |target: f64| {
        let (mut lo, mut hi) = (1.0, MAX_BACK_OFF);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if worst(mid) <= target { hi = mid } else { lo = mid }
        }
        hi
    };
    let c_decrease = if worst(1.0) <= 0.0 {
        1.0
    } else if worst(MAX_BACK_OFF) <= 0.0 {
        bisect(0.0)
    } else if worst(MAX_BACK_OFF) <= tolerance {
        bisect(tolerance)
    } else {
        return Err(LmiError::Uncertified(Uncertified::Decrease { violation: worst(1.0), tolerance }));
    };
    let s = p.clone().try_inverse().ok_or(LmiError::Uncertified(Uncertified::Singular("P")))?;
    let c_input = (0..h.nrows())
        .map(|j| {
            let hj = h.row(j);
            (hj * &s * hj.transpose())[(0, 0)] / (problem.v_max[j] * problem.v_max[j])
        })
        .fold(0.0f64, f64::max);
    let back_off = c_decrease.max(c_input * (1.0 + CERTIFICATE_TOLERANCE)).max(1.0);
    if back_off.is_nan() || back_off > MAX_BACK_OFF {
        return Err(LmiError::Uncertified(Uncertified::BackOff { back_off, decrease: c_decrease, input: c_input }));
    }
    let p = p * back_off;
    let s = s / back_off;
    let decrease = acl.transpose() * &p * &acl - &p + &w;
    let decrease_eigenvalues = decrease.symmetric_eigen().eigenvalues.iter().copied().collect();
    let spectral_radius = acl.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max);
    let semi_axes = s.clone().symmetric_eigen().eigenvalues.iter().map(|e| e.max(0.0).sqrt()).collect();
    let half_widths = (0..s.nrows()).map(|i| s[(i, i)].sqrt()).collect();
    let max_input = (0..h.nrows())
        .map(|j| {
            let hj = h.row(j);
            (hj * &s * hj.transpose())[(0, 0)].sqrt()
        })
        .collect();
    Ok(TerminalSet {
        p,
        h,
        s,
        diagnostics: Diagnostics {
            solver_statuses: info.statuses,
            iterations: info.iterations,
            solve_time: info.time,
            blocks: info.blocks,
            decrease_eigenvalues,
            spectral_radius,
            semi_axes,
            half_widths,
            max_input,
            back_off,
        },
    })
}
