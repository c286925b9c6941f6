//! A controller built from a recipe (arm and controller tables, no
//! scenario) is the scenario's controller: the same torques, step for step;
//! bad recipes are refused with the field named.

use crate::Message;
use std::any::Any;
use std::path::PathBuf;

use cesmpc_scenario::{
    BoxedController, ControllerRecipe, ControllerVisitor, JointSamples, RobotSetup, Scenario, ScenarioError,
};

fn scenario_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

/// Keeps the built controller, whatever its joints.
struct Keep;

impl ControllerVisitor for Keep {
    type Output = Box<dyn Any>;
    fn visit<const N: usize, const D: usize>(self, controller: BoxedController<N, D>) -> Self::Output {
        Box::new(controller)
    }
}

fn recipe(text: &str) -> Result<ControllerRecipe, ScenarioError> {
    ControllerRecipe::from_table(toml::from_str(text).unwrap(), "<test>")
}

fn build<const N: usize, const D: usize>(
    recipe: &ControllerRecipe,
    reference: Option<JointSamples<'_>>,
) -> Result<BoxedController<N, D>, ScenarioError> {
    let built = recipe.build(reference, Keep)?;
    Ok(*built.downcast::<BoxedController<N, D>>().expect("typed by the arm"))
}

const PAPER_ARM: &str = r#"
[arm]
model = "two-link"
m1 = 1.0
m2 = 0.25
l1 = 0.2
l2 = 0.2
g = 9.8
"#;

/// Every controller of `paper-circle`, built from a recipe with the same
/// tables (the dual and terminal modes designed over the scenario's joint
/// reference), gives the scenario's run: the same torques, bit for bit.
#[test]
fn a_recipe_builds_the_scenarios_controller() {
    let path = scenario_dir().join("paper-circle.toml");
    let scenario = Scenario::load(&path).unwrap();
    let RobotSetup::TwoLink(setup) = scenario.build().unwrap() else { panic!("two-link") };
    let text = std::fs::read_to_string(&path).unwrap();
    let table: toml::Table = toml::from_str(&text).unwrap();
    let controllers = table["controller"].as_table().unwrap();
    let flat = |f: fn(&cesmpc_control::ReferenceSample<2, 2>) -> [f64; 2]| -> Vec<f64> {
        setup.reference.samples().iter().flat_map(f).collect()
    };
    let (q, qd, qdd) = (flat(|s| s.q.into()), flat(|s| s.qd.into()), flat(|s| s.qdd.into()));
    let reference = JointSamples { columns: 2, q: &q, qd: &qd, qdd: &qdd };
    let mut compared = Vec::new();
    for (name, mut from_scenario) in
        scenario.controller_names().into_iter().map(str::to_owned).zip(setup.controllers().unwrap())
    {
        let mut controller = controllers[&name].as_table().unwrap().clone();
        controller.entry("kind").or_insert_with(|| toml::Value::String(name.clone()));
        let mut table: toml::Table = toml::from_str(PAPER_ARM).unwrap();
        table.insert("torque_limit".into(), toml::Value::Array(vec![10.0.into(), 1.0.into()]));
        table.insert("name".into(), name.clone().into());
        table.insert("controller".into(), controller.into());
        let recipe = ControllerRecipe::from_table(table, "<test>").unwrap();
        let mut from_recipe = build::<2, 2>(&recipe, Some(reference)).unwrap();
        assert_eq!(from_recipe.name(), name);
        let expected = setup.run(from_scenario.as_mut()).unwrap();
        let got = setup.run(from_recipe.as_mut()).unwrap();
        let torques =
            |run: &cesmpc_scenario::ControllerRun<2, 2>| run.log.rows.iter().map(|r| r.tau_command).collect::<Vec<_>>();
        assert_eq!(got.log.rows.len(), expected.log.rows.len(), "{name}");
        assert_eq!(torques(&got), torques(&expected), "{name}");
        compared.push(name);
    }
    for kind in ["ces-mpc-dual", "ces-mpc", "ces-mpc-single", "mpc", "ctc", "mpc33-printed"] {
        assert!(compared.iter().any(|n| n == kind), "{kind} not compared: {compared:?}");
    }
}

#[test]
fn a_urdf_recipe_takes_the_files_efforts_and_two_joint_chains_need_a_plane() {
    let urdf = scenario_dir().join("robots/ur5_robot.urdf").display().to_string();
    let ur5 = recipe(&format!(
        "[arm]\nmodel = \"urdf\"\nfile = \"{urdf}\"\nbase = \"base_link\"\ntip = \"tool0\"\n\
         [controller]\nkind = \"mpc\"\nhorizon = 5\n"
    ))
    .unwrap();
    let mut mpc = build::<6, 3>(&ur5, None).unwrap();
    assert_eq!(mpc.name(), "mpc");
    assert!(mpc.set_torque_limit(&nalgebra::SVector::<f64, 6>::repeat(1.0)).is_ok());

    let two = scenario_dir().join("robots/two_link.urdf").display().to_string();
    let planar = format!(
        "[arm]\nmodel = \"urdf\"\nfile = \"{two}\"\nbase = \"base\"\ntip = \"tip\"\n\
         [controller]\nkind = \"ctc\"\nkp = 300\nkd = 20\n"
    );
    let e = build::<2, 2>(&recipe(&planar).unwrap(), None).err().unwrap().message();
    assert!(e.contains("`plane`") && e.contains("<test>"), "{e}");
    let with_plane = format!("{planar}[plane]\norigin = [0, 0, 0]\nnormal = [0, 0, 1]\nx_direction = [1, 0, 0]\n");
    build::<2, 2>(&recipe(&with_plane).unwrap(), None).unwrap();
}

#[test]
fn bad_recipes_are_refused_naming_the_field() {
    let dual = "[controller]\nkind = \"ces-mpc\"\nmode = \"dual\"\n";
    let limit = "torque_limit = [10.0, 1.0]\n";
    let cases = [
        (format!("{limit}{PAPER_ARM}{dual}"), "`reference`"),
        (format!("{PAPER_ARM}[controller]\nkind = \"ctc\"\nkp = 300\nkd = 20\n"), "`torque_limit`"),
        (format!("torque_limit = [10.0, -1.0]\n{PAPER_ARM}[controller]\nkind = \"mpc\"\n"), "`torque_limit[1]`"),
        (format!("torque_limit = [1.0, 2.0, 3.0]\n{PAPER_ARM}[controller]\nkind = \"mpc\"\n"), "`torque_limit`"),
        (format!("sample_period = 0.0\n{limit}{PAPER_ARM}[controller]\nkind = \"mpc\"\n"), "`sample_period`"),
        (format!("{limit}{PAPER_ARM}[controller]\nkind = \"mpc\"\nq1 = -1.0\n"), "`controller.q1"),
        (format!("{limit}{PAPER_ARM}[controller]\nkind = \"mpc\"\nhorizon = 501\n"), "`controller.horizon`"),
        (format!("{limit}{}[controller]\nkind = \"mpc\"\n", PAPER_ARM.replace("m1 = 1.0", "m1 = 0.0")), "`arm.m1`"),
        (
            format!(
                "{limit}{PAPER_ARM}[controller]\nkind = \"mpc\"\n[plane]\norigin = [0, 0, 0]\nnormal = [0, 0, 1]\nx_direction = [1, 0, 0]\n"
            ),
            "`plane`",
        ),
    ];
    for (text, needle) in cases {
        let e = build::<2, 2>(&recipe(&text).unwrap(), None).err().unwrap_or_else(|| panic!("{needle} accepted"));
        assert!(matches!(e, ScenarioError::Invalid { .. }), "{needle}: {e}");
        let msg = e.message();
        assert!(msg.contains(needle) && msg.contains("<test>"), "{needle}: {msg}");
    }
    let recipe_dual = recipe(&format!("{limit}{PAPER_ARM}{dual}")).unwrap();
    let (q, short) = (vec![0.5; 6], vec![0.0; 5]);
    let e = build::<2, 2>(&recipe_dual, Some(JointSamples { columns: 2, q: &q, qd: &short, qdd: &q })).err().unwrap();
    assert!(e.message().contains("`reference.qd`"), "{e}");
    let e = build::<2, 2>(&recipe_dual, Some(JointSamples { columns: 3, q: &q, qd: &q, qdd: &q })).err().unwrap();
    assert!(e.message().contains("`reference.q`"), "{e}");
    let nan = vec![f64::NAN; 6];
    let e = build::<2, 2>(&recipe_dual, Some(JointSamples { columns: 2, q: &q, qd: &q, qdd: &nan })).err().unwrap();
    assert!(e.message().contains("`reference.qdd`") && e.message().contains("finite"), "{e}");
    let e = build::<2, 2>(
        &recipe(&format!("{limit}{PAPER_ARM}[limits]\nvelocity = [1.0, -1.0]\n[controller]\nkind = \"mpc\"\n"))
            .unwrap(),
        None,
    )
    .err()
    .unwrap();
    assert!(e.message().contains("`limits.velocity[1]`"), "{e}");
    let e = recipe(&format!("{limit}{PAPER_ARM}[controller]\nkind = \"mpc\"\nhorizn = 3\n")).unwrap_err();
    assert!(matches!(e, ScenarioError::Parse { .. }) && e.message().contains("horizn"), "{e}");
}

/// A recipe's `[limits]` replaces the arm's limits the controller keeps:
/// with the two-link arm's stated 2π rad/s the MPC follows the paper's
/// circle as without limits; with a speed limit of 0.05 rad/s its torques
/// change (the rows bind) and its predicted speeds stay within.
#[test]
fn a_recipes_limits_are_the_ones_its_controller_keeps() {
    let (q, qd, qdd) = paper_reference();
    let text = |limits: &str| format!("torque_limit = [10.0, 1.0]\n{PAPER_ARM}{limits}[controller]\nkind = \"mpc\"\n");
    let run = |limits: &str| torques(&mut build::<2, 2>(&recipe(&text(limits)).unwrap(), None).unwrap(), &q, &qd, &qdd);
    let stated = run("");
    assert_eq!(stated, run("[limits]\nvelocity = 6.283185307179586\n"));
    assert_eq!(stated, run("[limits]\nposition_lower = -inf\nposition_upper = inf\nvelocity = inf\n"));
    assert_ne!(stated, run("[limits]\nvelocity = 0.05\n"));
}

/// The paper circle's joint reference as `(q, qd, qdd)` rows.
fn paper_reference() -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let scenario = Scenario::load(&scenario_dir().join("paper-circle.toml")).unwrap();
    let RobotSetup::TwoLink(setup) = scenario.build().unwrap() else { panic!("two-link") };
    let flat = |f: fn(&cesmpc_control::ReferenceSample<2, 2>) -> [f64; 2]| -> Vec<f64> {
        setup.reference.samples().iter().flat_map(f).collect()
    };
    (flat(|s| s.q.into()), flat(|s| s.qd.into()), flat(|s| s.qdd.into()))
}

/// Steps `controller` 300 times from a state off the reference and returns
/// its torques.
fn torques(controller: &mut BoxedController<2, 2>, q: &[f64], qd: &[f64], qdd: &[f64]) -> Vec<[f64; 2]> {
    use cesmpc_control::{JointState, ReferenceSample, ReferenceWindow};
    use nalgebra::Vector2;
    let sample = |k: usize| {
        let v = |a: &[f64]| Vector2::new(a[2 * k], a[2 * k + 1]);
        let arm =
            cesmpc_model::TwoLinkArm::new(cesmpc_model::TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 })
                .unwrap();
        ReferenceSample {
            q: v(q),
            qd: v(qd),
            qdd: v(qdd),
            position: cesmpc_model::Kinematics::position(&arm, &v(q)),
            tangent: Vector2::new(0.0, 1.0),
        }
    };
    let len = controller.window_len();
    (0..300)
        .map(|k| {
            let window: Vec<_> = (k..k + len).map(sample).collect();
            let state = JointState { q: sample(k).q + Vector2::new(0.01, -0.01), qd: sample(k).qd };
            controller.step(k, &state, &ReferenceWindow::new(&window).unwrap()).unwrap().torque.into()
        })
        .collect()
}

/// A terminal set designed once gives the dual- and the terminal-mode
/// controller the torques of designing it in place, bit for bit, also after
/// a round trip through JSON; a set designed for something else, a
/// controller that takes none and a malformed file are refused.
#[test]
fn a_designed_terminal_set_is_reused_saved_and_loaded() {
    use cesmpc_scenario::TerminalSet;
    let (q, qd, qdd) = paper_reference();
    let reference = JointSamples { columns: 2, q: &q, qd: &qd, qdd: &qdd };
    let with = |controller: &str| {
        recipe(&format!("torque_limit = [10.0, 1.0]\n{PAPER_ARM}[controller]\nkind = \"ces-mpc\"\n{controller}"))
            .unwrap()
    };
    let (terminal, dual) = (with("mode = \"terminal\"\n"), with("mode = \"dual\"\n"));
    let set = terminal.design_terminal_set(reference).unwrap();
    assert_eq!((set.joints, set.reference_samples, set.p.len(), set.h.len()), (2, q.len() / 2, 4, 2));
    let loaded = TerminalSet::from_json(&set.to_json(), "<json>").unwrap();
    assert_eq!(loaded, set, "JSON gives back the same bits");
    for recipe in [&terminal, &dual] {
        let designed = build::<2, 2>(recipe, Some(reference)).unwrap();
        let given = recipe.build_with_terminal_set(&loaded, Keep).unwrap();
        let mut given = *given.downcast::<BoxedController<2, 2>>().unwrap();
        let mut designed = designed;
        assert_eq!(torques(&mut given, &q, &qd, &qdd), torques(&mut designed, &q, &qd, &qdd));
    }

    let refused = |recipe: &ControllerRecipe, set: &TerminalSet| match recipe.build_with_terminal_set(set, Keep) {
        Ok(_) => panic!("accepted"),
        Err(e) => e.message(),
    };
    for (controller, field) in [
        ("mode = \"dual\"\nq1 = 20.0\n", "terminal_set.q1"),
        ("mode = \"dual\"\nterminal_design = \"lqr\"\n", "terminal_set.design"),
        ("mode = \"single\"\n", "`terminal_set`"),
    ] {
        let e = refused(&with(controller), &set);
        assert!(e.contains(field), "{field}: {e}");
    }
    let lower =
        recipe(&format!("torque_limit = [10.0, 0.5]\n{PAPER_ARM}[controller]\nkind = \"ces-mpc\"\nmode = \"dual\"\n"))
            .unwrap();
    assert!(refused(&lower, &set).contains("terminal_set.torque_limit"));
    let e = with("mode = \"single\"\n").design_terminal_set(reference).unwrap_err().message();
    assert!(e.contains("controller.mode"), "{e}");

    let mut not_spd = set.clone();
    not_spd.p[0][0] = -1.0;
    let e = TerminalSet::from_json(&not_spd.to_json(), "<json>").unwrap_err().message();
    assert!(e.contains("terminal_set.p") && e.contains("positive definite"), "{e}");
    let mut short_h = set.clone();
    short_h.h.pop();
    assert!(TerminalSet::from_json(&short_h.to_json(), "<json>").unwrap_err().message().contains("terminal_set.h"));
    let future = set.to_json().replace("\"format\": 1", "\"format\": 2");
    assert!(TerminalSet::from_json(&future, "<json>").unwrap_err().message().contains("format 2"));
    let unknown = set.to_json().replacen('{', "{\"extra\": 1,", 1);
    assert!(matches!(TerminalSet::from_json(&unknown, "<json>"), Err(ScenarioError::Parse { .. })));
}
