//! Energy balance of the RK4 plant on URDF arms: with no torque the energy
//! `q'ᵀ M q' / 2 + V` of the UR5 and the Panda stays constant while they
//! fall under gravity; with a constant torque `τ` the energy grows by
//! exactly its work `τᵀ (q(t) - q(0))` (the closed form of `∫ τᵀ q' dt`).

use std::path::PathBuf;

use cesmpc_model::{Dynamics, Plant, PlantSettings, SerialChain, Vector};

fn model<const N: usize>(file: &str, base: &str, tip: &str) -> SerialChain<N> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(file);
    SerialChain::new(&cesmpc_urdf::read_chain(&path, base, tip).unwrap().description).unwrap()
}

fn energy<const N: usize>(m: &SerialChain<N>, q: &Vector<N>, qd: &Vector<N>) -> f64 {
    m.kinetic_energy(q, qd) + m.potential_energy(q)
}

/// The largest `|E(t) - E(0) - τᵀ(q(t) - q(0))|` over 1 s (500 steps of
/// 2 ms, 10 RK4 substeps), relative to the energy scale: the potential
/// swing `m_total g 1 m` plus the work done.
fn balance<const N: usize>(m: &SerialChain<N>, q0: Vector<N>, tau: Vector<N>) -> f64 {
    let settings =
        PlantSettings { sensors: Default::default(), ..PlantSettings::new(0.002, 10, Vector::<N>::repeat(1e3)) };
    let qd0 = Vector::<N>::from_fn(|i, _| 0.3 * (i as f64 - 2.0));
    let mut plant = Plant::new(m.clone(), settings, q0, qd0).unwrap();
    let e0 = energy(m, &q0, &qd0);
    let total_mass: f64 = m.joints().iter().map(|j| j.mass).sum();
    let mut worst: f64 = 0.0;
    let mut scale = total_mass * 9.81;
    for _ in 0..500 {
        plant.step(&tau).unwrap();
        let (q, qd) = plant.state();
        let work = tau.dot(&(q - q0));
        scale = scale.max(work.abs());
        worst = worst.max((energy(m, &q, &qd) - e0 - work).abs());
    }
    worst / scale
}

#[test]
fn the_plant_keeps_the_energy_balance_of_urdf_arms() {
    let ur5 = model::<6>("ur5_robot.urdf", "world", "tool0");
    let panda = model::<7>("panda.urdf", "panda_link0", "panda_hand_tcp");
    let q_ur5 = Vector::<6>::from([0.0, -1.2, 1.6, -0.4, 1.57, 0.0]);
    let q_panda = Vector::<7>::from([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8]);
    let cases = [
        ("UR5, no torque", balance(&ur5, q_ur5, Vector::zeros())),
        ("UR5, constant torque", balance(&ur5, q_ur5, Vector::from([5.0, -8.0, 3.0, 1.0, -0.5, 0.2]))),
        ("Panda, no torque", balance(&panda, q_panda, Vector::zeros())),
        ("Panda, constant torque", balance(&panda, q_panda, Vector::from([4.0, -6.0, 2.0, 3.0, -0.5, 0.3, 0.1]))),
    ];
    for (what, drift) in cases {
        eprintln!("{what}: relative energy-balance error {drift:.2e}");
        assert!(drift < 1e-8, "{what}: {drift}");
    }
}
