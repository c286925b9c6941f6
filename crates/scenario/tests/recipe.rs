//! A controller built from a recipe (arm and controller tables, no
//! scenario) is the scenario's controller: the same torques, step for step;
//! bad recipes are refused with the field named.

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
        scenario.spec.controller.0.iter().map(|(n, _)| n.clone()).zip(setup.controllers().unwrap())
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
    let e = build::<2, 2>(&recipe(&planar).unwrap(), None).err().unwrap().to_string();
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
        let msg = e.to_string();
        assert!(msg.contains(needle) && msg.contains("<test>"), "{needle}: {msg}");
    }
    let recipe_dual = recipe(&format!("{limit}{PAPER_ARM}{dual}")).unwrap();
    let (q, short) = (vec![0.5; 6], vec![0.0; 5]);
    let e = build::<2, 2>(&recipe_dual, Some(JointSamples { columns: 2, q: &q, qd: &short, qdd: &q })).err().unwrap();
    assert!(e.to_string().contains("`reference.qd`"), "{e}");
    let e = build::<2, 2>(&recipe_dual, Some(JointSamples { columns: 3, q: &q, qd: &q, qdd: &q })).err().unwrap();
    assert!(e.to_string().contains("`reference.q`"), "{e}");
    let nan = vec![f64::NAN; 6];
    let e = build::<2, 2>(&recipe_dual, Some(JointSamples { columns: 2, q: &q, qd: &q, qdd: &nan })).err().unwrap();
    assert!(e.to_string().contains("`reference.qdd`") && e.to_string().contains("finite"), "{e}");
    let e = recipe(&format!("{limit}{PAPER_ARM}[controller]\nkind = \"mpc\"\nhorizn = 3\n")).unwrap_err();
    assert!(matches!(e, ScenarioError::Parse { .. }) && e.to_string().contains("horizn"), "{e}");
}
