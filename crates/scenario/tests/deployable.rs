//! The deployable configurations meet their targets on both
//! shipped real-arm conditions (the paper's arm in the experiment-like
//! condition, the UR5 in `ur5-real`): a settled contour RMS of at most
//! 0.25 mm, a torque variation of at most twice CTC's on every joint, a
//! torque at its bound in at most 1 % of the steps after 0.5 s, and a
//! settled contour RMS below CTC's and the deployable MPC's. A change that
//! breaks the shipped configuration fails here, not only in the documents.

use std::path::Path;

use cesmpc_scenario::{Robot, Scenario, Setup, SetupVisitor};

/// Per controller: settled contour RMS (m), torque variation per joint
/// (N m), and the fraction of the steps after 0.5 s with a torque at its
/// bound on some joint.
type Outcome = (String, f64, Vec<f64>, f64);

struct Outcomes;

impl SetupVisitor for Outcomes {
    type Output = Vec<Outcome>;

    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) -> Self::Output {
        let limit = setup.plant_settings.torque_limit;
        setup
            .run_all()
            .unwrap()
            .into_iter()
            .map(|run| {
                let after: Vec<_> = run.log.rows.iter().filter(|r| r.t >= 0.5).collect();
                let at_bound = after
                    .iter()
                    .filter(|r| r.tau.iter().zip(limit.iter()).any(|(t, l)| t.abs() >= l * (1.0 - 1e-9)))
                    .count() as f64
                    / after.len() as f64;
                let m = &run.metrics;
                (run.name, m.contour_rms_settled, m.torque_variation.iter().copied().collect(), at_bound)
            })
            .collect()
    }
}

/// Runs the controllers `keep` of the scenario file `file`.
fn outcomes(file: &str, keep: &[&str]) -> Vec<Outcome> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(file);
    let scenario = Scenario::load(&path)
        .unwrap()
        .edited(|spec| spec.controller.0.retain(|(name, _)| keep.contains(&name.as_str())))
        .unwrap();
    scenario.build().unwrap().visit(Outcomes)
}

fn check(file: &str) {
    let runs = outcomes(file, &["ctc", "mpc-deployable", "ces-mpc-deployable"]);
    let find = |n: &str| runs.iter().find(|r| r.0 == n).unwrap_or_else(|| panic!("{file}: no {n}"));
    let (ces, ctc, mpc) = (find("ces-mpc-deployable"), find("ctc"), find("mpc-deployable"));
    assert!(ces.1 <= 0.25e-3, "{file}: settled contour RMS {:.3} mm", ces.1 * 1e3);
    for (j, (v, c)) in ces.2.iter().zip(&ctc.2).enumerate() {
        assert!(*v <= 2.0 * c, "{file}: joint {} torque variation {v:.1} against CTC's {c:.1} N m", j + 1);
    }
    assert!(ces.3 <= 0.01, "{file}: at a bound in {:.1} % of the steps after 0.5 s", ces.3 * 100.0);
    assert!(ces.1 < ctc.1 && ces.1 < mpc.1, "{file}: {:e} vs CTC {:e}, MPC {:e} m", ces.1, ctc.1, mpc.1);
}

#[test]
fn the_deployable_ces_mpc_meets_the_targets_on_the_paper_arm() {
    check("reproduction/experiment-like.toml");
}

#[test]
fn the_deployable_ces_mpc_meets_the_targets_on_the_ur5() {
    check("ur5-real.toml");
}
