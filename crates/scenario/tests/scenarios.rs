//! Repository rule and input checks: every shipped scenario parses, validates
//! and builds; bad input gives an error that names the problem.

use crate::Message;
use std::path::PathBuf;

use cesmpc_control::ReferenceError;
use cesmpc_lmi::LmiError;
use cesmpc_scenario::{BuildError, FieldPath, Location, RobotSetup, Scenario, ScenarioError, Segment};

fn scenario_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

pub(crate) fn default_text() -> String {
    std::fs::read_to_string(scenario_dir().join("paper-circle.toml")).unwrap()
}

/// Also those of `scenarios/latency/` (`cargo xtask latency`'s).
#[test]
fn every_shipped_scenario_parses_validates_and_builds() {
    let mut count = 0;
    let entries =
        std::fs::read_dir(scenario_dir()).unwrap().chain(std::fs::read_dir(scenario_dir().join("latency")).unwrap());
    for entry in entries {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let scenario = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
            let file_stem = path.file_stem().unwrap().to_string_lossy().into_owned();
            assert_eq!(scenario.name(), file_stem, "name must match the file name");
            scenario.build().unwrap_or_else(|e| panic!("{e}"));
            count += 1;
        }
    }
    assert!(count >= 8, "found {count} scenarios");
}

#[test]
fn paper_circle_is_the_papers_setting() {
    let s = Scenario::from_toml(&default_text(), "paper-circle.toml").unwrap();
    let RobotSetup::TwoLink(setup) = s.build().unwrap() else { panic!("the paper's arm is the two-link arm") };
    assert_eq!(setup.steps, 2750);
    assert_eq!(setup.plant_settings.torque_limit, nalgebra::Vector2::new(10.0, 1.0));
    let e0 = setup.initial_state.0 - setup.reference.at(0).q;
    assert!((e0 - nalgebra::Vector2::new(0.03, -0.03)).norm() < 1e-15);
}

fn expect_invalid(text: &str, field: &str) -> ScenarioError {
    match Scenario::from_toml(text, "test.toml") {
        Err(e @ ScenarioError::Invalid { .. }) => {
            let msg = e.message();
            assert!(msg.contains(field) && msg.contains("test.toml"), "{msg}");
            e
        }
        other => panic!("expected Invalid for {field}, got {other:?}"),
    }
}

#[test]
fn unknown_key_is_an_error_naming_key_and_file() {
    let text = default_text().replace("substeps = 10", "substeps = 10\nsubstep = 5");
    let err = Scenario::from_toml(&text, "typo.toml").unwrap_err();
    let msg = err.message();
    assert!(matches!(err, ScenarioError::Parse { .. }));
    assert!(msg.contains("substep") && msg.contains("typo.toml") && msg.contains("unknown field"), "{msg}");
    // Also inside a tagged table and for controller names.
    let text = default_text().replace("radius = 0.1 ", "radius = 0.1\nradus = 2 ");
    assert!(Scenario::from_toml(&text, "t.toml").unwrap_err().message().contains("radus"));
    let text = default_text().replace("[controller.ctc]", "[controller.ctcc]");
    assert!(Scenario::from_toml(&text, "t.toml").unwrap_err().message().contains("ctcc"));
}

#[test]
fn out_of_range_values_name_field_value_and_reason() {
    let e = expect_invalid(&default_text().replace("m1 = 1.0 ", "m1 = -1.0 "), "arm.m1");
    assert!(e.message().contains("-1") && e.message().contains("> 0"), "{e}");
    expect_invalid(&default_text().replace("sample_period = 0.002", "sample_period = 0.0"), "run.sample_period");
    expect_invalid(
        &default_text().replace("torque_limit = [10.0, 1.0]", "torque_limit = [10.0, -1.0]"),
        "plant.torque_limit[1]",
    );
    expect_invalid(
        &default_text().replace("torque_limit = [10.0, 1.0]", "torque_limit = [10.0, 1.0, 3.0]"),
        "plant.torque_limit",
    );
    expect_invalid(&default_text().replace("radius = 0.1 ", "radius = nan "), "path.radius");
    expect_invalid(&default_text().replace("duration = 5.5", "duration = inf"), "run.duration");
    expect_invalid(&default_text().replace("substeps = 10", "substeps = 0"), "plant.substeps");
    expect_invalid(&default_text().replace("kp = 300", "kp = -300"), "controller.ctc.kp");
    expect_invalid(&default_text().replace("period = 5.0 ", "travel_time = 5.0 "), "timing");
}

/// A refused field is data: the keys and indices that lead to it, so that
/// a controller name holding a dot stays one key, and the error is located
/// at that controller's value, not at another table whose name is a prefix.
#[test]
fn a_refused_field_is_its_keys_and_indices() {
    let text =
        default_text().replace("[controller.ctc]\nkp = 300", "[controller.\"ctc.v2\"]\nkind = \"ctc\"\nkp = [300, -3]");
    let line = text.lines().position(|l| l == "kp = [300, -3]").unwrap() + 1;
    match Scenario::from_toml(&text, "dotted.toml") {
        Err(ScenarioError::Invalid { field, location, .. }) => {
            let key = |k: &str| Segment::Key(k.to_owned());
            assert_eq!(field.segments(), [key("controller"), key("ctc.v2"), key("kp"), Segment::Index(1)]);
            assert_eq!(field, FieldPath::parse("controller").key("ctc.v2").join("kp[1]"));
            assert_eq!(field.to_string(), "controller.ctc.v2.kp[1]");
            assert_eq!(location, Some(Location { line: line as u32, column: 12 }));
        }
        other => panic!("expected Invalid, got {other:?}"),
    }
}

#[test]
fn unreachable_circle_is_a_build_error() {
    let text = default_text().replace("radius = 0.1 ", "radius = 0.2 ");
    let s = Scenario::from_toml(&text, "far.toml").unwrap();
    let err = s.build().unwrap_err();
    let msg = err.message();
    assert!(msg.contains("far.toml") && msg.contains("out of reach") && msg.contains("t = "), "{msg}");
    // The typed cause is kept.
    match &err {
        ScenarioError::Build {
            cause: BuildError::Reference(ReferenceError::Unreachable { t, .. }), context, ..
        } => {
            assert!(*t >= 0.0 && context.is_empty(), "{t} {context}");
        }
        other => panic!("expected an unreachable reference, got {other:?}"),
    }
}

/// A dual-mode controller whose terminal set cannot be synthesised (the
/// reference's own torque on joint 2 exceeds a 0.2 N m limit) is a build
/// error at its table, with the synthesis' typed error as the cause.
#[test]
fn a_refused_controller_is_a_typed_build_error_at_its_table() {
    let text = default_text().replace("torque_limit = [10.0, 1.0]", "torque_limit = [10.0, 0.2]");
    let err = Scenario::from_toml(&text, "weak.toml").unwrap().build().unwrap_err();
    match &err {
        ScenarioError::Build { cause: BuildError::TerminalSet(LmiError::NoMargin { .. }), context, .. } => {
            assert_eq!(context.to_string(), "controller.ces-mpc");
        }
        other => panic!("expected a terminal-set error, got {other:?}"),
    }
    let msg = err.message();
    let located = "scenario `weak.toml` cannot be built: controller.ces-mpc (line 65, column 1): terminal set: ";
    assert!(msg.starts_with(located), "{msg}");
}

#[test]
fn a_path_near_a_singularity_is_refused_with_the_measure() {
    let text = default_text()
        .replace("center = [0.25, 0.05]", "center = [0.295, 0.0]")
        .replace("initial_error = [0.03, -0.03]", "initial_error = [0.03, -0.03]\nsingularity_margin = 0.35");
    let msg = Scenario::from_toml(&text, "edge.toml").unwrap().build().unwrap_err().message();
    assert!(msg.contains("singularity measure 0.311"), "{msg}");
}

#[test]
fn missing_file_and_bad_toml_are_errors() {
    assert!(matches!(Scenario::load(&scenario_dir().join("nope.toml")), Err(ScenarioError::Io { .. })));
    assert!(matches!(Scenario::from_toml("name = ", "bad.toml"), Err(ScenarioError::Parse { .. })));
    assert!(matches!(Scenario::from_toml("", "empty.toml"), Err(ScenarioError::Parse { .. })));
}

mod no_panic {
    use super::*;
    use proptest::prelude::*;

    fn values() -> impl Strategy<Value = String> {
        prop_oneof![
            Just("nan".to_owned()),
            Just("inf".to_owned()),
            Just("-inf".to_owned()),
            Just("0".to_owned()),
            Just("-1".to_owned()),
            Just("1e308".to_owned()),
            Just("\"text\"".to_owned()),
            Just("[]".to_owned()),
            Just("[1.0, 2.0, 3.0]".to_owned()),
            (-1e3..1e3f64).prop_map(|v| format!("{v:e}")),
            (0u64..100).prop_map(|v| v.to_string()),
        ]
    }

    proptest! {
        // Each build synthesises the dual mode's terminal set (an SDP, about
        // 0.1 s), hence the modest case count.
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// Replacing any one value of the default scenario by anything never
        /// panics: it parses and builds, or it is an error.
        #[test]
        fn any_single_value_change_is_ok_or_an_error(line in 0usize..200, value in values()) {
            let text = default_text();
            let lines: Vec<&str> = text.lines().collect();
            let line = line % lines.len();
            let mutated: Vec<String> = lines
                .iter()
                .enumerate()
                .map(|(i, l)| match l.split_once(" = ") {
                    Some((key, _)) if i == line && !l.trim_start().starts_with('#') => format!("{key} = {value}"),
                    _ => (*l).to_owned(),
                })
                .collect();
            if let Ok(s) = Scenario::from_toml(&mutated.join("\n"), "mutated.toml") {
                let _ = s.build();
            }
        }
    }
}

#[test]
fn controllers_run_in_file_order_with_kinds_defaulting_to_names() {
    let s = Scenario::from_toml(&default_text(), "paper-circle.toml").unwrap();
    let names: Vec<&str> = s.controller_names();
    assert_eq!(
        names,
        [
            "ctc",
            "mpc33-printed",
            "mpc33-one-step",
            "mpc",
            "ces-mpc",
            "ces-mpc-dual",
            "ces-mpc-single",
            "mpc-r1e-8",
            "ces-mpc-r1e-8"
        ]
    );
    let RobotSetup::TwoLink(setup) = s.build().unwrap() else { panic!("two-link") };
    let built: Vec<String> = setup.controllers().unwrap().iter().map(|c| c.name().to_owned()).collect();
    assert_eq!(built, names);
}

#[test]
fn controller_tables_are_strict() {
    let with = |extra: &str| format!("{}\n{extra}\n", default_text());
    let msg = Scenario::from_toml(&with("[controller.fancy]\nr = 1"), "t.toml").unwrap_err().message();
    assert!(msg.contains("controller.fancy") && msg.contains("unknown variant"), "{msg}");
    let msg = Scenario::from_toml(&with("[controller.x]\nkind = \"mpc\"\nlambda = 1"), "t.toml").unwrap_err().message();
    assert!(msg.contains("controller.x") && msg.contains("lambda"), "{msg}");
    let msg =
        Scenario::from_toml(&with("[controller.y]\nkind = \"ces-mpc\"\nhorizon = 0"), "t.toml").unwrap_err().message();
    assert!(msg.contains("controller.y.horizon"), "{msg}");
    let msg = Scenario::from_toml(&with("[controller.z]\nkind = \"ces-mpc\"\nq1 = 0\nr = 0"), "t.toml")
        .unwrap_err()
        .message();
    assert!(msg.contains("controller.z.q1[0]"), "{msg}");
    let msg = Scenario::from_toml(&with("[controller.w]\nkind = \"ces-mpc\"\nbackend = \"qpoases\""), "t.toml")
        .unwrap_err()
        .message();
    assert!(msg.contains("qpoases"), "{msg}");
}

/// `mode = "terminal"` builds CES-MPC with the terminal ingredients at every
/// step: it runs the MPC (never the local law) with the dual-mode report.
#[test]
fn terminal_mode_runs_the_mpc_with_the_terminal_ingredients_every_step() {
    let text = default_text().replace("[controller.ces-mpc]\n", "[controller.ces-mpc]\nmode = \"terminal\"\n");
    let s = Scenario::from_toml(&text, "terminal.toml").unwrap();
    let RobotSetup::TwoLink(setup) = s.build().unwrap() else { panic!("two-link") };
    let mut controllers = setup.controllers().unwrap();
    let c = controllers.iter_mut().find(|c| c.name() == "ces-mpc").unwrap();
    let mut short = setup.clone();
    short.steps = 200;
    let run = short.run(c.as_mut()).unwrap();
    assert!(run.metrics.completed);
    assert!(run.log.rows.iter().all(|r| r.report.dual_mode.is_some_and(|d| d.mode == cesmpc_control::Mode::Mpc)));
    assert!(run.log.rows.iter().all(|r| r.report.qp.is_some()));
}

/// An unknown key inside one controller table is reported at that key
/// (line and column of its value), not at the first controller table, and
/// so is a wrongly typed optional value.
#[test]
fn an_unknown_controller_key_is_located_at_the_key() {
    let text =
        default_text().replacen("[controller.mpc]\nhorizon = 10", "[controller.mpc]\nhorizon = 10\nlambdaa = 3", 1);
    let line = text.lines().position(|l| l == "lambdaa = 3").unwrap() + 1;
    let msg = Scenario::from_toml(&text, "typo.toml").unwrap_err().message();
    assert!(msg.contains(&format!("controller.mpc.lambdaa (line {line}, column ")), "{msg}");
    assert!(msg.contains("unknown field `lambdaa`"), "{msg}");
    let text = default_text().replacen("[controller.mpc]\nhorizon = 10", "[controller.mpc]\nhorizon = \"ten\"", 1);
    let line = text.lines().position(|l| l == "horizon = \"ten\"").unwrap() + 1;
    let msg = Scenario::from_toml(&text, "type.toml").unwrap_err().message();
    assert!(msg.contains(&format!("controller.mpc.horizon (line {line}, column ")), "{msg}");
}

/// A name that is not a plain file name (`.`, `..`, hidden, a path) is
/// refused: the scenario's name is its output folder, a controller's its
/// log file.
#[test]
fn names_that_would_leave_the_output_folder_are_refused() {
    for bad in [".", "..", ".hidden", "../up", "a/b", ""] {
        let text = default_text().replacen("name = \"paper-circle\"", &format!("name = {bad:?}"), 1);
        let err = Scenario::from_toml(&text, "n.toml").unwrap_err().message();
        assert!(err.contains("`name`"), "{bad:?}: {err}");
    }
    let text = default_text().replacen("[controller.ctc]", "[controller.\"..\"]\nkind = \"ctc\"", 1);
    assert!(Scenario::from_toml(&text, "c.toml").unwrap_err().message().contains("controller"));
    for good in ["paper-circle", "a.b_c-1", "9lives"] {
        assert!(cesmpc_scenario::spec::is_file_name(good), "{good}");
    }
}

/// Values that parse but are nonsense (docs/robustness.md): each is refused
/// with a reason naming the field, or runs to the end with finite metrics.
#[test]
fn nonsense_values_are_refused_or_run_bounded() {
    let refused = [
        ("sample_period = 0.002", "sample_period = 1e-9", "run.duration"),
        ("sample_period = 0.002", "sample_period = 10.0", "run.duration"),
        ("horizon = 10\n", "horizon = 10000\n", "horizon"),
        ("lambda = 1\n", "lambda = -1\n", "lambda"),
        ("q1 = 10\n", "q1 = nan\n", "q1[0]"),
        ("torque_limit = [10.0, 1.0]", "torque_limit = [1e-9, 1e-9]", "terminal set"),
        ("m1 = 1.0", "m1 = 0.0", "arm.m1"),
        ("radius = 0.1 ", "radius = 0.0 ", "path.radius"),
        ("center = [0.25, 0.05]", "center = [0.3, 0.0]", "singularity"),
    ];
    for (from, to, needle) in refused {
        let text = default_text().replacen(from, to, 1);
        assert_ne!(text, default_text(), "{from} not found");
        let err = Scenario::from_toml(&text, "nonsense.toml").and_then(|s| s.build().map(|_| ()));
        let msg = err.expect_err(to).message();
        assert!(msg.contains(needle) && msg.contains("nonsense.toml"), "{to}: {msg}");
    }
    for (from, to) in [("lambda = 1\n", "lambda = 1e12\n"), ("sample_period = 0.002", "sample_period = 0.2")] {
        let text = default_text().replacen(from, to, 1);
        let metrics = Scenario::from_toml(&text, "bounded.toml").unwrap().build().unwrap().run_all_metrics().unwrap();
        for (name, values) in metrics {
            let rms = values.iter().find(|(n, _)| n == "contour_rms [m]").unwrap().1;
            assert!(rms.is_finite(), "{to}: {name} contour RMS {rms}");
        }
    }
}

/// `[[fault]]` and `[guard]`: each bad entry refused naming its place, a
/// good one runs every controller inside the guard.
#[test]
fn fault_entries_are_checked_and_put_every_controller_in_the_guard() {
    let with = |extra: &str| format!("{}\n{extra}\n", default_text());
    let bad = [
        ("[[fault]]\nkind = \"noise-burst\"\nstart = 1.0", "fault[0].std"),
        ("[[fault]]\nkind = \"torque-limit-drop\"\nstart = 1.0\nfactor = 2.0", "fault[0].factor"),
        ("[[fault]]\nkind = \"nan-measurement\"\nstart = 1.0\nend = 0.5", "fault[0].end"),
        ("[[fault]]\nkind = \"nan-measurement\"\nstart = -1.0", "fault[0].start"),
        ("[[fault]]\nkind = \"nan-measurement\"\nstart = 1.0\nstd = 0.1", "fault[0].std"),
        ("[[fault]]\nkind = \"frozen-encoder\"\nstart = 1.0\nseed = 3", "fault[0].seed"),
        ("[guard]\nmax_jump = 0.0", "guard.max_jump"),
        ("[guard]\nbackup_kp = -1.0", "guard.backup_kp"),
    ];
    for (extra, field) in bad {
        let msg = Scenario::from_toml(&with(extra), "faults.toml").map(|_| ()).expect_err(extra).message();
        assert!(msg.contains(field) && msg.contains("faults.toml"), "{extra}: {msg}");
    }
    let msg = Scenario::from_toml(&with("[[fault]]\nkind = \"meteor\"\nstart = 1.0"), "faults.toml").unwrap_err();
    assert!(msg.message().contains("meteor"), "{msg}");
    let text =
        with("[[fault]]\nkind = \"solver-error\"\nstart = 1.0\nend = 1.1").replace("duration = 5.5", "duration = 1.5");
    let RobotSetup::TwoLink(setup) = Scenario::from_toml(&text, "faults.toml").unwrap().build().unwrap() else {
        unreachable!()
    };
    assert!(setup.guard().is_some());
    for run in setup.run_all().unwrap() {
        assert_eq!(run.log.outcome, cesmpc_sim::Outcome::Completed, "{}", run.name);
        assert!(run.log.report_fields.faults);
        let last = run.log.rows.last().unwrap().report.faults.unwrap();
        assert_eq!(last.counts.fallback, 50, "{}: the CTC backup covered every failed step", run.name);
        assert_eq!(run.log.rows.iter().filter(|r| r.report.faults.unwrap().held).count(), 0, "{}", run.name);
    }
}

/// A URDF arm: the shipped UR5 scenario runs every controller to the end
/// (the dual and terminal modes with the six-joint terminal set) within the
/// URDF's torque limits; a bad `[arm]` is refused naming it.
#[test]
fn the_ur5_scenario_runs_and_bad_urdf_arms_are_refused() {
    let path = scenario_dir().join("ur5-circle.toml");
    let RobotSetup::Chain6(setup) = Scenario::load(&path).unwrap().build().unwrap() else {
        panic!("the UR5 has six joints")
    };
    assert_eq!(setup.plant_settings.torque_limit.as_slice(), [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]);
    let runs = setup.run_all().unwrap();
    let names: Vec<&str> = runs.iter().map(|r| r.name.as_str()).collect();
    assert!(names.contains(&"ces-mpc-terminal") && names.contains(&"ces-mpc-dual"), "{names:?}");
    for run in runs {
        assert_eq!(run.log.outcome, cesmpc_sim::Outcome::Completed, "{}", run.name);
        assert!(run.metrics.contour_rms.is_finite(), "{}", run.name);
    }
    let text = std::fs::read_to_string(&path).unwrap();
    let urdf = scenario_dir().join("robots/ur5_robot.urdf").display().to_string();
    let with = |from: &str, to: &str| text.replacen(from, to, 1).replace("robots/ur5_robot.urdf", &urdf);
    let cases = [
        (with("tip = \"tool0\"", "tip = \"tool9\""), "link `tool9`"),
        (with("initial = [0.0, -1.2, 1.6, -0.4, 1.57, 0.0]", "initial = [0.0, 1.0]"), "arm.initial"),
        (with("shape = \"spatial-circle\"", "shape = \"circle\""), "path"),
        (with("radius = 0.1", "radius = 2.0"), "does not reach"),
        (text.replace("robots/ur5_robot.urdf", "robots/missing.urdf"), "cannot read URDF"),
    ];
    for (bad, needle) in cases {
        let e = Scenario::from_toml(&bad, "bad-ur5.toml").and_then(|s| s.build().map(|_| ())).unwrap_err().message();
        assert!(e.contains(needle) && e.contains("bad-ur5.toml"), "{needle}: {e}");
    }
}

/// `[plant.mismatch]` on a URDF arm: a payload and a mass factor change the
/// plant, not the controller's model; the two arms' keys are not mixed.
#[test]
fn a_urdf_plant_carries_the_payload_and_the_mass_factor_of_the_mismatch() {
    let path = scenario_dir().join("ur5-circle.toml");
    let urdf = scenario_dir().join("robots/ur5_robot.urdf").display().to_string();
    let text = std::fs::read_to_string(&path).unwrap().replace("robots/ur5_robot.urdf", &urdf);
    let settled_ctc = |mismatch: &str| {
        let text = format!("{text}\n[plant.mismatch]\n{mismatch}\n");
        let RobotSetup::Chain6(setup) = Scenario::from_toml(&text, "payload.toml").unwrap().build().unwrap() else {
            panic!("six joints")
        };
        let run = setup.run(setup.controllers().unwrap()[0].as_mut()).unwrap();
        assert_eq!(run.name, "ctc");
        assert_eq!(run.log.outcome, cesmpc_sim::Outcome::Completed);
        run.metrics.contour_max_settled
    };
    let exact = settled_ctc("");
    let payload = settled_ctc("payload = 3.0\npayload_offset = [0.0, 0.0, 0.05]");
    let heavier = settled_ctc("mass = 1.2");
    eprintln!("CTC settled max: exact {exact:.3e}, 3 kg payload {payload:.3e}, masses x 1.2 {heavier:.3e} m");
    assert!(payload > 10.0 * exact && heavier > 10.0 * exact, "{exact} {payload} {heavier}");
    for (bad, needle) in [("m1 = 1.2", "two-link"), ("payload = -1.0", "payload"), ("mass = 0.0", "mass")] {
        let e = Scenario::from_toml(&format!("{text}\n[plant.mismatch]\n{bad}\n"), "bad.toml").unwrap_err().message();
        assert!(e.contains("plant.mismatch") && e.contains(needle), "{bad}: {e}");
    }
    let two_link = std::fs::read_to_string(scenario_dir().join("paper-circle.toml")).unwrap();
    let e = Scenario::from_toml(&format!("{two_link}\n[plant.mismatch]\npayload = 1.0\n"), "bad.toml")
        .unwrap_err()
        .message();
    assert!(e.contains("plant.mismatch") && e.contains("URDF"), "{e}");
}

/// The paper's arm read from a URDF file (`paper-urdf.toml`: built in the
/// x-z plane, followed in that plane, reference by damped least squares)
/// reproduces the built-in closed-form arm of `paper-circle.toml`. The
/// references agree to the inverse kinematics' tolerance (1e-10 m), so the
/// runs agree to what that becomes: the contour error over the run to
/// 1e-5 relative, its settled values (nanometres for the MPCs) to 0.1 µm;
/// the controllers with terminal ingredients to 1e-2 and 1 µm (their proved
/// v_max depends on the formulation's operations).
/// The MPC of [33] as printed is excluded: it saturates and wanders
/// chaotically, so rounding-level differences grow (contour RMS 25.6 mm
/// against 18.6 mm; neither settles).
#[test]
fn the_papers_arm_from_urdf_reproduces_the_closed_form_scenario() {
    let metrics =
        |file: &str| Scenario::load(&scenario_dir().join(file)).unwrap().build().unwrap().run_all_metrics().unwrap();
    let (closed, urdf) = (metrics("paper-circle.toml"), metrics("paper-urdf.toml"));
    assert_eq!(closed.len(), urdf.len());
    for ((name, a), (other, b)) in closed.iter().zip(&urdf) {
        assert_eq!(name, other);
        let value = |m: &[(String, f64)], key: &str| m.iter().find(|(k, _)| k == key).unwrap().1;
        if name == "mpc33-printed" {
            continue;
        }
        // The terminal set's v_max is proved by affine arithmetic on each
        // formulation's own operations (closed form, body-frame recursion),
        // whose overestimates differ: 1e-2 relative for its controllers.
        let (whole, settled) =
            if name.contains("dual") || name.contains("terminal") { (1e-2, 1e-6) } else { (1e-5, 1e-7) };
        for key in ["contour_rms [m]", "contour_max [m]"] {
            let (x, y) = (value(a, key), value(b, key));
            assert!((x - y).abs() <= whole * x.abs(), "{name} {key}: closed form {x}, URDF {y}");
        }
        for key in ["contour_rms_settled [m]", "contour_max_settled [m]"] {
            let (x, y) = (value(a, key), value(b, key));
            assert!((x - y).abs() <= settled, "{name} {key}: closed form {x}, URDF {y}");
        }
    }
}

/// Where a planar shape lies is refused when it is missing, misplaced or
/// degenerate, naming the key.
#[test]
fn a_planar_shape_needs_its_plane_on_a_urdf_arm_and_only_there() {
    let urdf = scenario_dir().join("robots/two_link.urdf").display().to_string();
    let text =
        std::fs::read_to_string(scenario_dir().join("paper-urdf.toml")).unwrap().replace("robots/two_link.urdf", &urdf);
    let plane = text[text.find("[path.plane]").unwrap()..text.find("[timing]").unwrap()].to_owned();
    let spatial = "[path]\nshape = \"spatial-circle\"\ncenter = [0.25, 0.0, 0.05]\nnormal = [0.0, -1.0, 0.0]\nradius = 0.1\nstart_direction = [1.0, 0.0, 0.0]\n\n";
    let path = text[text.find("[path]").unwrap()..text.find("[timing]").unwrap()].to_owned();
    let cases = [
        (text.replace(&plane, ""), "path.plane", "a URDF arm needs [path.plane]"),
        (text.replace(&path, spatial), "`path`", "cannot follow a path in 3-D"),
        (
            text.replace("x_direction = [1.0, 0.0, 0.0]", "x_direction = [0.0, 2.0, 0.0]"),
            "path.plane.x_direction",
            "along the normal",
        ),
        (text.replace("normal = [0.0, -1.0, 0.0]", "normal = [0.0, 0.0, 0.0]"), "path.plane.normal", "non-zero"),
        (text.replace("gravity = [0.0, 0.0, -9.8]", "gravity = [0.0, 0.0, inf]"), "arm.gravity", "finite"),
    ];
    for (bad, key, needle) in cases {
        let e = Scenario::from_toml(&bad, "plane.toml").and_then(|s| s.build().map(|_| ())).unwrap_err().message();
        assert!(e.contains(key) && e.contains(needle), "{key}: {e}");
    }
    let two_link = std::fs::read_to_string(scenario_dir().join("paper-circle.toml")).unwrap();
    let with_plane = two_link.replace("[timing]", &format!("{plane}[timing]"));
    let e = Scenario::from_toml(&with_plane, "plane.toml").unwrap_err().message();
    assert!(e.contains("path.plane") && e.contains("two-link arm moves in its own"), "{e}");
}

/// `shape = "spline"`: a closed spline through 48 points of the default
/// circle is that circle to 1e-7 m (fourth-order convergence, tested in
/// cesmpc-contour), and its chord-length parameter is the circle's angle
/// parameter for evenly spaced points, so the whole scenario reproduces
/// paper-circle: CTC's contour error to 1e-3 relative. Bad waypoints are
/// refused naming them.
#[test]
fn a_spline_through_the_default_circle_reproduces_it_and_bad_waypoints_are_refused() {
    let text = std::fs::read_to_string(scenario_dir().join("paper-circle.toml")).unwrap();
    let path = text[text.find("[path]").unwrap()..text.find("[timing]").unwrap()].to_owned();
    let waypoints: Vec<String> = (0..48)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / 48.0;
            format!("[{:.17}, {:.17}]", 0.25 + 0.1 * a.cos(), 0.05 + 0.1 * a.sin())
        })
        .collect();
    let spline = format!("[path]\nshape = \"spline\"\nwaypoints = [{}]\n\n", waypoints.join(", "));
    let ctc = |text: &str| {
        let RobotSetup::TwoLink(setup) = Scenario::from_toml(text, "spline.toml").unwrap().build().unwrap() else {
            panic!("the two-link arm")
        };
        let run = setup.run(setup.controllers().unwrap()[0].as_mut()).unwrap();
        assert_eq!(run.name, "ctc");
        (run.metrics.contour_rms, run.metrics.contour_max_settled)
    };
    let (circle, through) = (ctc(&text), ctc(&text.replace(&path, &spline)));
    eprintln!("CTC contour RMS, settled max: circle {circle:?}, spline {through:?} m");
    assert!((circle.0 - through.0).abs() <= 1e-3 * circle.0, "{circle:?} {through:?}");
    assert!((circle.1 - through.1).abs() <= 1e-6, "{circle:?} {through:?}");

    let with_path = |p: &str| text.replace(&path, &format!("[path]\nshape = \"spline\"\n{p}\n\n"));
    let cases = [
        (with_path("waypoints = [[0.3, 0.05], [0.25, 0.1], [0.2, 0.05, 0.0]]"), "path.waypoints[2]"),
        (with_path("waypoints = [[0.3, 0.05, 0.0], [0.25, 0.1, 0.0], [0.2, 0.05, 0.0]]"), "two-link arm is planar"),
        (with_path("waypoints = [[0.3, 0.05], [0.25, 0.1], [0.25, 0.1]]"), "path.waypoints[2]"),
        (with_path("waypoints = [[0.3, 0.05], [0.25, 0.1]]"), "3 to 1000"),
    ];
    for (bad, needle) in cases {
        let e = Scenario::from_toml(&bad, "spline.toml").and_then(|s| s.build().map(|_| ())).unwrap_err().message();
        assert!(e.contains(needle), "{needle}: {e}");
    }
}

/// The keys of real sensors, the estimator and the torque-rate weight
/// refuse bad values with the field and its line.
#[test]
fn sensor_estimator_and_rate_keys_refuse_bad_values_at_their_line() {
    let experiment = std::fs::read_to_string(scenario_dir().join("reproduction/experiment-like.toml")).unwrap();
    let located = |text: &str, field: &str, key_line: &str| {
        let e = expect_invalid(text, field);
        let line = text.lines().position(|l| l.contains(key_line)).unwrap() + 1;
        assert!(e.message().contains(&format!("line {line}")), "{field}: expected line {line}: {e}");
    };
    let deployable = "[controller.ces-mpc-deployable]";
    let with = |old: &str, new: &str| {
        let at = experiment.find(deployable).unwrap();
        let (head, tail) = experiment.split_at(at);
        format!("{head}{}", tail.replacen(old, new, 1))
    };
    located(&with("rate = 2e-2", "rate = -1"), "controller.ces-mpc-deployable.rate[0]", "rate = -1");
    located(&with("rate = 2e-2", "rate = nan"), "controller.ces-mpc-deployable.rate[0]", "rate = nan");
    let table = "estimator = { actuation_delay = 1, position_std = 0 }";
    located(
        &with("estimator = { actuation_delay = 1 }", table),
        "controller.ces-mpc-deployable.estimator.position_std[0]",
        table,
    );
    let table = "estimator = { actuation_delay = 1, disturbance_std = -0.1 }";
    located(
        &with("estimator = { actuation_delay = 1 }", table),
        "controller.ces-mpc-deployable.estimator.disturbance_std[0]",
        table,
    );
    let table = "estimator = { actuation_delay = 3000 }";
    located(
        &with("estimator = { actuation_delay = 1 }", table),
        "controller.ces-mpc-deployable.estimator.actuation_delay",
        table,
    );
    // Exact sensors give no default noise level.
    let exact = experiment.replace("position_std = 5e-5          # rad", "position_std = 0.0");
    expect_invalid(&exact, "controller.ctc-deployable.estimator.position_std");
    let sensors = "[plant.sensors]\ncounts_per_revolution = [32768, 0]\n\n[plant.noise]";
    located(
        &experiment.replacen("\n[plant.noise]\n", &format!("\n{sensors}\n"), 1),
        "plant.sensors.counts_per_revolution[1]",
        "counts_per_revolution",
    );
    let sensors = "[plant.sensors]\ndelay = 5000\n\n[plant.noise]";
    located(
        &experiment.replacen("\n[plant.noise]\n", &format!("\n{sensors}\n"), 1),
        "plant.sensors.delay",
        "delay = 5000",
    );
    // A law that takes no disturbance estimate cannot sit behind the estimator.
    let mpc33 = experiment
        .replace("[controller.mpc33-one-step]\nq1 = 10", "[controller.mpc33-one-step]\nestimator = {}\nq1 = 10");
    assert!(Scenario::from_toml(&mpc33, "test.toml").is_err());
    // With quantised encoders and no velocity sensor the run goes through.
    let sensors = "[plant.sensors]\ncounts_per_revolution = 32768\nvelocity = \"none\"\n\n[plant.noise]";
    let quantised = experiment
        .replacen("\n[plant.noise]\n", &format!("\n{sensors}\n"), 1)
        .replace("velocity_std = 5e-3          # rad/s", "velocity_std = 0.0");
    Scenario::from_toml(&quantised, "test.toml").unwrap();
}

/// One controller is made by its name, as the whole list makes it; an
/// unknown name is `None`.
#[test]
fn one_controller_is_made_by_name() {
    use cesmpc_control::Controller;
    let setup = Scenario::from_toml(&default_text(), "default.toml").unwrap().build().unwrap();
    let RobotSetup::TwoLink(setup) = setup else { panic!("the two-link arm") };
    let names: Vec<String> = setup.controllers().unwrap().iter().map(|c| c.name().to_owned()).collect();
    assert!(names.len() >= 2, "{names:?}");
    for name in &names {
        assert_eq!(setup.controller(name).unwrap().expect("a controller of the scenario").name(), name);
    }
    assert!(setup.controller("no-such-controller").unwrap().is_none());
}

/// The erased controller of a scenario steps as the typed one, bit for
/// bit, with its own reference or with the window given as slices; wrong
/// lengths are input errors, not panics.
#[test]
fn an_erased_controller_steps_as_the_typed_one() {
    use cesmpc_control::{Controller, JointState};
    use cesmpc_scenario::{ErasedStepError, InputError, WindowSlices};
    let built = Scenario::from_toml(&default_text(), "default.toml").unwrap().build().unwrap();
    let mut own = built.erased_controller("ces-mpc").unwrap().expect("a controller of the scenario");
    let mut given = built.erased_controller("ces-mpc").unwrap().unwrap();
    assert!(built.erased_controller("no-such-controller").unwrap().is_none());
    let RobotSetup::TwoLink(setup) = &built else { panic!("the two-link arm") };
    let mut typed = setup.controller("ces-mpc").unwrap().unwrap();
    let len = typed.window_len();
    assert_eq!(
        (own.joints(), own.task_dimension(), own.window_len(), given.samples()),
        (2, 2, len, setup.reference.len())
    );
    let bits = |t: &[f64]| t.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
    for k in 0..25 {
        let r = setup.reference.at(k);
        let state = JointState { q: r.q + nalgebra::Vector2::new(0.01, -0.02), qd: r.qd };
        let expected = typed.step(k, &state, &setup.reference.window(k, len)).unwrap().torque;
        let (q, qd) = (state.q.as_slice(), state.qd.as_slice());
        let mut torque = [0.0; 2];
        own.step(k, q, qd, None, &mut torque).unwrap();
        assert_eq!(bits(&torque), bits(expected.as_slice()), "own reference, step {k}");
        let samples: Vec<_> = (k..k + len).map(|i| setup.reference.at(i)).collect();
        let flat = |f: fn(&cesmpc_control::ReferenceSample<2, 2>) -> &[f64]| -> Vec<f64> {
            samples.iter().flat_map(|s| f(s).to_vec()).collect()
        };
        let (wq, wqd, wqdd) = (flat(|s| s.q.as_slice()), flat(|s| s.qd.as_slice()), flat(|s| s.qdd.as_slice()));
        let (wp, wt) = (flat(|s| s.position.as_slice()), flat(|s| s.tangent.as_slice()));
        let window =
            WindowSlices { rows: len, q: &wq, qd: &wqd, qdd: &wqdd, position: &wp, tangent: &wt, hold_last: false };
        given.step(k, q, qd, Some(&window), &mut torque).unwrap();
        assert_eq!(bits(&torque), bits(expected.as_slice()), "given window, step {k}");
    }
    let mut torque = [0.0; 2];
    let short = own.step(0, &[0.0], &[0.0, 0.0], None, &mut torque);
    let joint_count = |what, len, joints| InputError::JointCount { what, len, joints };
    assert!(matches!(&short, Err(ErasedStepError::Input(e)) if *e == joint_count("q", 1, 2)), "{short:?}");
    let empty = WindowSlices { rows: 1, q: &[0.0], qd: &[], qdd: &[], position: &[], tangent: &[], hold_last: false };
    let bad = own.step(0, &[0.0; 2], &[0.0; 2], Some(&empty), &mut torque);
    let shape = InputError::WindowShape { what: "q", len: 1, rows: 1, columns: 2 };
    assert!(matches!(&bad, Err(ErasedStepError::Input(e)) if *e == shape), "{bad:?}");
    let past = own.step(setup.reference.len(), &[0.0; 2], &[0.0; 2], None, &mut torque);
    let samples = setup.reference.len();
    let beyond = InputError::PastReference { sample: samples, samples };
    assert!(matches!(&past, Err(ErasedStepError::Input(e)) if *e == beyond), "{past:?}");
    assert!(past.unwrap_err().message().contains("past the reference"));
}

/// The erased plant is the typed plant: the same measured states (with
/// noise) and applied torques (saturated) over a run; wrong lengths and a
/// non-finite torque are errors, not panics.
#[test]
fn an_erased_plant_steps_as_the_typed_one() {
    use cesmpc_scenario::{ErasedPlantError, InputError};
    let path = scenario_dir().join("lemniscate-mismatch.toml");
    let built = Scenario::load(&path).unwrap().build().unwrap();
    let mut erased = built.erased_plant().unwrap();
    let RobotSetup::TwoLink(setup) = &built else { panic!("the two-link arm") };
    let mut typed = setup.plant().unwrap();
    assert_eq!((erased.joints(), built.steps()), (2, setup.steps));
    let bits = |t: &[f64]| t.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
    let (mut q, mut qd, mut applied) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    let mut saturated = 0;
    for k in 0..200 {
        erased.measure(&mut q, &mut qd).unwrap();
        let (tq, tqd) = typed.measure();
        assert_eq!((bits(&q), bits(&qd)), (bits(tq.as_slice()), bits(tqd.as_slice())), "measured, step {k}");
        let torque = [20.0 * (k as f64 * 0.05).sin(), 0.5];
        erased.step(&torque, &mut applied).unwrap();
        let expected = typed.step(&nalgebra::Vector2::from(torque)).unwrap();
        assert_eq!(bits(&applied), bits(expected.as_slice()), "applied, step {k}");
        saturated += usize::from(bits(&applied) != bits(&torque));
        erased.state(&mut q, &mut qd).unwrap();
        assert_eq!(bits(&q), bits(typed.state().0.as_slice()), "state, step {k}");
    }
    assert!(saturated > 0, "some torques were saturated at the limits");
    let short = erased.measure(&mut [0.0], &mut qd);
    let wrong = InputError::JointCount { what: "q", len: 1, joints: 2 };
    assert!(matches!(&short, Err(ErasedPlantError::Input(e)) if *e == wrong), "{short:?}");
    assert_eq!(short.unwrap_err().message(), "q has 1 entries; the arm has 2 joints");
    let nan = erased.step(&[f64::NAN, 0.0], &mut applied);
    assert!(matches!(nan, Err(ErasedPlantError::Model(_))), "{nan:?}");
}

/// The erased robot model is the typed model bit for bit: the UR5 from its
/// URDF file (a `SerialChain<6>`) and the paper's arm (`TwoLinkArm`), with
/// the chain's joint names and limits; bad input is an error.
#[test]
fn an_erased_robot_is_the_typed_model() {
    use cesmpc_model::{Dynamics, Kinematics, SerialChain, TwoLinkArm, TwoLinkParams};
    use cesmpc_scenario::spec::ArmSpec;
    use cesmpc_scenario::{ErasedRobotError, InputError, erased_robot};
    use serde::Deserialize;
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
    let rows = |m: &[f64], n: usize| -> Vec<f64> {
        // column-major (nalgebra) to row after row
        let r = m.len() / n;
        (0..r).flat_map(|i| (0..n).map(move |j| m[j * r + i])).collect()
    };
    let urdf = scenario_dir().join("robots/ur5_robot.urdf");
    let arm: ArmSpec = ArmSpec::deserialize(toml::Value::Table(
        format!("model = \"urdf\"\nfile = \"{}\"\nbase = \"world\"\ntip = \"tool0\"", urdf.display()).parse().unwrap(),
    ))
    .unwrap();
    let erased = erased_robot(&arm, None, "<arm>").unwrap();
    let chain = cesmpc_urdf::read_chain(&urdf, "world", "tool0").unwrap();
    let typed = SerialChain::<6>::new(&chain.description).unwrap();
    assert_eq!((erased.joints(), erased.task_dimension()), (6, 3));
    assert_eq!(erased.joint_names(), chain.joint_names.as_slice());
    assert_eq!(erased.torque_limits(), Some(chain.torque_limits.as_slice()));
    let (q, qd, qdd) =
        ([0.3, -1.2, 1.1, -0.6, 1.4, 0.2], [0.3, 0.4, 0.5, -1.0, -0.2, -0.8], [-0.6, -2.4, 2.8, -1.7, 1.0, -1.2]);
    let v = nalgebra::SVector::<f64, 6>::from;
    let (tq, tqd, tqdd) = (v(q), v(qd), v(qdd));
    assert_eq!(bits(&erased.mass_matrix(&q).unwrap()), bits(&rows(typed.mass_matrix(&tq).as_slice(), 6)));
    assert_eq!(
        bits(&erased.coriolis_matrix(&q, &qd).unwrap()),
        bits(&rows(typed.coriolis_matrix(&tq, &tqd).as_slice(), 6))
    );
    assert_eq!(bits(&erased.gravity(&q).unwrap()), bits(typed.gravity(&tq).as_slice()));
    let tau = typed.inverse_dynamics(&tq, &tqd, &tqdd);
    assert_eq!(bits(&erased.inverse_dynamics(&q, &qd, &qdd).unwrap()), bits(tau.as_slice()));
    let fd = typed.forward_dynamics(&tq, &tqd, &tau).unwrap();
    assert_eq!(bits(&erased.forward_dynamics(&q, &qd, tau.as_slice()).unwrap()), bits(fd.as_slice()));
    assert_eq!(bits(&erased.position(&q).unwrap()), bits(typed.position(&tq).as_slice()));
    assert_eq!(bits(&erased.jacobian(&q).unwrap()), bits(&rows(typed.jacobian(&tq).as_slice(), 6)));
    assert_eq!(bits(&erased.jacobian_dot_qd(&q, &qd).unwrap()), bits(typed.jacobian_dot_qd(&tq, &tqd).as_slice()));
    let five = InputError::JointCount { what: "q", len: 5, joints: 6 };
    assert!(matches!(erased.gravity(&q[..5]), Err(ErasedRobotError::Input(e)) if e == five));
    let nan = erased.position(&[f64::NAN; 6]);
    assert!(matches!(&nan, Err(ErasedRobotError::Input(InputError::NotFinite { what: "q", value })) if value.is_nan()));
    assert!(nan.unwrap_err().message().contains("q must be finite"));

    let paper: ArmSpec = ArmSpec::deserialize(toml::Value::Table(
        "model = \"two-link\"\nm1 = 1.0\nm2 = 0.25\nl1 = 0.2\nl2 = 0.2\ng = 9.8".parse().unwrap(),
    ))
    .unwrap();
    let erased = erased_robot(&paper, None, "<arm>").unwrap();
    let typed = TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 }).unwrap();
    let q2 = nalgebra::Vector2::new(0.4, 1.1);
    assert_eq!(bits(&erased.mass_matrix(q2.as_slice()).unwrap()), bits(&rows(typed.mass_matrix(&q2).as_slice(), 2)));
    assert_eq!(bits(&erased.position(q2.as_slice()).unwrap()), bits(typed.position(&q2).as_slice()));
    assert_eq!((erased.joint_names(), erased.torque_limits()), (&["joint1".to_owned(), "joint2".to_owned()][..], None));
}

/// `[plant]` may be left out: a URDF arm's scenario builds with the file's
/// efforts as the limits; the paper's arm, which has none, is refused naming
/// `plant.torque_limit`.
#[test]
fn a_scenario_without_a_plant_table_takes_the_urdf_limits() {
    let without_plant = |file: &str| {
        let path = scenario_dir().join(file);
        let text = std::fs::read_to_string(&path).unwrap();
        let mut in_plant = false;
        let kept: Vec<&str> = text
            .lines()
            .filter(|line| {
                if line.starts_with('[') {
                    in_plant = line.starts_with("[plant");
                }
                !in_plant
            })
            .collect();
        assert!(kept.len() < text.lines().count(), "{file} has a [plant] table");
        Scenario::from_toml(&kept.join("\n"), &path.display().to_string())
    };
    let ur5 = without_plant("ur5-circle.toml").unwrap();
    assert_eq!(ur5.spec().plant.substeps, 10);
    let RobotSetup::Chain6(setup) = ur5.build().unwrap() else { panic!("the UR5") };
    assert_eq!(setup.plant_settings.torque_limit.as_slice(), [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]);
    let e = without_plant("paper-circle.toml").unwrap_err();
    assert!(e.message().contains("plant.torque_limit"), "{e}");
}

/// `[limits]`: its keys replace the arm's limits, the margins tighten what
/// the controllers keep, and bad values are errors at their key: inverted
/// or NaN limits, a speed, acceleration or torque-rate limit that is not
/// positive, a margin out of range or one that empties a range, a start
/// outside the limits, a URDF path whose inverse kinematics leaves the kept
/// position range.
#[test]
fn limits_are_checked_at_their_key() {
    let with = |table: &str| default_text().replace("[path]", &format!("[limits]\n{table}\n\n[path]"));
    expect_invalid(&with("position_lower = [0.5, -3.0]\nposition_upper = [0.4, 3.0]"), "limits.position_lower[0]");
    expect_invalid(&with("velocity = [nan, 3.0]"), "limits.velocity[0]");
    expect_invalid(&with("velocity = 0.0"), "limits.velocity[0]");
    expect_invalid(&with("velocity = [1.0, 2.0, 3.0]"), "limits.velocity");
    expect_invalid(&with("velocity_margin = 1.0"), "limits.velocity_margin");
    expect_invalid(&with("position_margin = -0.1"), "limits.position_margin");
    expect_invalid(&with("acceleration = [50.0, -1.0]"), "limits.acceleration[1]");
    expect_invalid(&with("torque_rate = nan"), "limits.torque_rate[0]");
    expect_invalid(
        &with("position_lower = -0.1\nposition_upper = 0.1\nposition_margin = 0.2"),
        "limits.position_margin[0]",
    );
    // The default scenario starts near (-0.35, 0.97) rad: a range that
    // leaves out joint 1's start is refused at the initial error.
    let start = Scenario::from_toml(&with("position_lower = [0.0, -3.0]"), "test.toml").unwrap().build();
    let msg = start.map(|_| ()).unwrap_err().message();
    assert!(msg.contains("run.initial_error[0]") && msg.contains("outside its position limits"), "{msg}");
    // A reference faster than a kept speed limit leaves no room for a
    // terminal set inside the limits: refused at the controller.
    let slow = Scenario::from_toml(&with("velocity = 0.2"), "test.toml").unwrap().build();
    let msg = slow.map(|_| ()).unwrap_err().message();
    assert!(msg.contains("controller.") && msg.contains("no room within the limits"), "{msg}");
    // The stated limits and the margins reach the setup.
    let limits = |table: &str| match Scenario::from_toml(&with(table), "test.toml").unwrap().build().unwrap() {
        RobotSetup::TwoLink(setup) => setup.limits,
        _ => panic!("the paper's arm"),
    };
    let stated = limits("velocity = 4.0");
    assert_eq!(stated.velocity, nalgebra::Vector2::new(4.0, 4.0));
    assert!((stated.upper[1] - std::f64::consts::PI).abs() < 1e-15);
    assert!(stated.torque_rate.iter().chain(&stated.acceleration).all(|v| v.is_infinite()));
    let rated = limits("acceleration = 60.0\ntorque_rate = [300.0, 30.0]");
    assert_eq!(rated.acceleration, nalgebra::Vector2::new(60.0, 60.0));
    assert_eq!(rated.torque_rate, nalgebra::Vector2::new(300.0, 30.0));
    // A URDF path whose reference leaves the kept position range.
    let ur5 = std::fs::read_to_string(scenario_dir().join("ur5-circle.toml")).unwrap();
    let urdf = scenario_dir().join("robots/ur5_robot.urdf");
    let narrow = ur5
        .replace("robots/ur5_robot.urdf", &urdf.to_string_lossy())
        .replace("[path]", "[limits]\nposition_upper = [6.0, 6.0, 1.62, 6.0, 6.0, 6.0]\n\n[path]");
    let scenario = Scenario::from_toml(&narrow, "narrow.toml").unwrap_or_else(|e| panic!("{e}"));
    let msg = scenario.build().map(|_| ()).unwrap_err().message();
    assert!(msg.contains("narrow.toml") && msg.contains("t = ") && msg.contains("joint"), "{msg}");
}

/// `[approach]`: bad settings are errors at their key; with it the run
/// starts at rest, its reference begins with the approach, the run and the
/// settled window are longer by the approach, and the header's time adds
/// up; a start beyond the kept limits is refused at the approach.
#[test]
fn an_approach_is_checked_at_its_keys_and_lengthens_the_run() {
    let with = |table: &str| default_text().replace("[path]", &format!("[approach]\n{table}\n\n[path]"));
    expect_invalid(&with("speed_fraction = 1.5"), "approach.speed_fraction");
    expect_invalid(&with("speed_fraction = 0.0"), "approach.speed_fraction");
    expect_invalid(&with("acceleration = -1.0"), "approach.acceleration");
    assert!(matches!(Scenario::from_toml(&with("speed = 1.0"), "test.toml"), Err(ScenarioError::Parse { .. })));
    let RobotSetup::TwoLink(plain) = Scenario::from_toml(&default_text(), "test.toml").unwrap().build().unwrap() else {
        panic!("the paper's arm")
    };
    let RobotSetup::TwoLink(approached) = Scenario::from_toml(&with(""), "test.toml").unwrap().build().unwrap() else {
        panic!("the paper's arm")
    };
    let k = approached.reference.approach_steps();
    assert!(k > 10, "{k} steps");
    assert_eq!(approached.steps, plain.steps + k);
    let t = approached.reference.period();
    assert!(
        (approached.metric_settings.settling_window - plain.metric_settings.settling_window - k as f64 * t).abs()
            < 1e-12
    );
    assert_eq!(approached.initial_state.0, plain.initial_state.0);
    assert_eq!(approached.initial_state.1, nalgebra::Vector2::zeros());
    assert_eq!(&approached.reference.samples()[k..], plain.reference.samples());
    // Within the arm's limits but beyond the kept ones (0.01 rad margin).
    let edge = approached.limits.upper[1] - 0.005;
    let q0 = nalgebra::Vector2::new(approached.initial_state.0[0], edge);
    match approached.starting_at(q0) {
        Err(ScenarioError::Build { .. }) => {}
        other => panic!("expected a build error at the approach, got {:?}", other.map(|_| ())),
    }
}
