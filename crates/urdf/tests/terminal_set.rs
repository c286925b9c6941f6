//! The terminal ingredients of the dual mode for six- and seven-joint arms
//! from URDF: the proved acceleration bound holds at every corner of the
//! operating region and inside it, and the UR5's terminal set is
//! synthesised joint by joint and certified.

use cesmpc_blas as _;
use std::path::PathBuf;

use cesmpc_lmi::{OperatingRegion, TerminalDesign, TerminalMethod, terminal_ingredients, v_max_from_torque_limits};
use cesmpc_model::{Dynamics, SerialChain, Vector};

fn chain<const N: usize>(file: &str, base: &str, tip: &str) -> (SerialChain<N>, Vector<N>) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(file);
    let chain = cesmpc_urdf::read_chain(&path, base, tip).unwrap();
    (SerialChain::<N>::new(&chain.description).unwrap(), Vector::<N>::from_column_slice(&chain.torque_limits))
}

/// Reference samples of a smooth joint motion around `rest`: each joint
/// swings 0.3 rad at its own frequency.
fn samples<const N: usize>(rest: [f64; N], count: usize) -> Vec<(Vector<N>, Vector<N>, Vector<N>)> {
    (0..count)
        .map(|k| {
            let t = 0.01 * k as f64;
            let w = |j: usize| 1.0 + 0.4 * j as f64;
            (
                Vector::<N>::from_fn(|j, _| rest[j] + 0.3 * (w(j) * t).sin()),
                Vector::<N>::from_fn(|j, _| 0.3 * w(j) * (w(j) * t).cos()),
                Vector::<N>::from_fn(|j, _| -0.3 * w(j) * w(j) * (w(j) * t).sin()),
            )
        })
        .collect()
}

/// The acceleration bound `min (limit_j - |τ_j|) / Σ_k |M_jk|` at given
/// states around every sample: the largest `v_max` those states allow.
fn bound_at<const N: usize>(
    model: &SerialChain<N>,
    region: &OperatingRegion<N>,
    limit: &Vector<N>,
    states: impl Fn(usize) -> Option<(Vector<N>, Vector<N>)>,
) -> f64 {
    let mut alpha = f64::INFINITY;
    for (q, qd, qdd) in &region.samples {
        for (dq, dqd) in (0..).map_while(&states) {
            let (qc, vc) = (q + dq * region.position_margin, qd + dqd * region.velocity_margin);
            let m = model.mass_matrix(&qc);
            let tau = m * qdd + model.coriolis_matrix(&qc, &vc) * vc + model.gravity(&qc);
            for j in 0..N {
                let gain: f64 = m.row(j).iter().map(|x| x.abs()).sum();
                alpha = alpha.min((limit[j] - tau[j].abs()) / gain);
            }
        }
    }
    alpha
}

/// The proved bound against the states a sampler would visit on the region
/// `|Δq| <= δ`, `|Δq'| <= ε` around every sample: the `2^(2N)` corners of
/// the box inscribed in it (every sign pattern, each coordinate `δ/√N`) and
/// 64 random points of its boundary must allow at least the proved
/// `v_max`, and the proof must not give away more than the stated fraction
/// of the bound over those corners.
fn check_proved_bound<const N: usize>(model: &SerialChain<N>, limit: &Vector<N>, rest: [f64; N], kept: f64) {
    let region =
        OperatingRegion { samples: samples(rest, 40), position_margin: 0.1, velocity_margin: 1.0, safety: 1.0 };
    let proved = v_max_from_torque_limits(model, &region, limit).unwrap()[0];
    let diagonal = 1.0 / (N as f64).sqrt();
    let sign = |bits: usize, i: usize| if bits >> i & 1 == 1 { diagonal } else { -diagonal };
    let corner = |bits: usize| {
        (bits < 1 << (2 * N))
            .then(|| (Vector::<N>::from_fn(|i, _| sign(bits, i)), Vector::<N>::from_fn(|i, _| sign(bits, N + i))))
    };
    let mut rng = 0x2545_f491_4f6c_dd1d_u64;
    let mut uniform = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut direction = || Vector::<N>::from_fn(|_, _| uniform()).normalize();
    let boundary: Vec<_> = (0..64).map(|_| (direction(), direction())).collect();
    let corners = bound_at(model, &region, limit, corner);
    let on_boundary = bound_at(model, &region, limit, |k| boundary.get(k).copied());
    eprintln!("N = {N}: proved {proved:.4} rad/s², inscribed corners {corners:.4}, boundary points {on_boundary:.4}");
    assert!(proved <= corners && proved <= on_boundary, "the proved bound {proved} exceeds a visited state's");
    assert!(proved >= kept * corners, "the proof keeps {:.3} of the corners' bound, below {kept}", proved / corners);
}

#[test]
fn the_proved_bound_of_the_ur5_and_the_panda_holds_at_the_corners_and_on_the_boundary() {
    let (ur5, ur5_limit) = chain::<6>("ur5_robot.urdf", "world", "tool0");
    check_proved_bound(&ur5, &ur5_limit, [0.0, -1.2, 1.6, -0.4, 1.57, 0.0], 0.5);
    let (panda, panda_limit) = chain::<7>("panda.urdf", "panda_link0", "panda_hand_tcp");
    // This posture needs about 80 of joint 2's 87 N m: the few newton metres
    // the proof overestimates take most of the room (measured: it keeps
    // 0.077 of the corners' bound, the UR5 0.80).
    check_proved_bound(&panda, &panda_limit, [0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8], 0.05);
}

#[test]
fn the_ur5_terminal_set_is_synthesised_joint_by_joint_and_certified() {
    let (ur5, limit) = chain::<6>("ur5_robot.urdf", "world", "tool0");
    let reference = samples([0.0, -1.2, 1.6, -0.4, 1.57, 0.0], 200);
    let design = TerminalDesign {
        period: 0.002,
        q1: Vector::<6>::repeat(10.0),
        q2: Vector::<6>::zeros(),
        torque_limit: limit,
        reference: &reference,
        method: TerminalMethod::MaxVolume,
    };
    let set = terminal_ingredients(&ur5, &design).unwrap();
    let d = &set.diagnostics;
    eprintln!("{d:?}");
    assert_eq!(d.blocks, 6);
    let p_max = set.p.clone().symmetric_eigen().eigenvalues.max();
    assert!(d.decrease_eigenvalues.iter().all(|&e| e <= 1e-9 * p_max), "{d:?}");
    assert!(d.spectral_radius < 1.0 && d.back_off <= cesmpc_lmi::MAX_BACK_OFF, "{d:?}");
    // Joints with the same weights and the same (uniform) v_max get the same block.
    for j in 1..6 {
        for (a, b) in [(0, 0), (0, 6), (6, 6)] {
            let (x, y) = (set.p[(a, b)], set.p[(a + j, b + j)]);
            assert!((x - y).abs() <= 1e-5 * x.abs().max(1.0), "joint {j}: {x} vs {y}");
        }
    }
}
