//! The terminal ingredients of the dual mode for six- and seven-joint arms
//! from URDF: the acceleration bound that samples corners above five joints
//! stays within its safety factor of the bound over every corner, and the
//! UR5's terminal set is synthesised joint by joint and certified.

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

/// The bound of `v_max_from_torque_limits` recomputed over every one of the
/// `2^(2N)` corners, before the safety factor.
fn every_corner<const N: usize>(model: &SerialChain<N>, region: &OperatingRegion<N>, limit: &Vector<N>) -> f64 {
    let mut alpha = f64::INFINITY;
    for (q, qd, qdd) in &region.samples {
        for bits in 0..1u64 << (2 * N) {
            let s = |i: usize| if bits >> i & 1 == 1 { 1.0 } else { -1.0 };
            let qc = Vector::<N>::from_fn(|i, _| q[i] + s(i) * region.position_margin);
            let vc = Vector::<N>::from_fn(|i, _| qd[i] + s(N + i) * region.velocity_margin);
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

fn check_sampled_bound<const N: usize>(model: &SerialChain<N>, limit: &Vector<N>, rest: [f64; N]) {
    let region =
        OperatingRegion { samples: samples(rest, 40), position_margin: 0.1, velocity_margin: 1.0, safety: 0.9 };
    let sampled = v_max_from_torque_limits(model, &region, limit).unwrap()[0];
    let exact = every_corner(model, &region, limit);
    eprintln!(
        "N = {N}: sampled corners {:.4} rad/s² (before safety {:.4}), every corner {exact:.4}",
        sampled,
        sampled / 0.9
    );
    // Fewer corners can only raise the minimum; the safety factor must cover it.
    assert!(sampled / 0.9 >= exact * (1.0 - 1e-12), "the sampled bound is below the exact one");
    assert!(
        sampled <= exact,
        "sampled {sampled} > every-corner {exact}: the safety factor does not cover the sampling"
    );
}

#[test]
fn the_sampled_corner_bound_of_the_ur5_and_the_panda_is_covered_by_the_safety_factor() {
    let (ur5, ur5_limit) = chain::<6>("ur5_robot.urdf", "world", "tool0");
    check_sampled_bound(&ur5, &ur5_limit, [0.0, -1.2, 1.6, -0.4, 1.57, 0.0]);
    let (panda, panda_limit) = chain::<7>("panda.urdf", "panda_link0", "panda_hand_tcp");
    check_sampled_bound(&panda, &panda_limit, [0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8]);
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
