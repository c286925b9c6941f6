//! The terminal ingredients that `cesmpc-mpc`'s tests use as a fixture
//! (`crates/mpc/tests/data/paper_dual_mode.json`, so that `mpc` needs no SDP
//! solver) are what this crate synthesises for them: the paper's weights
//! (Q1 = 10, Q2 = 0) and limits (10, 1 N m), v_max over the first 2.2 s of
//! the default circle with margins 0.1 rad and 2 rad/s.
//!
//! `CESMPC_BLESS=1 cargo test -p cesmpc-lmi --test fixture` rewrites the file.

use cesmpc_lmi::{OperatingRegion, TerminalSetProblem, synthesize, v_max_from_torque_limits};
use nalgebra::Vector2;

use crate::paper::{arm, circle_samples};

const T: f64 = 0.002;
const FIXTURE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../mpc/tests/data/paper_dual_mode.json");

#[test]
fn the_mpc_fixture_is_the_synthesised_terminal_set() {
    let arm = arm();
    let region =
        OperatingRegion { samples: circle_samples(T, 1100), position_margin: 0.1, velocity_margin: 2.0, safety: 0.9 };
    let v_max = v_max_from_torque_limits(&arm, &region, &Vector2::new(10.0, 1.0)).unwrap();
    let problem =
        TerminalSetProblem::double_integrator(T, &[10.0, 10.0], &[0.0, 0.0], &[0.0, 0.0], v_max.as_slice()).unwrap();
    let set = synthesize(&problem).unwrap();
    let rows = |m: &nalgebra::DMatrix<f64>| -> Vec<Vec<f64>> {
        (0..m.nrows()).map(|i| m.row(i).iter().copied().collect()).collect()
    };
    let fresh = serde_json::json!({ "P": rows(&set.p), "H": rows(&set.h) });
    if std::env::var_os("CESMPC_BLESS").is_some() {
        std::fs::write(FIXTURE, serde_json::to_string_pretty(&fresh).unwrap() + "\n").unwrap();
    }
    let stored: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(FIXTURE).unwrap()).unwrap();
    for key in ["P", "H"] {
        let (a, b) = (&fresh[key], &stored[key]);
        let flat = |v: &serde_json::Value| -> Vec<f64> {
            v.as_array()
                .unwrap()
                .iter()
                .flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
                .collect()
        };
        let (a, b) = (flat(a), flat(b));
        assert_eq!(a.len(), b.len());
        let scale = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        // The interior-point SDP is solved to Clarabel's tolerances with the
        // system BLAS: the same build gave entries 6e-7 (relative) apart on
        // an Intel Xeon and on the AMD EPYC that blessed the file.
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() <= 1e-5 * scale, "{key}: synthesised {x}, stored {y}");
        }
    }
}
