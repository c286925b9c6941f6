//! The UR5 and the Panda (fingers locked) loaded from their URDF files
//! against reference values computed by an independent rigid-body library
//! (Pinocchio 4.1.0; tests/data/README.md): M, C, G, C q' + G, RNEA, the tip
//! position, its Jacobian and J'q' at 10 states each.

use std::path::PathBuf;

use cesmpc_model::{Dynamics, Kinematics, SerialChain, Vector};
use cesmpc_urdf::read_chain;
use serde_json::Value;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

fn vector<const N: usize>(v: &Value) -> Vector<N> {
    Vector::<N>::from_iterator(v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
}

fn rows<const R: usize, const C: usize>(v: &Value) -> nalgebra::SMatrix<f64, R, C> {
    let rows = v.as_array().unwrap();
    nalgebra::SMatrix::<f64, R, C>::from_fn(|r, c| rows[r][c].as_f64().unwrap())
}

/// Largest difference relative to `1 + |reference|`.
fn close<const R: usize, const C: usize>(
    what: &str,
    k: usize,
    ours: &nalgebra::SMatrix<f64, R, C>,
    reference: &nalgebra::SMatrix<f64, R, C>,
    tolerance: f64,
) {
    let error = (ours - reference).amax() / (1.0 + reference.amax());
    assert!(error < tolerance, "state {k}: {what} differs by {error:e}\nours {ours}\nreference {reference}");
}

fn check<const N: usize>(urdf: &str, json: &str, base: &str, tip: &str) {
    let chain = read_chain(&data(urdf), base, tip).unwrap();
    assert_eq!(chain.joint_names.len(), N);
    let model = SerialChain::<N>::new(&chain.description).unwrap();
    let reference: Value = serde_json::from_str(&std::fs::read_to_string(data(json)).unwrap()).unwrap();
    for (k, s) in reference["states"].as_array().unwrap().iter().enumerate() {
        let (q, qd, qdd) = (vector::<N>(&s["q"]), vector::<N>(&s["qd"]), vector::<N>(&s["qdd"]));
        let tol = 1e-12;
        close("M", k, &model.mass_matrix(&q), &rows::<N, N>(&s["M"]), tol);
        close("C", k, &model.coriolis_matrix(&q, &qd), &rows::<N, N>(&s["C"]), tol);
        close("G", k, &model.gravity(&q), &vector::<N>(&s["g"]), tol);
        close("C q' + G", k, &model.bias_torque(&q, &qd), &vector::<N>(&s["nle"]), tol);
        close("RNEA", k, &model.rnea(&q, &qd, &qdd), &vector::<N>(&s["tau_rnea"]), tol);
        close("p", k, &model.position(&q), &vector::<3>(&s["p"]), tol);
        close("J", k, &model.jacobian(&q), &rows::<3, N>(&s["J_pos"]), tol);
        close("J'q'", k, &model.jacobian_dot_qd(&q, &qd), &vector::<3>(&s["Jdot_qd"]), tol);
    }
}

#[test]
fn ur5_matches_the_reference_values() {
    check::<6>("ur5_robot.urdf", "ur5-pinocchio.json", "world", "tool0");
}

#[test]
fn panda_with_locked_fingers_matches_the_reference_values() {
    check::<7>("panda.urdf", "panda-pinocchio.json", "panda_link0", "panda_hand_tcp");
}
