//! A path and a reference from the scenario schema's tables, without a
//! scenario, are the scenario's (bit for bit); the metrics of a log given as
//! arrays are the run's; the exact contour error of a circle is its closed
//! form; bad input is refused with the field named.

use crate::Message;
use std::path::PathBuf;

use cesmpc_scenario::ControllerRun;
use cesmpc_scenario::spec::{ApproachSpec, PerJoint};
use cesmpc_scenario::{
    ErasedPath, LogArrays, ReferenceArrays, ReferenceRecipe, Robot, RunsVisitor, Scenario, ScenarioError, Setup,
    SetupVisitor, log_metrics,
};
use cesmpc_sim::MetricSettings;

fn scenario_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

/// The scenario file's `[arm]`, `[path]`, `[timing]` and `[run]` as a
/// reference recipe table (a URDF file's path made absolute), with
/// `look_ahead` rows beyond the run.
fn recipe_of(file: &str, look_ahead: usize) -> toml::Table {
    let text = std::fs::read_to_string(scenario_dir().join(file)).unwrap();
    let scenario: toml::Table = toml::from_str(&text).unwrap();
    let mut recipe = toml::Table::new();
    for key in ["arm", "path", "timing"] {
        recipe.insert(key.into(), scenario[key].clone());
    }
    if let Some(toml::Value::String(urdf)) = recipe["arm"].get("file").cloned() {
        let absolute = scenario_dir().join(urdf).display().to_string();
        recipe["arm"].as_table_mut().unwrap().insert("file".into(), absolute.into());
    }
    let run = scenario["run"].as_table().unwrap();
    for key in ["sample_period", "duration", "singularity_margin"] {
        if let Some(v) = run.get(key) {
            recipe.insert(key.into(), v.clone());
        }
    }
    recipe.insert("look_ahead".into(), toml::Value::Integer(look_ahead as i64));
    recipe
}

/// A built scenario's reference as arrays and the look-ahead it has.
struct Arrays;

impl SetupVisitor for Arrays {
    type Output = (ReferenceArrays, usize);
    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) -> Self::Output {
        (ReferenceArrays::of(&setup.reference), setup.reference.len() - setup.steps - 1)
    }
}

#[test]
fn a_reference_from_tables_is_the_scenarios_bit_for_bit() {
    for file in ["paper-circle.toml", "line.toml", "ur5-circle.toml", "ur5-spline.toml", "paper-urdf.toml"] {
        let built = Scenario::load(&scenario_dir().join(file)).unwrap().build().unwrap();
        let (expected, look_ahead) = built.visit(Arrays);
        let recipe = ReferenceRecipe::from_table(recipe_of(file, look_ahead), "<test>").unwrap();
        let got = recipe.build().unwrap();
        assert_eq!(
            (got.joints, got.task_dimension, got.rows()),
            (expected.joints, expected.task_dimension, expected.rows())
        );
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for (name, a, b) in [
            ("q", &got.q, &expected.q),
            ("qd", &got.qd, &expected.qd),
            ("qdd", &got.qdd, &expected.qdd),
            ("position", &got.position, &expected.position),
            ("tangent", &got.tangent, &expected.tangent),
        ] {
            assert_eq!(bits(a), bits(b), "{file}: {name}");
        }
    }
}

/// A recipe's `start` gives the reference of a scenario with `[approach]`
/// from the same posture, bit for bit; an approach without a start is
/// refused.
#[test]
fn a_reference_with_a_start_is_the_scenarios_approach_bit_for_bit() {
    for (file, error) in [("paper-circle.toml", 0.4), ("ur5-real.toml", 0.3)] {
        let scenario = Scenario::load(&scenario_dir().join(file))
            .unwrap()
            .edited(|spec| {
                spec.approach = Some(ApproachSpec { speed_fraction: 0.4, acceleration: 2.0 });
                spec.run.initial_error = PerJoint(vec![error]);
            })
            .unwrap();
        let (expected, look_ahead) = scenario.build().unwrap().visit(Arrays);
        assert!(expected.approach_steps > 100, "{file}: {} steps", expected.approach_steps);
        let n = expected.joints;
        let first = &expected.q[expected.approach_steps * n..][..n];
        let start: Vec<toml::Value> = first.iter().map(|q| toml::Value::Float(q + error)).collect();
        let mut table = recipe_of(file, look_ahead);
        table.insert("start".into(), toml::Value::Array(start));
        let approach: toml::Table = toml::from_str("speed_fraction = 0.4\nacceleration = 2.0").unwrap();
        table.insert("approach".into(), toml::Value::Table(approach.clone()));
        let got = ReferenceRecipe::from_table(table.clone(), "<test>").unwrap().build().unwrap();
        assert_eq!(got, expected, "{file}");
        table.remove("start");
        match ReferenceRecipe::from_table(table, "<test>").unwrap().build() {
            Err(ScenarioError::Invalid { field, .. }) => assert_eq!(field.to_string(), "start"),
            other => panic!("{file}: expected an error at `start`, got {other:?}"),
        }
    }
}

/// The metrics of every run, from the log's arrays, equal the run's own.
struct FromArrays;

impl RunsVisitor for FromArrays {
    type Output = ();
    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(
        self,
        setup: &Setup<R, N, D>,
        runs: &[ControllerRun<N, D>],
    ) {
        let reference = ReferenceArrays::of(&setup.reference);
        let path = if D == 2 {
            ErasedPath::Planar(downcast(setup.path.clone()))
        } else {
            ErasedPath::Spatial(downcast(setup.path.clone()))
        };
        for run in runs {
            let flat = |f: &dyn Fn(&cesmpc_sim::LogRow<N, D>) -> Vec<f64>| -> Vec<f64> {
                run.log.rows.iter().flat_map(f).collect()
            };
            let q = flat(&|r| r.q.as_slice().to_vec());
            let position = flat(&|r| r.position.as_slice().to_vec());
            let tau = flat(&|r| r.tau.as_slice().to_vec());
            let step_time = flat(&|r| vec![r.step_time]);
            let saturated: Vec<bool> = run.log.rows.iter().map(|r| r.saturated).collect();
            let log = LogArrays {
                q: &q,
                position: &position,
                tau: Some(&tau),
                saturated: Some(&saturated),
                step_time: Some(&step_time),
            };
            let got = log_metrics(&log, &reference, &path, &setup.metric_settings).unwrap();
            let expected = run.metrics.named_values();
            assert_eq!(got.len(), expected.len());
            for ((name, a), (expected_name, b)) in got.iter().zip(&expected) {
                assert_eq!(name, expected_name);
                if name.contains("_limit_") {
                    // No speeds and no limits come with the arrays.
                    assert!(a.is_nan(), "{name} = {a}");
                    continue;
                }
                assert!(a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()), "{}: {name} {a} != {b}", run.name);
            }
        }
    }
}

/// The setup's path as the dimension `E` the caller knows it has.
fn downcast<const D: usize, const E: usize>(
    path: std::sync::Arc<dyn cesmpc_contour::Path<D>>,
) -> std::sync::Arc<dyn cesmpc_contour::Path<E>> {
    let any: Box<dyn std::any::Any> = Box::new(path);
    *any.downcast::<std::sync::Arc<dyn cesmpc_contour::Path<E>>>().expect("the same dimension")
}

#[test]
fn the_metrics_of_a_log_given_as_arrays_are_the_runs() {
    for file in ["paper-circle.toml", "ur5-circle.toml"] {
        let built = Scenario::load(&scenario_dir().join(file)).unwrap().build().unwrap();
        built.run_all_visit(FromArrays).unwrap();
    }
}

fn path(text: &str) -> Result<ErasedPath, ScenarioError> {
    ErasedPath::from_table(toml::from_str(text).unwrap(), "<test>")
}

/// The exact contour error of a circle is `| |p - c| - r |`, and the
/// nearest parameter is the point's angle; a placed circle is in space.
#[test]
fn the_contour_error_of_a_circle_is_its_closed_form() {
    let circle = path("shape = \"circle\"\ncenter = [0.3, 0.1]\nradius = 0.05\nstart_angle = 0.5\n").unwrap();
    assert_eq!((circle.dimension(), circle.is_closed()), (2, true));
    let points: Vec<f64> = (0..50)
        .flat_map(|i| {
            let (angle, r) = (0.37 * i as f64, 0.02 + 0.002 * i as f64);
            [0.3 + r * angle.cos(), 0.1 + r * angle.sin()]
        })
        .collect();
    let (errors, params) = circle.nearest(&points, 4096).unwrap();
    for (i, (e, s)) in errors.iter().zip(&params).enumerate() {
        let (angle, r) = (0.37 * i as f64, 0.02 + 0.002 * i as f64);
        assert!((e - (r - 0.05f64).abs()).abs() < 1e-12, "point {i}: {e}");
        let expected = ((angle - 0.5) / std::f64::consts::TAU).rem_euclid(1.0);
        // The distance is flat at its minimum: its parameter is found to
        // about the square root of the rounding error (measured 2.4e-9).
        let gap = (s - expected).abs();
        assert!(gap.min(1.0 - gap) < 1e-7, "point {i}: s {s}, expected {expected}");
    }
    let d = circle.points(&[0.0, 0.25]);
    assert!((d[0] - (0.3 + 0.05 * 0.5f64.cos())).abs() < 1e-15 && (d[3] - (0.1 + 0.05 * 0.5f64.cos())).abs() < 1e-15);
    let t = circle.unit_tangents(&[0.0]);
    assert!((t[0] + 0.5f64.sin()).abs() < 1e-15 && (t[1] - 0.5f64.cos()).abs() < 1e-15);
    let placed = path(
        "shape = \"circle\"\ncenter = [0.0, 0.0]\nradius = 0.1\n[plane]\norigin = [0.5, 0.0, 0.3]\n\
         normal = [1.0, 0.0, 0.0]\nx_direction = [0.0, 1.0, 0.0]\n",
    )
    .unwrap();
    assert_eq!(placed.dimension(), 3);
    let (errors, _) = placed.nearest(&[0.5, 0.0, 0.3, 0.6, 0.1, 0.3], 1024).unwrap();
    assert!((errors[0] - 0.1).abs() < 1e-12 && (errors[1] - 0.1).abs() < 1e-12, "{errors:?}");
}

#[test]
fn bad_paths_references_and_logs_are_refused_naming_the_field() {
    let message = |e: ScenarioError| e.message();
    assert!(
        message(path("shape = \"circle\"\ncenter = [0.3, 0.1]\nradius = -1.0\n").err().unwrap())
            .contains("path.radius")
    );
    assert!(message(path("shape = \"square\"\n").err().unwrap()).contains("square"));
    let circle = path("shape = \"circle\"\ncenter = [0.3, 0.1]\nradius = 0.05\n").unwrap();
    assert!(message(circle.nearest(&[0.1, 0.2, 0.3], 4096).unwrap_err()).contains("rows of 2"));
    assert!(message(circle.nearest(&[0.1, f64::NAN], 4096).unwrap_err()).contains("finite"));
    assert!(message(circle.nearest(&[0.1, 0.1], 8).unwrap_err()).contains("path_resolution"));
    let mut table = recipe_of("paper-circle.toml", 10);
    table.insert("duration".into(), toml::Value::Float(-1.0));
    assert!(message(ReferenceRecipe::from_table(table, "<test>").unwrap().build().unwrap_err()).contains("duration"));
    let mut table = recipe_of("paper-circle.toml", 10);
    table.insert("horizon".into(), toml::Value::Integer(3));
    assert!(message(ReferenceRecipe::from_table(table, "<test>").unwrap_err()).contains("horizon"));
    let mut table = recipe_of("paper-circle.toml", 10);
    table["path"].as_table_mut().unwrap().insert("radius".into(), toml::Value::Float(1.0));
    let unreachable = ReferenceRecipe::from_table(table, "<test>").unwrap().build().unwrap_err();
    assert!(matches!(unreachable, ScenarioError::Build { .. }), "{unreachable}");
    let mut table = recipe_of("ur5-circle.toml", 10);
    table["arm"].as_table_mut().unwrap().insert("tip".into(), "no_such_link".into());
    assert!(
        message(ReferenceRecipe::from_table(table, "<test>").unwrap().build().unwrap_err()).contains("no_such_link")
    );

    let reference = ReferenceRecipe::from_table(recipe_of("paper-circle.toml", 0), "<test>").unwrap().build().unwrap();
    let settings = MetricSettings { settling_window: 1.0, contour_tolerance: 1e-3, path_resolution: 4096 };
    let rows = reference.rows();
    let (q, position) = (&reference.q[..], &reference.position[..]);
    let metrics = log_metrics(&log(q, position), &reference, &circle_of_paper(), &settings).unwrap();
    let value = |name: &str| metrics.iter().find(|(n, _)| n == name).unwrap().1;
    // The reference itself is on the path: its error is the distance's
    // floor (measured 2.8e-12 m; the minimum is flat, so its parameter is
    // found to about the square root of the rounding error).
    assert!(value("contour_max [m]") < 1e-10, "the reference itself is on the path: {}", value("contour_max [m]"));
    assert!(value("tau1_max [N m]").is_nan() && value("step_time_p50 [s]").is_nan(), "what the log lacks is NaN");
    let too_long: Vec<f64> = q.iter().chain(&q[..2]).copied().collect();
    let e = log_metrics(&log(&too_long, position), &reference, &circle_of_paper(), &settings).unwrap_err();
    assert!(message(e).contains(&format!("1 to {rows} rows")));
    let e = log_metrics(&log(q, &position[1..]), &reference, &circle_of_paper(), &settings).unwrap_err();
    assert!(message(e).contains("log.position"));
    // One joint is not an arm the project builds: refused with the range.
    let first: Vec<f64> = q.iter().step_by(2).copied().collect();
    let one =
        ReferenceArrays { joints: 1, q: first.clone(), qd: first.clone(), qdd: first.clone(), ..reference.clone() };
    let e = log_metrics(&log(&first, position), &one, &circle_of_paper(), &settings).unwrap_err();
    let m = message(e);
    assert!(m.contains("needs 2..=7 joints"), "{m}");
    let spatial = path(
        "shape = \"spatial-circle\"\ncenter = [0.5, 0.0, 0.3]\nnormal = [1.0, 0.0, 0.0]\nradius = 0.1\n\
                        start_direction = [0.0, 0.0, 1.0]\n",
    )
    .unwrap();
    let e = log_metrics(&log(q, position), &reference, &spatial, &settings).unwrap_err();
    assert!(message(e).contains("the path has 3 coordinates"));
    let coarse = MetricSettings { path_resolution: 4, ..settings };
    let e = log_metrics(&log(q, position), &reference, &circle_of_paper(), &coarse).unwrap_err();
    assert!(message(e).contains("path_resolution"));
}

/// A log of positions only.
fn log<'a>(q: &'a [f64], position: &'a [f64]) -> LogArrays<'a> {
    LogArrays { q, position, tau: None, saturated: None, step_time: None }
}

fn circle_of_paper() -> ErasedPath {
    let text = std::fs::read_to_string(scenario_dir().join("paper-circle.toml")).unwrap();
    let scenario: toml::Table = toml::from_str(&text).unwrap();
    ErasedPath::from_table(scenario["path"].as_table().unwrap().clone(), "<test>").unwrap()
}
