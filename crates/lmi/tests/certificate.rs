//! The certificate's back-off path: a perturbed `P` that violates the
//! decrease inequality is backed off until it holds, one that needs more
//! than `MAX_BACK_OFF` is refused, and every returned set satisfies both
//! inequalities by an independent check.

use cesmpc_lmi::{
    CERTIFICATE_TOLERANCE, LmiError, TerminalSet, TerminalSetProblem, Uncertified, certify_terminal_set, synthesize,
};
use nalgebra::DMatrix;

/// The paper's setting: T = 2 ms, Q1 = 10, Q2 = 0, R = 0, v_max = 26.5 rad/s².
fn problem() -> TerminalSetProblem {
    TerminalSetProblem::double_integrator(0.002, &[10.0, 10.0], &[0.0, 0.0], &[0.0, 0.0], &[26.5, 26.5]).unwrap()
}

/// Largest eigenvalue of the decrease matrix `A_clᵀ P A_cl - P + Q + Hᵀ R H`,
/// relative to the largest eigenvalue of `P` (computed here, not by the crate).
fn decrease(problem: &TerminalSetProblem, p: &DMatrix<f64>, h: &DMatrix<f64>) -> f64 {
    let acl = &problem.a + &problem.b * h;
    let d = acl.transpose() * p * &acl - p + &problem.q + h.transpose() * &problem.r * h;
    let d = (&d + d.transpose()) * 0.5;
    d.symmetric_eigen().eigenvalues.max() / p.clone().symmetric_eigen().eigenvalues.max()
}

/// Largest `max over Ω of |v_j| / v_max_j = sqrt(h_j P⁻¹ h_jᵀ) / v_max_j`.
fn input_ratio(problem: &TerminalSetProblem, p: &DMatrix<f64>, h: &DMatrix<f64>) -> f64 {
    let s = p.clone().try_inverse().unwrap();
    (0..h.nrows()).map(|j| (h.row(j) * &s * h.row(j).transpose())[(0, 0)].sqrt() / problem.v_max[j]).fold(0.0, f64::max)
}

fn assert_certified(problem: &TerminalSetProblem, set: &TerminalSet) {
    let d = decrease(problem, &set.p, &set.h);
    assert!(d <= CERTIFICATE_TOLERANCE, "decrease inequality violated: {d:e}");
    let u = input_ratio(problem, &set.p, &set.h);
    assert!(u <= 1.0 + 1e-12, "input bound violated: {u}");
}

#[test]
fn the_synthesis_is_certified_by_an_independent_check() {
    let problem = problem();
    assert_certified(&problem, &synthesize(&problem).unwrap());
}

/// The SDP's P scaled down by 0.3 % violates the decrease inequality (checked
/// here first) and the input bound; the certificate backs it off (by about
/// 1/0.997) until both hold.
#[test]
fn a_perturbed_p_is_backed_off_until_both_inequalities_hold() {
    let problem = problem();
    let set = synthesize(&problem).unwrap();
    let perturbed = &set.p * 0.997;
    assert!(decrease(&problem, &perturbed, &set.h) > 1e-6, "the perturbation must violate the decrease inequality");
    let backed = certify_terminal_set(&problem, perturbed.clone(), set.h.clone()).unwrap();
    let factor = backed.p[(0, 0)] / perturbed[(0, 0)];
    assert!(factor > 1.0 + 1e-4 && factor <= cesmpc_lmi::MAX_BACK_OFF, "back-off {factor}");
    assert_certified(&problem, &backed);
}

/// Certified against a 1 % larger v_max, the input bound of the perturbed P
/// holds with room, so only the decrease check can demand the back-off (a
/// certificate that skipped it would return a P that fails the inequality).
#[test]
fn the_decrease_inequality_alone_forces_a_back_off() {
    let set = synthesize(&problem()).unwrap();
    let roomy =
        TerminalSetProblem::double_integrator(0.002, &[10.0, 10.0], &[0.0, 0.0], &[0.0, 0.0], &[26.765, 26.765])
            .unwrap();
    let perturbed = &set.p * 0.997;
    assert!(input_ratio(&roomy, &perturbed, &set.h) < 0.995, "the input bound must hold with room");
    assert!(decrease(&roomy, &perturbed, &set.h) > 1e-6, "the decrease inequality must fail");
    let backed = certify_terminal_set(&roomy, perturbed.clone(), set.h.clone()).unwrap();
    assert!(backed.p[(0, 0)] / perturbed[(0, 0)] > 1.0 + 1e-4, "backed off");
    assert_certified(&roomy, &backed);
}

/// Scaled down by 5 %, P violates the decrease inequality by more than the
/// tolerance even at the largest back-off (`MAX_BACK_OFF`): refused.
#[test]
fn a_p_that_needs_more_than_the_largest_back_off_is_refused() {
    let problem = problem();
    let set = synthesize(&problem).unwrap();
    match certify_terminal_set(&problem, &set.p * 0.95, set.h.clone()) {
        Err(LmiError::Uncertified(Uncertified::Decrease { violation, tolerance })) => {
            assert!(violation > tolerance && tolerance > 0.0, "violation {violation}, tolerance {tolerance}");
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
    // A destabilising gain cannot be certified by any P.
    match certify_terminal_set(&problem, set.p.clone(), -&set.h) {
        Err(LmiError::Uncertified(_)) => {}
        other => panic!("expected a refusal, got {other:?}"),
    }
    assert!(certify_terminal_set(&problem, DMatrix::zeros(3, 3), set.h.clone()).is_err(), "wrong size");
}

/// The LQR design: certified (both inequalities by the independent check),
/// Ω the largest level set meeting v_max (the input bound is tight), and its
/// gain the unconstrained optimum of the weights: the infinite-horizon cost
/// `Σ δᵀQδ + vᵀRv` of the closed loop, by simulation, rises when the gain
/// is perturbed in any of several directions.
#[test]
fn the_lqr_design_is_certified_tight_and_optimal() {
    let problem = problem();
    let r = [1e-6, 1e-6];
    let set = cesmpc_lmi::lqr_terminal_set(&problem, &r).unwrap();
    assert_certified(&problem, &set);
    let ratio = input_ratio(&problem, &set.p, &set.h);
    assert!((ratio - 1.0).abs() < 1e-9, "Ω is the largest level set meeting v_max: ratio {ratio}");
    let rm = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&r));
    let cost = |h: &DMatrix<f64>, x0: &nalgebra::DVector<f64>| {
        let acl = &problem.a + &problem.b * h;
        let (mut x, mut total) = (x0.clone(), 0.0);
        for _ in 0..200_000 {
            let v = h * &x;
            total += (x.transpose() * &problem.q * &x)[(0, 0)] + (v.transpose() * &rm * &v)[(0, 0)];
            x = &acl * x;
        }
        total
    };
    let x0 = nalgebra::DVector::from_column_slice(&[0.01, -0.02, 0.1, 0.05]);
    let best = cost(&set.h, &x0);
    for (i, j) in [(0, 0), (0, 2), (1, 1), (1, 3), (0, 1)] {
        for sign in [-1.0, 1.0] {
            let mut h = set.h.clone();
            h[(i, j)] += sign * 1e-3 * set.h[(i, j)].abs().max(1.0);
            assert!(cost(&h, &x0) >= best * (1.0 - 1e-12), "perturbing H[{i},{j}] lowered the cost");
        }
    }
    assert!(cesmpc_lmi::lqr_terminal_set(&problem, &[0.0, 1e-6]).is_err(), "r must be > 0");
}
