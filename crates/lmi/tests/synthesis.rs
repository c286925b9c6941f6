//! The terminal-set SDP: the vectorisation helper, the reference values of
//! ERRATA 14, and the certificates the proof needs.

use approx::assert_relative_eq;
use cesmpc_lmi::{AffineSymmetric, TerminalSetProblem, smat, svec, svec_index, synthesize};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;

#[test]
fn svec_is_clarabels_upper_triangle_with_sqrt2_and_preserves_the_inner_product() {
    let order: Vec<usize> =
        [(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)].iter().map(|&(i, j)| svec_index(i, j)).collect();
    assert_eq!(order, [0, 1, 2, 3, 4, 5]);
    assert_eq!(svec_index(2, 0), svec_index(0, 2));
    let a = DMatrix::from_row_slice(3, 3, &[2.0, 1.0, -3.0, 1.0, 4.0, 0.5, -3.0, 0.5, 1.0]);
    let b = DMatrix::from_row_slice(3, 3, &[1.0, -2.0, 0.0, -2.0, 3.0, 1.5, 0.0, 1.5, -1.0]);
    assert_relative_eq!(smat(&svec(&a), 3), a, epsilon = 1e-15);
    let dot: f64 = svec(&a).iter().zip(svec(&b)).map(|(x, y)| x * y).sum();
    assert_relative_eq!(dot, (&a * &b).trace(), epsilon = 1e-12);
    assert_relative_eq!(svec(&a)[1], std::f64::consts::SQRT_2);
    let mut m = AffineSymmetric::new(3);
    m.add_constant(1, 1, 2.0);
    m.add_term(0, 2, 0, 3.0);
    m.add_term(2, 0, 1, -1.0);
    m.add_term(1, 2, 1, 0.0);
    m.add_constant(2, 1, 0.25);
    let expected =
        DMatrix::from_row_slice(3, 3, &[0.0, 0.0, 3.0 * 0.5 - 4.0, 0.0, 2.0, 0.25, 3.0 * 0.5 - 4.0, 0.25, 0.0]);
    assert_relative_eq!(m.evaluate(&[0.5, 4.0]), expected, epsilon = 1e-15);
    // Clarabel's rows: `s = b - A x` is `svec(M(x))`.
    let (mut a, mut b) = (Vec::new(), Vec::new());
    m.append_to(&mut a, &mut b, 2);
    let s: Vec<f64> = a.iter().zip(&b).map(|(row, b)| b - row[0] * 0.5 - row[1] * 4.0).collect();
    assert_relative_eq!(DVector::from_vec(s), DVector::from_vec(svec(&expected)), epsilon = 1e-15);
}

/// ERRATA 14: Q = diag(10 I, 0), R = 0, T = 2 ms, v_max = 50 rad/s²: per
/// joint P = [[215.8, 4.42], [4.42, 0.200]], H = [-553.2, -22.20], spectral
/// radius 0.978, position half-width 0.092 rad (log det objective).
#[test]
fn reproduces_the_reference_values_of_errata_14() {
    let problem =
        TerminalSetProblem::double_integrator(0.002, &[10.0, 10.0], &[0.0, 0.0], &[0.0, 0.0], &[50.0, 50.0]).unwrap();
    let set = synthesize(&problem).unwrap();
    let d = &set.diagnostics;
    eprintln!("P = {}\nH = {}\n{d:?}", set.p, set.h);
    // Each printed value must be matched to half a unit of its last printed
    // digit (0.200 is printed to 2.5e-3 relative; the others to <= 1.1e-3).
    let printed = |value: f64, reference: f64, unit: f64| {
        assert!((value - reference).abs() <= 0.5 * unit, "{value} vs printed {reference}");
    };
    for j in 0..2 {
        let (q, v) = (j, 2 + j);
        printed(set.p[(q, q)], 215.8, 0.1);
        printed(set.p[(q, v)], 4.42, 0.01);
        printed(set.p[(v, v)], 0.200, 0.001);
        printed(set.h[(j, q)], -553.2, 0.1);
        printed(set.h[(j, v)], -22.20, 0.01);
        printed(d.half_widths[q], 0.092, 0.001);
        // Joints decouple.
        assert!(set.p[(q, 1 - q)].abs() < 1e-6 * set.p[(q, q)]);
    }
    printed(d.spectral_radius, 0.978, 0.001);
    assert!(d.decrease_eigenvalues.iter().all(|&e| e <= 1e-9 * set.p.max()), "{:?}", d.decrease_eigenvalues);
    assert!(d.max_input.iter().all(|&v| v <= 50.0 * (1.0 + 1e-9)));
    assert!(d.back_off >= 1.0 && d.back_off < 1.0 + 1e-6, "back-off {}", d.back_off);
}

/// The input weight `R` enters the SDP through its factor's rows: with the
/// joints coupled by `Q` (one block, two inputs, both rows of `R`'s factor
/// used) the solver's answer satisfies the decrease inequality with `HᵀRH`
/// as it is certified, so the certificate backs `P` off by no more than
/// the solver's accuracy. `R`'s rows misplaced in the SDP leave a
/// violation of 0.05 or an infeasible SDP. (With `R` 0.5 and 0.3 instead,
/// the coupled SDP ends `AlmostSolved` with a violation of 0.69 that no
/// back-off removes: an error, never a silent set; the decoupled joints of
/// the double integrator are solved block by block and certify.)
#[test]
fn an_input_weight_is_in_the_sdp_as_it_is_certified() {
    let mut problem =
        TerminalSetProblem::double_integrator(0.002, &[10.0, 4.0], &[1e-3, 1e-3], &[1e-4, 2e-4], &[30.0, 60.0])
            .unwrap();
    problem.q[(0, 1)] = 1.0;
    problem.q[(1, 0)] = 1.0;
    let set = synthesize(&problem).unwrap();
    let d = &set.diagnostics;
    assert_eq!(d.blocks, 1, "{d:?}");
    assert!(d.back_off >= 1.0 && d.back_off < 1.0 + 1e-6, "back-off {}", d.back_off);
}

/// A case found by the property test below: joints with v_max 26.5 and 182
/// make the first pass (the problem's own scaling) stall with Clarabel's
/// `InsufficientProgress`. Its iterate still gives the rescaling of the
/// second pass, which solves, and the set is certified.
#[test]
fn a_stalled_first_pass_still_gives_a_certified_set() {
    let problem = TerminalSetProblem::double_integrator(
        0.00774497260105843,
        &[28.959228672507088, 8.974685529864466],
        &[0.8757291780612511, 0.0841611511784818],
        &[3.7267961233663745e-5, 8.575836498926337e-5],
        &[26.510994418861753, 182.2909800530688],
    )
    .unwrap();
    let set = synthesize(&problem).unwrap();
    let d = &set.diagnostics;
    let p_max = set.p.clone().symmetric_eigen().eigenvalues.max();
    assert!(d.decrease_eigenvalues.iter().all(|&e| e <= 1e-9 * p_max), "{d:?}");
    assert!(d.max_input.iter().zip(problem.v_max.iter()).all(|(u, v)| *u <= v * (1.0 + 1e-9)), "{d:?}");
    assert!(d.spectral_radius < 1.0 && d.back_off < 1.01, "{d:?}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]

    /// For random sane (T, Q, R, v_max) the certified set satisfies the
    /// decrease inequality (to 1e-9 of the largest eigenvalue of P), P > 0,
    /// and the input bound over Ω.
    #[test]
    fn synthesis_is_certified_for_random_problems(
        t in 1e-3..1e-2f64, q1 in (1.0..100.0f64, 1.0..100.0f64), q2 in (0.0..1.0f64, 0.0..1.0f64),
        r in (0.0..1e-4f64, 0.0..1e-4f64), v_max in (5.0..200.0f64, 5.0..200.0f64),
    ) {
        let problem = TerminalSetProblem::double_integrator(t, &[q1.0, q1.1], &[q2.0, q2.1], &[r.0, r.1], &[v_max.0, v_max.1]).unwrap();
        let set = synthesize(&problem).unwrap();
        let p_eig = set.p.clone().symmetric_eigen().eigenvalues;
        prop_assert!(p_eig.min() > 0.0);
        let acl = &problem.a + &problem.b * &set.h;
        let d = acl.transpose() * &set.p * &acl - &set.p + &problem.q + set.h.transpose() * &problem.r * &set.h;
        prop_assert!(d.symmetric_eigen().eigenvalues.max() <= 1e-9 * p_eig.max(), "{:?}", set.diagnostics);
        for j in 0..2 {
            let hj = set.h.row(j);
            let worst = (hj * &set.s * hj.transpose())[(0, 0)].sqrt();
            prop_assert!(worst <= problem.v_max[j] * (1.0 + 1e-12), "{worst} > {}", problem.v_max[j]);
        }
        prop_assert!(set.diagnostics.spectral_radius < 1.0);
    }
}

fn reference_set() -> &'static (TerminalSetProblem, cesmpc_lmi::TerminalSet) {
    static SET: std::sync::OnceLock<(TerminalSetProblem, cesmpc_lmi::TerminalSet)> = std::sync::OnceLock::new();
    SET.get_or_init(|| {
        let problem =
            TerminalSetProblem::double_integrator(0.002, &[10.0, 10.0], &[0.0, 0.0], &[0.0, 0.0], &[50.0, 50.0])
                .unwrap();
        let set = synthesize(&problem).unwrap();
        (problem, set)
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// From δ0 inside or on the boundary of Ω, the linear closed loop keeps
    /// V = δᵀPδ non-increasing, decreasing by at least δᵀQδ per step (to
    /// 1e-9 relative), and the local law within |v| <= v_max.
    #[test]
    fn closed_loop_from_inside_omega_decreases_v_and_respects_the_bound(
        u in proptest::collection::vec(-1.0..1.0f64, 4), on_boundary in any::<bool>(), radius in 0.0..1.0f64,
    ) {
        let (problem, set) = reference_set();
        let u = DVector::from_vec(u);
        let u = if u.norm() > 0.0 { &u / u.norm() * if on_boundary { 1.0 } else { radius } } else { u };
        let root = set.s.clone().cholesky().unwrap().l();
        let mut delta = root * u;
        let acl = &problem.a + &problem.b * &set.h;
        let p_max = set.p.max();
        for _ in 0..300 {
            let v_now = (delta.transpose() * &set.p * &delta)[(0, 0)];
            prop_assert!(v_now <= 1.0 + 1e-9);
            let input = &set.h * &delta;
            for j in 0..2 {
                prop_assert!(input[j].abs() <= problem.v_max[j] * (1.0 + 1e-9), "v = {}", input[j]);
            }
            let next = &acl * &delta;
            let v_next = (next.transpose() * &set.p * &next)[(0, 0)];
            let stage = (delta.transpose() * &problem.q * &delta)[(0, 0)];
            prop_assert!(v_next <= v_now - stage + 1e-9 * p_max * delta.norm_squared(), "{v_next} vs {v_now} - {stage}");
            delta = next;
        }
    }
}

/// A 6-joint and a 7-joint arm (the UR5's and the Panda's size; the whole
/// 12 x 12 SDP fails there with Clarabel's NumericalError) are solved joint
/// by joint and certified, and each joint's block is the two-joint
/// problem's block for the same data, to the solver's tolerance (the
/// two solves start from different scalings).
#[test]
fn six_and_seven_joints_are_solved_joint_by_joint_and_certified() {
    for n in [6usize, 7] {
        let q1: Vec<f64> = (0..n).map(|j| 10.0 + 5.0 * j as f64).collect();
        let v_max: Vec<f64> = (0..n).map(|j| 20.0 + 30.0 * j as f64).collect();
        let problem = TerminalSetProblem::double_integrator(0.002, &q1, &vec![0.0; n], &vec![0.0; n], &v_max).unwrap();
        let set = synthesize(&problem).unwrap();
        let d = &set.diagnostics;
        assert_eq!(d.blocks, n, "{d:?}");
        let p_max = set.p.clone().symmetric_eigen().eigenvalues.max();
        assert!(d.decrease_eigenvalues.iter().all(|&e| e <= 1e-9 * p_max), "{d:?}");
        assert!(d.max_input.iter().zip(&v_max).all(|(u, v)| *u <= v * (1.0 + 1e-9)), "{d:?}");
        assert!(d.spectral_radius < 1.0 && d.back_off < 1.01, "{d:?}");
        for j in [0, n - 1] {
            let pair =
                TerminalSetProblem::double_integrator(0.002, &[q1[j], 1.0], &[0.0; 2], &[0.0; 2], &[v_max[j], 5.0])
                    .unwrap();
            let two = synthesize(&pair).unwrap();
            for (a, b) in [(j, 0), (n + j, 2)] {
                for (c, e) in [(j, 0), (n + j, 2)] {
                    assert_relative_eq!(set.p[(a, c)], two.p[(b, e)], max_relative = 1e-5);
                }
            }
        }
    }
}

/// A synthesis split joint by joint reports every block it solved: its
/// iterations are about the sum of the one-joint problems' (each block is
/// that problem up to rounding, which moves a solve by a few iterations),
/// a block repeated is solved once, and the solve time adds up to a
/// positive time.
#[test]
fn a_split_synthesis_reports_the_sum_of_its_blocks_solves() {
    let one = |q1: f64, v_max: f64| {
        synthesize(&TerminalSetProblem::double_integrator(0.002, &[q1], &[0.0], &[0.0], &[v_max]).unwrap())
            .unwrap()
            .diagnostics
    };
    let (q1, v_max) = ([10.0, 25.0, 40.0], [20.0, 50.0, 80.0]);
    let whole = synthesize(&TerminalSetProblem::double_integrator(0.002, &q1, &[0.0; 3], &[0.0; 3], &v_max).unwrap())
        .unwrap()
        .diagnostics;
    let parts: Vec<_> = (0..3).map(|j| one(q1[j], v_max[j])).collect();
    assert_eq!(whole.blocks, 3, "{whole:?}");
    let weighted_inputs =
        synthesize(&TerminalSetProblem::double_integrator(0.002, &q1, &[0.0; 3], &[1e-3; 3], &v_max).unwrap()).unwrap();
    assert_eq!(weighted_inputs.diagnostics.blocks, 3, "an input weight couples nothing: {weighted_inputs:?}");
    let sum: u32 = parts.iter().map(|d| d.iterations).sum();
    assert!(whole.iterations.abs_diff(sum) * 10 <= sum, "{} iterations, the blocks alone {sum}", whole.iterations);
    assert!(whole.solve_time > 0.0 && parts.iter().all(|d| d.solve_time > 0.0), "{whole:?}");
    let same = synthesize(
        &TerminalSetProblem::double_integrator(0.002, &[10.0; 3], &[0.0; 3], &[0.0; 3], &[20.0; 3]).unwrap(),
    )
    .unwrap()
    .diagnostics;
    let alone = parts[0].iterations;
    assert!(same.iterations.abs_diff(alone) * 10 <= alone, "three equal blocks are solved once: {same:?}");
}

/// `A = [[I, T I], [0, I]]`, `B̄ = [T²/2 I; T I]`, `Q = diag(q1, q2)`,
/// `R = diag(r)`, and the scaling to `T = 1` and a largest position weight
/// of 1, entry by entry for two joints.
#[test]
fn the_double_integrator_is_its_closed_form() {
    let t = 0.002;
    let p = TerminalSetProblem::double_integrator(t, &[10.0, 4.0], &[1e-6, 2e-4], &[0.5, 0.0], &[30.0, 60.0]).unwrap();
    let a =
        DMatrix::from_row_slice(4, 4, &[1.0, 0.0, t, 0.0, 0.0, 1.0, 0.0, t, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    let h = 0.5 * t * t;
    let b = DMatrix::from_row_slice(4, 2, &[h, 0.0, 0.0, h, t, 0.0, 0.0, t]);
    assert_eq!((p.a, p.b), (a, b));
    assert_eq!(p.q, DMatrix::from_diagonal(&DVector::from_row_slice(&[10.0, 4.0, 1e-6, 2e-4])));
    assert_eq!(p.r, DMatrix::from_diagonal(&DVector::from_row_slice(&[0.5, 0.0])));
    assert_eq!(p.v_max.as_slice(), [30.0, 60.0]);
    // The largest of q1 and q2 / T² is 2e-4 / 4e-6 = 50.
    let position = 1.0 / 50f64.sqrt();
    for (got, want) in p.state_scale.iter().zip([position, position, position / t, position / t]) {
        assert_relative_eq!(*got, want, max_relative = 1e-15);
    }
    for got in &p.input_scale {
        assert_relative_eq!(*got, position / (t * t), max_relative = 1e-15);
    }
}

/// Every bad input is refused naming it, at each edge of its rule, by the
/// constructor and by the synthesis' check of a problem built by hand.
#[test]
fn bad_problems_are_refused_naming_the_part() {
    let refused = |e: Result<TerminalSetProblem, cesmpc_lmi::LmiError>, name: &str| {
        let m = e.unwrap_err().to_string();
        assert!(m.contains(name), "{name}: {m}");
    };
    let ok = [1.0, 2.0];
    let di =
        |t: f64, q1: &[f64], q2: &[f64], r: &[f64], v: &[f64]| TerminalSetProblem::double_integrator(t, q1, q2, r, v);
    for t in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        refused(di(t, &ok, &ok, &ok, &ok), "period");
    }
    refused(di(0.002, &[], &[], &[], &[]), "weights");
    refused(di(0.002, &ok, &[1.0], &ok, &ok), "weights");
    refused(di(0.002, &ok, &ok, &[1.0], &ok), "weights");
    refused(di(0.002, &ok, &ok, &ok, &[1.0]), "weights");
    refused(di(0.002, &[-1.0, 1.0], &ok, &ok, &ok), "q1");
    refused(di(0.002, &ok, &[1.0, f64::INFINITY], &ok, &ok), "q2");
    refused(di(0.002, &ok, &ok, &[f64::NAN, 1.0], &ok), "r");
    for v in [0.0, -1.0, f64::NAN] {
        refused(di(0.002, &ok, &ok, &ok, &[1.0, v]), "v_max");
    }
    assert!(di(0.002, &[0.0, 1.0], &[0.0; 2], &[0.0; 2], &ok).is_ok(), "zero weights are allowed");

    let good = di(0.002, &[10.0], &[0.0], &[0.0], &[50.0]).unwrap();
    assert!(synthesize(&good).is_ok());
    let check = |change: &dyn Fn(&mut TerminalSetProblem), name: &str| {
        let mut p = good.clone();
        change(&mut p);
        let m = synthesize(&p).unwrap_err().to_string();
        assert!(m.contains(name), "{name}: {m}");
    };
    check(&|p| p.a = DMatrix::identity(2, 3), "dimensions");
    check(&|p| p.b = DMatrix::zeros(3, 1), "dimensions");
    check(&|p| p.q = DMatrix::identity(3, 3), "dimensions");
    check(&|p| p.r = DMatrix::identity(2, 2), "dimensions");
    check(&|p| p.v_max = DVector::from_element(2, 1.0), "dimensions");
    check(&|p| p.state_scale = DVector::from_element(3, 1.0), "dimensions");
    check(&|p| p.input_scale = DVector::from_element(2, 1.0), "dimensions");
    check(&|p| p.a[(0, 1)] = f64::NAN, "finite");
    check(&|p| p.b[(0, 0)] = f64::INFINITY, "finite");
    check(&|p| p.q[(1, 1)] = f64::NAN, "finite");
    check(&|p| p.r[(0, 0)] = f64::NAN, "finite");
    check(&|p| p.v_max[0] = 0.0, "v_max");
    check(&|p| p.state_scale[1] = -1.0, "state_scale");
    check(&|p| p.input_scale[0] = f64::NAN, "input_scale");
}
