//! Sweeps end to end on a small inline scenario: results, resume after an
//! interruption, shards merged, and clear errors for bad sweep files.

use crate::Message;
use std::path::{Path, PathBuf};

use cesmpc_scenario::ScenarioError;
use cesmpc_sweep::{
    FieldError, FileError, Point, PointError, Sweep, SweepError, SweepFileError, merge, resume, run_points,
};

const SWEEP: &str = r#"
name = "small"
controllers = ["ctc", "ces"]

[scenario]
name = "tiny"
[scenario.arm]
model = "two-link"
m1 = 1.0
m2 = 0.25
l1 = 0.2
l2 = 0.2
g = 9.8
elbow = "positive"
[scenario.plant]
torque_limit = [10.0, 1.0]
[scenario.path]
shape = "circle"
center = [0.25, 0.05]
radius = 0.1
[scenario.timing]
ramp = 0.5
period = 5.0
[scenario.run]
sample_period = 0.002
duration = 0.1
initial_error = [0.03, -0.03]
[scenario.controller.ctc]
kp = 300
kd = 20
[scenario.controller.ces]
kind = "ces-mpc"
mode = "single"
[scenario.controller.unused]
kind = "ctc"
kp = 1
kd = 1

[[axis]]
field = "controller.ctc.kp"
values = [100, 300]

[[axis]]
field = "controller.ces.lambda"
linear = { from = 0.0, to = 2.0, count = 3 }
"#;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cesmpc-sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn sweep() -> Sweep {
    Sweep::from_toml(SWEEP, Path::new("small.toml")).unwrap()
}

/// Rows sorted by (point, controller), without the wall-clock columns.
fn deterministic_rows(path: &Path) -> Vec<Vec<String>> {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let head = reader.headers().unwrap().clone();
    let keep: Vec<usize> =
        (0..head.len()).filter(|&i| !head[i].starts_with("wall_time") && !head[i].starts_with("step_time")).collect();
    let mut rows: Vec<Vec<String>> =
        reader.records().map(|r| r.unwrap()).map(|r| keep.iter().map(|&i| r[i].to_owned()).collect()).collect();
    rows.sort_by(|a, b| (a[0].parse::<usize>().unwrap(), &a[3]).cmp(&(b[0].parse::<usize>().unwrap(), &b[3])));
    rows
}

fn run_all(s: &Sweep, points: &[&Point], path: &Path) {
    run_points(s, points, path, |_| {}).unwrap();
}

#[test]
fn grid_points_are_the_cartesian_product_in_a_fixed_order() {
    let s = sweep();
    assert_eq!(s.points.len(), 6);
    let text: Vec<String> = s.points.iter().map(|p| s.describe(p)).collect();
    assert_eq!(text[0], "controller.ctc.kp = 100, controller.ces.lambda = 0");
    assert_eq!(text[1], "controller.ctc.kp = 100, controller.ces.lambda = 1");
    assert_eq!(text[5], "controller.ctc.kp = 300, controller.ces.lambda = 2");
    // The point's scenario carries its values and only the chosen controllers.
    let scenario = s.scenario(&s.points[5]).unwrap();
    let names: Vec<&str> = scenario.controller_names();
    assert_eq!(names, ["ctc", "ces"]);
}

#[test]
fn a_sweep_runs_end_to_end_and_writes_one_row_per_point_and_controller() {
    let s = sweep();
    let dir = temp("e2e");
    let path = dir.join("results.csv");
    let points: Vec<&Point> = s.points.iter().collect();
    let totals = run_points(&s, &points, &path, |_| {}).unwrap();
    assert_eq!(totals.run, 6);
    assert_eq!(totals.failures, 0);
    // As written (on this test's threads): in point order, each point's
    // rows in the scenario's controller order.
    let mut reader = csv::Reader::from_path(&path).unwrap();
    let written: Vec<(usize, String)> =
        reader.records().map(|r| r.unwrap()).map(|r| (r[0].parse().unwrap(), r[3].to_owned())).collect();
    let expected: Vec<(usize, String)> = (0..6).flat_map(|p| [(p, "ctc".to_owned()), (p, "ces".to_owned())]).collect();
    assert_eq!(written, expected);
    let rows = deterministic_rows(&path);
    assert_eq!(rows.len(), 12);
    assert!(rows.iter().all(|r| r[4] == "ok"), "{rows:?}");
    // Sorted rows: (point 0, ces), (point 0, ctc), (point 1, ces), ...;
    // point 3 has kp = 300, point 1 lambda = 1.
    assert_eq!((rows[1][3].as_str(), rows[7][3].as_str()), ("ctc", "ctc"));
    assert_ne!(rows[1][7], rows[7][7], "kp changes the CTC result");
    assert_eq!(rows[1][7], rows[3][7], "lambda does not change the CTC result");
    assert_ne!(rows[0][7], rows[2][7], "lambda changes the CES-MPC result");
    let _ = std::fs::remove_dir_all(&dir);
}

/// An interrupted run (some points done, the last write cut in half) resumed
/// gives exactly the rows of an uninterrupted run, with no duplicates.
#[test]
fn resume_after_an_interruption_gives_the_uninterrupted_rows() {
    let s = sweep();
    let dir = temp("resume");
    let full = dir.join("full.csv");
    run_all(&s, &s.points.iter().collect::<Vec<_>>(), &full);
    let partial = dir.join("partial.csv");
    run_all(&s, &s.points.iter().take(3).collect::<Vec<_>>(), &partial);
    // A crash in the middle of the fourth point's write.
    let complete = std::fs::read_to_string(&partial).unwrap();
    let point3: Vec<String> =
        std::fs::read_to_string(&full).unwrap().lines().filter(|l| l.starts_with("3,")).map(String::from).collect();
    let mut text = complete.clone();
    text.push_str(&point3[0][..point3[0].len() / 2]);
    std::fs::write(&partial, text).unwrap();
    let done = resume(&partial, &s).unwrap();
    assert_eq!(done, [0, 1, 2]);
    // The same rows (resume writes them in point order), the torn one gone.
    let sorted = |t: &str| {
        let mut l: Vec<String> = t.lines().map(String::from).collect();
        l.sort();
        l
    };
    assert_eq!(sorted(&std::fs::read_to_string(&partial).unwrap()), sorted(&complete), "the torn row is gone");
    // Cut inside the last field of the point's last row: every row has all
    // its fields, but the point's write did not end.
    let mut text = complete.clone();
    text.push_str(&format!("{}\n{}", point3[0], &point3[1][..point3[1].len() - 1]));
    std::fs::write(&partial, text).unwrap();
    let done = resume(&partial, &s).unwrap();
    assert_eq!(done, [0, 1, 2]);
    let rest: Vec<&Point> = s.points.iter().filter(|p| done.binary_search(&p.index).is_err()).collect();
    run_all(&s, &rest, &partial);
    assert_eq!(deterministic_rows(&partial), deterministic_rows(&full));
    // Resuming a complete file runs nothing more.
    assert_eq!(resume(&partial, &s).unwrap().len(), 6);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn three_shards_merged_equal_the_unsharded_run() {
    let s = sweep();
    let dir = temp("shards");
    let full = dir.join("full.csv");
    run_all(&s, &s.points.iter().collect::<Vec<_>>(), &full);
    let shards: Vec<PathBuf> = (0..3).map(|k| dir.join(format!("shard{k}.csv"))).collect();
    for (k, path) in shards.iter().enumerate() {
        run_all(&s, &s.shard(k, 3).collect::<Vec<_>>(), path);
    }
    let merged = dir.join("merged.csv");
    let inputs: Vec<&Path> = shards.iter().map(PathBuf::as_path).collect();
    assert_eq!(merge(&inputs, &merged, 6).unwrap(), 6);
    assert_eq!(deterministic_rows(&merged), deterministic_rows(&full));
    // A missing shard or a duplicated one is refused.
    // Shard 2 of 3 holds points 2 and 5: both named.
    let missing = merge(&inputs[..2], &merged, 6).unwrap_err().message();
    assert!(missing.contains("2 points are missing (4 of 6 present): 2, 5"), "{missing}");
    let one_shard = merge(&inputs[..1], &merged, 6).unwrap_err().message();
    assert!(one_shard.contains("4 points are missing (2 of 6 present): 1-2, 4-5"), "{one_shard}");
    let dup = [inputs[0], inputs[0], inputs[1], inputs[2]];
    assert!(merge(&dup, &merged, 6).unwrap_err().message().contains("more than one"));
    // A shard with no results file yet (it never started) is its missing
    // points, like a partial one, and the message names the file.
    let absent = dir.join("absent.csv");
    let never = merge(&[inputs[0], &absent, inputs[2]], &merged, 6).unwrap_err().message();
    assert!(never.contains("2 points are missing (4 of 6 present): 1, 4"), "{never}");
    assert!(never.contains(&format!("the shard has not run) at {}", absent.display())), "{never}");
    // An input that cannot be read is that file's typed error, not text.
    let unreadable = dir.join("a-folder.csv");
    std::fs::create_dir_all(&unreadable).unwrap();
    match merge(&[inputs[0], &unreadable], &merged, 6) {
        Err(SweepError::ResultsFile { file, cause: FileError::Csv(e) }) => {
            assert_eq!(file, unreadable.display().to_string());
            assert!(e.is_io_error(), "{e}");
        }
        other => panic!("expected the unreadable shard's file error, got {other:?}"),
    }
    // A results file that cannot be written (its folder is missing) is the
    // system's error.
    let unwritable = dir.join("no-such-folder").join("merged.csv");
    match merge(&inputs, &unwritable, 6) {
        Err(SweepError::ResultsFile { cause: FileError::Io(e), .. }) => {
            assert_eq!(e.kind(), std::io::ErrorKind::NotFound);
        }
        other => panic!("expected the output's file error, got {other:?}"),
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn error(text: &str) -> String {
    let e = Sweep::from_toml(text, Path::new("bad.toml")).unwrap_err();
    assert!(!matches!(e, SweepError::Io { .. }));
    e.message()
}

#[test]
fn invalid_sweep_files_are_reported_before_anything_runs() {
    let with = |from: &str, to: &str| SWEEP.replacen(from, to, 1);
    let m = error(&with("name = \"small\"", "name = \"small\"\nthreads = 4"));
    assert!(m.contains("threads") && m.contains("bad.toml"), "{m}");
    let m = error(&with("field = \"controller.ctc.kp\"", "field = \"controller.ctcc.kp\""));
    assert!(m.contains("controller.ctcc") && m.contains("not in the base scenario") && m.contains("point 0"), "{m}");
    let m = error(&with("field = \"controller.ces.lambda\"", "field = \"controller.ces.lamda\""));
    assert!(m.contains("lamda") && m.contains("controller.ces.lamda = 0"), "{m}");
    let m = error(&with("values = [100, 300]", "values = []"));
    assert!(m.contains("controller.ctc.kp") && m.contains("no values"), "{m}");
    let m = error(&with("values = [100, 300]", "values = [100, \"fast\"]"));
    assert!(m.contains("not a finite number"), "{m}");
    let m = error(&with("values = [100, 300]", "values = [100, -300]"));
    assert!(m.contains("point 3") && m.contains("controller.ctc.kp = -300") && m.contains("kp"), "{m}");
    let m = error(&with("linear = { from = 0.0, to = 2.0, count = 3 }", "values = [1, 2]\nzip = \"g\"").replacen(
        "values = [100, 300]",
        "values = [1, 2, 3]\nzip = \"g\"",
        1,
    ));
    assert!(m.contains("same number of values"), "{m}");
    let m = error(&with("controllers = [\"ctc\", \"ces\"]", "controllers = [\"ctc\", \"cess\"]"));
    assert!(m.contains("cess"), "{m}");
    let no_axes = SWEEP[..SWEEP.find("[[axis]]").unwrap()].to_owned();
    let m = error(&no_axes);
    assert!(m.contains("at least one [[axis]]"), "{m}");
    // The name is the output folder under out/sweeps: never a path.
    for bad in ["..", ".", "../../up", "a/b"] {
        let m = error(&with("name = \"small\"", &format!("name = {bad:?}")));
        assert!(m.contains("`name`") && m.contains("output folder"), "{bad}: {m}");
    }
}

/// The causes are kept as data: the axis at fault, the point's scenario
/// error, the base scenario's io error, each reached by `Error::source()`
/// and located in the sweep file.
#[test]
fn a_refused_sweep_keeps_its_causes() {
    use std::error::Error;
    let with = |from: &str, to: &str| SWEEP.replacen(from, to, 1);
    let refused = |text: &str| Sweep::from_toml(text, Path::new("bad.toml")).unwrap_err();
    let axis_line =
        |text: &str, field: &str| text.lines().position(|l| l == format!("field = \"{field}\"")).unwrap() + 1;
    // A value the scenario refuses: the point names its axis; its source is
    // the scenario's typed error.
    let text = with("values = [100, 300]", "values = [100, -300]");
    match refused(&text) {
        SweepError::Point { point: 3, axis: Some(axis), location, cause: PointError::Scenario(e), .. } => {
            assert_eq!(axis, "controller.ctc.kp");
            assert_eq!(location.map(|l| l.line), Some(axis_line(&text, "controller.ctc.kp") as u32));
            assert!(matches!(*e, ScenarioError::Invalid { .. }), "{e:?}");
        }
        other => panic!("{other:?}"),
    }
    // A wrongly typed value (a horizon of 2.5) is found at its axis too.
    let text = with("field = \"controller.ces.lambda\"", "field = \"controller.ces.horizon\"");
    match refused(&text) {
        SweepError::Point { axis: Some(axis), cause: PointError::Scenario(e), location, .. } => {
            assert_eq!(axis, "controller.ces.horizon");
            assert!(location.is_some());
            assert!(matches!(*e, ScenarioError::Parse { .. }), "{e:?}");
        }
        other => panic!("{other:?}"),
    }
    // A path that is not in the base scenario.
    let text = with("field = \"controller.ctc.kp\"", "field = \"controller.ctcc.kp\"");
    let e = refused(&text);
    let SweepError::Point { cause: PointError::Field(field), axis, .. } = &e else { panic!("{e:?}") };
    assert!(matches!(**field, FieldError::Missing(_)) && axis.as_deref() == Some("controller.ctcc.kp"), "{e:?}");
    assert!(e.source().is_some_and(|s| s.downcast_ref::<PointError>().is_some()));
    // A base scenario that cannot be read: the chain ends at the io error.
    let e = refused("name = \"b\"\nbase = \"missing.toml\"\n[[axis]]\nfield = \"run.duration\"\nvalues = [1.0]\n");
    let mut last: &dyn Error = &e;
    while let Some(next) = last.source() {
        last = next;
    }
    assert!(last.downcast_ref::<std::io::Error>().is_some(), "{}", e.message());
    assert!(matches!(&e, SweepError::Parse { cause: SweepFileError::BaseUnreadable { .. }, .. }), "{e:?}");
}

#[test]
fn random_axes_are_seeded_and_log_ranges_are_geometric() {
    let text = SWEEP
        .replacen("values = [100, 300]", "random = { from = 100.0, to = 300.0, count = 4, seed = 7 }", 1)
        .replacen("linear = { from = 0.0, to = 2.0, count = 3 }", "log = { from = 0.01, to = 1.0, count = 3 }", 1);
    let a = Sweep::from_toml(&text, Path::new("r.toml")).unwrap();
    let b = Sweep::from_toml(&text, Path::new("r.toml")).unwrap();
    assert_eq!(a.points, b.points);
    let kp: Vec<f64> = a.axes[0].values.iter().map(|v| cesmpc_sweep::as_f64(v).unwrap()).collect();
    assert!(kp.iter().all(|&k| (100.0..=300.0).contains(&k)));
    let lambda: Vec<f64> = a.axes[1].values.iter().map(|v| cesmpc_sweep::as_f64(v).unwrap()).collect();
    assert!((lambda[1] - 0.1).abs() < 1e-12 && (lambda[2] - 1.0).abs() < 1e-12);
}

/// A sweep reads its base scenario's URDF file once, when it is loaded:
/// its points (validated at load, built and run later) take the chain that
/// was read, so they run after the file is gone. Checked to fail when a
/// point reads the file again (`Scenario::from_table` in `Sweep::scenario`).
#[test]
fn a_sweep_reads_its_urdf_file_once() {
    let dir = temp("urdf-once");
    let robots = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/robots/two_link.urdf");
    std::fs::copy(robots, dir.join("arm.urdf")).unwrap();
    let base = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper-urdf.toml"))
        .unwrap()
        .replace("robots/two_link.urdf", "arm.urdf")
        .replace("duration = 5.5 ", "duration = 0.1 ");
    std::fs::write(dir.join("base.toml"), base).unwrap();
    let text = "name = \"urdf-once\"\nbase = \"base.toml\"\ncontrollers = [\"ctc\", \"ces-mpc\"]\n\
                [[axis]]\nfield = \"controller.ctc.kp\"\nvalues = [100, 200, 300]\n";
    let sweep = Sweep::from_toml(text, &dir.join("sweep.toml")).unwrap_or_else(|e| panic!("{e}"));
    std::fs::remove_file(dir.join("arm.urdf")).unwrap();
    let rows: Vec<Vec<String>> = sweep.points.iter().flat_map(|p| cesmpc_sweep::run_point(&sweep, p)).collect();
    assert_eq!(rows.len(), 6, "{rows:?}");
    assert!(rows.iter().all(|r| r[3] != "error"), "a point read the file again: {rows:?}");
    // Reading it again would fail: the file is gone.
    assert!(cesmpc_scenario::Scenario::load(&dir.join("base.toml")).is_err());
}

#[test]
fn a_field_is_set_only_on_the_base_scenarios_tables() {
    use cesmpc_sweep::{FieldError, set_field};
    let mut table: toml::Table = toml::from_str("[plant]\nname = \"x\"\ndt = 0.002\n[plant.noise]\nq = 0.0\n").unwrap();
    set_field(&mut table, "plant.noise.q", toml::Value::Float(1e-4)).unwrap();
    set_field(&mut table, "plant.noise.qd", toml::Value::Float(1e-3)).unwrap();
    assert_eq!(table["plant"]["noise"]["q"].as_float(), Some(1e-4));
    assert_eq!(table["plant"]["noise"]["qd"].as_float(), Some(1e-3), "a leaf left at its default is added");
    let value = || toml::Value::Float(1.0);
    assert_eq!(set_field(&mut table, "plant.friction.a", value()), Err(FieldError::Missing("plant.friction".into())));
    assert_eq!(set_field(&mut table, "plant.dt.x", value()), Err(FieldError::NotATable("plant.dt".into())));
    assert_eq!(set_field(&mut table, "plant.name", value()), Err(FieldError::NotNumeric("plant.name".into())));
    assert_eq!(table["plant"]["name"].as_str(), Some("x"), "a refused field is left as it was");
}
