//! The replay's data against the scene and the runs it was made of.

use cesmpc_replay::{AtLimit, ReplayError, Run, Scene};
use cesmpc_scenario::{Robot, Scenario, Setup, SetupVisitor};
use serde_json::Value;

/// A one-joint arm of 1 m turning about z; a joint is at its limit beyond
/// 1 rad/s; the contour error is the joint angle in mm (to tell it apart).
struct Pendulum;

impl Scene for Pendulum {
    fn joints(&self) -> usize {
        1
    }
    fn plane_normal(&self) -> Option<[f64; 3]> {
        Some([0.0, 0.0, 1.0])
    }
    fn skeleton(&self, q: &[f64]) -> Vec<[f64; 3]> {
        vec![[0.0; 3], [0.0; 3], [q[0].cos(), q[0].sin(), 0.0]]
    }
    fn path(&self) -> Vec<[f64; 3]> {
        (0..=1000).map(|i| self.skeleton(&[f64::from(i) * 1e-3])[2]).collect()
    }
    fn tolerance(&self) -> f64 {
        2e-3
    }
    fn at_limit(&self, _joint: usize, _q: f64, qd: f64) -> AtLimit {
        AtLimit { position: false, speed: qd.abs() >= 1.0 }
    }
    fn contour_errors(&self, q: &[f64]) -> Vec<f64> {
        q.iter().map(|q| q * 1e-3).collect()
    }
}

/// A pendulum's run of `steps` at 2 ms, `q = t`, speeding up from 0.
fn swing(steps: usize, contour_error: Option<Vec<f64>>) -> Run {
    let t: Vec<f64> = (0..steps).map(|k| k as f64 * 0.002).collect();
    Run {
        name: "swing".into(),
        color: [1, 2, 3],
        q: t.clone(),
        qd: t.iter().map(|t| 2.0 * t).collect(),
        contour_error,
        t,
    }
}

/// The JSON data of a replay's HTML.
fn data(html: &str) -> Value {
    let start = html.find("id=\"replay-data\">").expect("the replay's data") + "id=\"replay-data\">".len();
    let end = start + html[start..].find("</script>").expect("the data's end");
    serde_json::from_str(&html[start..end]).expect("the data is JSON")
}

fn integers(v: &Value) -> Vec<i64> {
    v.as_array().expect("an array").iter().map(|x| x.as_i64().expect("an integer")).collect()
}

/// Each frame is the run's logged step: its time, the scene's skeleton of
/// its joint positions, its errors (the run's own, or the scene's where the
/// run has none), and a bit for a joint at its limit.
#[test]
fn the_frames_are_the_logged_steps_of_the_scene() {
    let steps = 1000;
    let own: Vec<f64> = (0..steps).map(|k| k as f64 * 1e-6).collect();
    for errors in [Some(own.clone()), None] {
        let html = cesmpc_replay::section(&Pendulum, &[swing(steps, errors.clone())]).unwrap();
        let data = data(&html);
        let run = &data["runs"][0];
        let (kept, unit) = (cesmpc_replay::frames(steps), data["unit"].as_f64().unwrap());
        assert_eq!(run["name"], "swing");
        assert_eq!(run["color"], "#010203");
        assert_eq!(integers(&run["t"]), kept.iter().map(|&k| 2 * k as i64).collect::<Vec<_>>());
        let points = integers(&run["points"]);
        assert_eq!(points.len(), kept.len() * 3 * 3);
        let mut limits = Vec::new();
        for (f, &k) in kept.iter().enumerate() {
            let q = k as f64 * 0.002;
            let tip = &points[f * 9 + 6..f * 9 + 9];
            assert!((tip[0] as f64 * unit - q.cos()).abs() <= unit, "frame {f}");
            assert!((tip[1] as f64 * unit - q.sin()).abs() <= unit, "frame {f}");
            let error_m = errors.as_ref().map_or(q * 1e-3, |e| e[k]);
            assert_eq!(run["error_um"][f].as_i64().unwrap(), (error_m * 1e6).round() as i64, "frame {f}");
            if 2.0 * q >= 1.0 {
                limits.extend([f as i64, 0, 2]);
            }
        }
        assert!(!limits.is_empty());
        assert_eq!(integers(&run["limits"]), limits);
        assert_eq!(data["joints"], 1);
        assert_eq!(data["normal"], serde_json::json!([0, 0, 1]));
        assert_eq!(data["tolerance_um"], 2000);
        // The path, decimated, keeps its last point.
        let path = integers(&data["path"]);
        assert_eq!(path[path.len() - 3..], [(1f64.cos() / unit).round() as i64, (1f64.sin() / unit).round() as i64, 0]);
    }
}

/// Columns that do not match the steps, a time that is not finite or goes
/// back, are refused with the run and the column named; so is no run.
#[test]
fn a_run_of_wrong_columns_is_refused_by_name() {
    let mut short = swing(10, None);
    short.qd.pop();
    let e = cesmpc_replay::section(&Pendulum, &[short]).unwrap_err();
    assert_eq!(
        e,
        ReplayError::Length { run: "swing".into(), column: "qd", found: 9, steps: 10, joints: 1, expected: 10 }
    );
    assert!(e.to_string().contains("run `swing`: qd has 9 values"), "{e}");
    let e = cesmpc_replay::section(&Pendulum, &[swing(10, Some(vec![0.0; 11]))]).unwrap_err();
    assert!(matches!(e, ReplayError::Length { column: "contour_error", found: 11, .. }), "{e}");
    let mut wide = swing(10, None);
    wide.q.push(0.0);
    assert!(matches!(cesmpc_replay::section(&Pendulum, &[wide]), Err(ReplayError::Length { column: "q", .. })));
    let mut late = swing(10, None);
    late.t[4] = f64::NAN;
    assert_eq!(
        cesmpc_replay::section(&Pendulum, &[late]).unwrap_err(),
        ReplayError::Time { run: "swing".into(), step: 4 }
    );
    // The playback's clock follows the times: one that goes back is
    // refused; one equal to its previous step's (a repeated row) is kept.
    let mut back = swing(10, None);
    back.t[7] = back.t[6] - 1e-9;
    let e = cesmpc_replay::section(&Pendulum, &[back]).unwrap_err();
    assert_eq!(e, ReplayError::TimeBack { run: "swing".into(), step: 7 });
    assert_eq!(e.to_string(), "run `swing`: the time at step 7 is before step 6's (a log's times never decrease)");
    let mut first = swing(10, None);
    first.t[0] = first.t[1] + 1.0;
    assert_eq!(
        cesmpc_replay::section(&Pendulum, &[first]).unwrap_err(),
        ReplayError::TimeBack { run: "swing".into(), step: 1 }
    );
    let mut repeated = swing(10, None);
    repeated.t[9] = repeated.t[8];
    assert!(cesmpc_replay::section(&Pendulum, &[repeated]).is_ok());
    assert_eq!(cesmpc_replay::section(&Pendulum, &[]).unwrap_err(), ReplayError::NoRuns);
}

/// A page is a whole document with the title (escaped) and the section.
#[test]
fn a_page_is_a_document_around_the_section() {
    let runs = [swing(30, None)];
    let page = cesmpc_replay::page("a <b>", &Pendulum, &runs).unwrap();
    let section = cesmpc_replay::section(&Pendulum, &runs).unwrap();
    assert!(page.starts_with("<!DOCTYPE html>"));
    assert!(page.contains("<h1>a &lt;b&gt;</h1>"));
    assert!(page.contains(&section));
    assert!(page.trim_end().ends_with("</html>"));
}

/// A shipped scenario with its `ctc` only, run for `duration` seconds.
fn scenario(file: &str, duration: f64) -> Scenario {
    Scenario::load(std::path::Path::new(&format!("../../scenarios/{file}")))
        .unwrap()
        .edited(|spec| {
            spec.controller.0.retain(|(name, _)| name == "ctc");
            spec.run.duration = duration;
        })
        .unwrap()
}

/// The ctc run of a scenario's setup, with its run as the replay's.
struct Check;

impl SetupVisitor for Check {
    type Output = ();
    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) {
        let runs = setup.run_all().unwrap();
        let run = Run::of(&runs[0]);
        assert_eq!(run.name, "ctc");
        assert_eq!(run.color, cesmpc_replay::controller_color("ctc"));
        let rows = &runs[0].log.rows;
        let with = data(&cesmpc_replay::section(setup, std::slice::from_ref(&run)).unwrap());
        let without = data(&cesmpc_replay::section(setup, &[Run { contour_error: None, ..run.clone() }]).unwrap());
        let unit = with["unit"].as_f64().unwrap();
        let points = integers(&with["runs"][0]["points"]);
        let kept = cesmpc_replay::frames(rows.len());
        for (f, &k) in kept.iter().enumerate() {
            // The skeleton's tip is the model's position of the logged pose.
            let tip = setup.model.position(&rows[k].q);
            let p = &points[(f * (N + 2) + N + 1) * 3..][..3];
            for i in 0..D {
                assert!((p[i] as f64 * unit - tip[i]).abs() <= unit, "frame {f}, coordinate {i}");
            }
            // The scene measures the same exact contour error as the run's
            // metrics (within the page's 1 µm).
            let (a, b) = (&with["runs"][0]["error_um"][f], &without["runs"][0]["error_um"][f]);
            assert!((a.as_i64().unwrap() - b.as_i64().unwrap()).abs() <= 1, "frame {f}: {a} and {b}");
        }
        // The paper's arm is seen from above its plane, the UR5 from the side.
        assert_eq!(with["normal"], if D == 2 { serde_json::json!([0, 0, 1]) } else { Value::Null });
        assert_eq!(with["joints"], N);
        // The path: the tip along the reference's joint samples, from its
        // first sample to its last (decimated in between).
        let path = integers(&with["path"]);
        let samples = setup.reference.samples();
        for (at, sample) in [(0, &samples[0]), (path.len() / 3 - 1, &samples[samples.len() - 1])] {
            for i in 0..D {
                let p = path[3 * at + i] as f64 * unit;
                assert!((p - sample.position[i]).abs() <= unit, "path point {at}, coordinate {i}");
            }
        }
        assert!(path.len() / 3 > 100, "{} path points", path.len() / 3);
        // A joint is at its limit when its position or its speed is.
        let limits = &setup.limits;
        for j in 0..N {
            let (inside, slow) = (0.5 * (limits.lower[j] + limits.upper[j]), 0.5 * limits.velocity[j]);
            let (inside, slow) =
                (if inside.is_finite() { inside } else { 0.0 }, if slow.is_finite() { slow } else { 0.0 });
            let (position, speed) =
                (AtLimit { position: true, speed: false }, AtLimit { position: false, speed: true });
            assert_eq!(setup.at_limit(j, inside, slow), AtLimit::default(), "joint {j}");
            if limits.upper[j].is_finite() {
                assert_eq!(
                    setup.at_limit(j, limits.upper[j] + 0.01, slow),
                    position,
                    "joint {j} beyond its upper limit"
                );
                assert_eq!(setup.at_limit(j, limits.lower[j], slow), position, "joint {j} at its lower limit");
            }
            if limits.velocity[j].is_finite() {
                assert_eq!(
                    setup.at_limit(j, inside, -1.01 * limits.velocity[j]),
                    speed,
                    "joint {j} beyond its speed limit"
                );
            }
            if limits.upper[j].is_finite() && limits.velocity[j].is_finite() {
                let both = setup.at_limit(j, limits.lower[j] - 0.01, limits.velocity[j]);
                assert_eq!(both, AtLimit { position: true, speed: true }, "joint {j}");
            }
        }
        let tolerance_um = (setup.metric_settings.contour_tolerance * 1e6).round() as i64;
        assert!(tolerance_um > 1);
        assert_eq!(with["tolerance_um"], tolerance_um);
    }
}

/// On a built scenario (the paper's arm in its plane, and the UR5 in 3-D),
/// the frames show the model's forward kinematics of the logged poses, and
/// a run without errors gets the metrics' exact contour errors.
#[test]
fn a_scenario_is_a_scene_of_its_model_and_its_metrics() {
    for (file, duration) in [("paper-circle.toml", 0.9), ("ur5-circle.toml", 0.9)] {
        scenario(file, duration).build().unwrap().visit(Check);
    }
}

/// `p` of a body's frame placed by the page's data at frame `f` of `run`:
/// the body's origin (skeleton point `body + 1`) plus `p` turned by the
/// body's quaternion, m.
fn placed(data: &Value, run: &Value, f: usize, body: usize, p: [f64; 3]) -> [f64; 3] {
    let unit = data["unit"].as_f64().unwrap();
    let joints = data["joints"].as_u64().unwrap() as usize;
    let bodies = integers(&data["bodies"]);
    let b = bodies.iter().position(|&x| x == body as i64).expect("the body carries a shape");
    let points = integers(&run["points"]);
    let rotations = integers(&run["rotations"]);
    let at = 4 * (f * bodies.len() + b);
    let q: Vec<f64> = rotations[at..at + 4].iter().map(|&c| c as f64 / 1e4).collect();
    let rotation = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
    let o = &points[(f * (joints + 2) + body + 1) * 3..][..3];
    let turned = rotation * nalgebra::Vector3::from(p);
    [0, 1, 2].map(|c| o[c] as f64 * unit + turned[c])
}

/// The paper's arm from its URDF: its cylinders, sphere and box are in the
/// page, each link's cylinder from its joint to the next, the sphere on the
/// tip, turned with their bodies at every frame (placed by the page's data,
/// they meet the forward kinematics of the logged pose), and the view
/// looks along the normal of the arm's plane (-y: the joints turn about
/// -y).
#[test]
fn the_urdf_solids_turn_with_their_bodies() {
    struct Solids;
    impl SetupVisitor for Solids {
        type Output = ();
        fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) {
            let runs = setup.run_all().unwrap();
            let rows = &runs[0].log.rows;
            let data = data(&cesmpc_replay::section(setup, &[Run::of(&runs[0])]).unwrap());
            assert_eq!(data["normal"], serde_json::json!([0, -1, 0]));
            let shapes = data["shapes"].as_array().unwrap();
            let kinds: Vec<(&str, i64)> =
                shapes.iter().map(|s| (s["kind"].as_str().unwrap(), s["body"].as_i64().unwrap())).collect();
            assert_eq!(kinds, [("box", -1), ("cylinder", 0), ("cylinder", 1), ("sphere", 1)]);
            assert_eq!(integers(&data["bodies"]), [0, 1]);
            let unit = data["unit"].as_f64().unwrap();
            let in_body = |s: usize, i: usize| -> [f64; 3] {
                let p = integers(&shapes[s]["points"]);
                [0, 1, 2].map(|c| p[3 * i + c] as f64 * unit)
            };
            let run = &data["runs"][0];
            let skeleton = integers(&run["points"]);
            for (f, &k) in cesmpc_replay::frames(rows.len()).iter().enumerate() {
                let near = |a: [f64; 3], b: [f64; 3], what: &str| {
                    let gap = (0..3).map(|c| (a[c] - b[c]).powi(2)).sum::<f64>().sqrt();
                    assert!(gap < 3.0 * unit, "frame {f}, {what}: {a:?} and {b:?}");
                };
                let elbow = [0, 1, 2].map(|c| skeleton[(f * (N + 2) + 2) * 3 + c] as f64 * unit);
                let tip = setup.model.position(&rows[k].q);
                let tip = [tip[0], 0.0, tip[1]];
                // Link 1's cylinder runs from the shoulder to the elbow,
                // link 2's from the elbow to the tip; the sphere is on the tip.
                near(placed(&data, run, f, 0, in_body(1, 0)), [0.0; 3], "link 1 at the shoulder");
                near(placed(&data, run, f, 0, in_body(1, 1)), elbow, "link 1 at the elbow");
                near(placed(&data, run, f, 1, in_body(2, 0)), elbow, "link 2 at the elbow");
                near(placed(&data, run, f, 1, in_body(2, 1)), tip, "link 2 at the tip");
                near(placed(&data, run, f, 1, in_body(3, 0)), tip, "the tip's sphere");
            }
            assert_eq!(shapes[1]["radius"], 100);
            assert_eq!(shapes[3]["radius"], 120);
        }
    }
    scenario("paper-urdf.toml", 0.3).build().unwrap().visit(Solids);
}

/// A pose that is not finite (a diverged run) is listed as lost, its
/// points written as 0 (not as the largest integer), its error as far
/// beyond the tolerance; the other frames are as logged.
#[test]
fn a_pose_that_is_not_finite_is_lost_not_drawn_at_the_base() {
    let mut run = swing(10, None);
    run.q[3] = f64::NAN;
    run.q[5] = f64::INFINITY;
    let page = data(&cesmpc_replay::section(&Pendulum, std::slice::from_ref(&run)).unwrap());
    let drawn = &page["runs"][0];
    assert_eq!(integers(&drawn["lost"]), [3, 5]);
    let points = integers(&drawn["points"]);
    for f in 0..10 {
        let tip = &points[f * 9 + 6..f * 9 + 9];
        if f == 3 || f == 5 {
            assert_eq!(tip, [0, 0, 0], "frame {f}");
            assert_eq!(drawn["error_um"][f], 1_000_000_000, "frame {f}");
        } else {
            let q = f as f64 * 0.002;
            assert_eq!(tip[0], (q.cos() * 1e4).round() as i64, "frame {f}");
        }
    }
    let fine = data(&cesmpc_replay::section(&Pendulum, &[swing(10, None)]).unwrap());
    assert_eq!(integers(&fine["runs"][0]["lost"]), Vec::<i64>::new());
}

/// `n` joints in a row along x, each at its position limit from 1 rad and
/// at its speed limit from 1 rad/s.
struct Row(usize);

impl Scene for Row {
    fn joints(&self) -> usize {
        self.0
    }
    fn plane_normal(&self) -> Option<[f64; 3]> {
        None
    }
    fn skeleton(&self, q: &[f64]) -> Vec<[f64; 3]> {
        (0..self.0 + 2).map(|i| [i as f64 * 0.1 + q[0] * 1e-3, 0.0, 0.0]).collect()
    }
    fn path(&self) -> Vec<[f64; 3]> {
        vec![[0.0; 3], [0.5, 0.0, 0.0]]
    }
    fn tolerance(&self) -> f64 {
        1e-3
    }
    fn at_limit(&self, _joint: usize, q: f64, qd: f64) -> AtLimit {
        AtLimit { position: q >= 1.0, speed: qd >= 1.0 }
    }
    fn contour_errors(&self, q: &[f64]) -> Vec<f64> {
        vec![0.0; q.len() / self.0]
    }
}

/// Each joint at a limit is listed as `frame, joint, code` (1 position, 2
/// speed, 3 both), for any number of joints.
#[test]
fn each_joint_at_a_limit_is_listed_with_its_kind() {
    // Step k has joint k % 3 at 2 rad, the others at 0; step 3 all three;
    // at step 4 joint 1 (at 2 rad) and at step 5 joint 0 (at 0 rad) turn at
    // 2 rad/s.
    let mut q: Vec<f64> = (0..6).flat_map(|k| (0..3).map(move |j| if j == k % 3 { 2.0 } else { 0.0 })).collect();
    q[9..12].fill(2.0);
    let mut qd = vec![0.0; 18];
    qd[4 * 3 + 1] = 2.0;
    qd[5 * 3] = 2.0;
    let run = Run { name: "row".into(), color: [0; 3], t: vec![0.0; 6], qd, q, contour_error: None };
    let page = data(&cesmpc_replay::section(&Row(3), &[run]).unwrap());
    let listed = [[0, 0, 1], [1, 1, 1], [2, 2, 1], [3, 0, 1], [3, 1, 1], [3, 2, 1], [4, 1, 3], [5, 0, 2], [5, 2, 1]];
    assert_eq!(integers(&page["runs"][0]["limits"]), listed.concat());
    assert_eq!(page["normal"], Value::Null);
    // A 40-joint arm's last joint, past any 32- or 64-bit mask.
    let mut qd = vec![0.0; 40];
    qd[39] = 2.0;
    let run = Run { name: "snake".into(), color: [0; 3], t: vec![0.0], q: vec![0.0; 40], qd, contour_error: None };
    let page = data(&cesmpc_replay::section(&Row(40), &[run]).unwrap());
    assert_eq!(integers(&page["runs"][0]["limits"]), [0, 39, 2]);
}

/// A box's corners, a cylinder's ends and a sphere's centre placed by the
/// pose: corner `i` at `+` half an edge along x, y, z where bit 0, 1, 2 of
/// `i` is set; a cylinder's ends half its length along the pose's z.
#[test]
fn a_solid_is_its_primitive_at_its_pose() {
    use cesmpc_model::Primitive;
    use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
    let pose =
        Isometry3::from_parts(Translation3::new(0.1, -0.2, 0.3), UnitQuaternion::from_euler_angles(0.4, -0.5, 1.2));
    let near = |a: [f64; 3], b: Point3<f64>| (Vector3::from(a) - b.coords).norm() < 1e-12;
    let size = Vector3::new(0.2, 0.4, 0.6);
    let cesmpc_replay::Solid::Box { corners } = cesmpc_replay::solid(&Primitive::Box { size }, &pose) else {
        panic!("a box")
    };
    for (i, corner) in corners.iter().enumerate() {
        let sign = |bit: usize| if i >> bit & 1 == 1 { 0.5 } else { -0.5 };
        let local = Point3::new(sign(0) * size.x, sign(1) * size.y, sign(2) * size.z);
        assert!(near(*corner, pose * local), "corner {i}");
    }
    let cylinder = cesmpc_replay::solid(&Primitive::Cylinder { radius: 0.05, length: 0.8 }, &pose);
    let cesmpc_replay::Solid::Cylinder { ends, radius } = cylinder else { panic!("a cylinder") };
    assert!(near(ends[0], pose * Point3::new(0.0, 0.0, -0.4)) && near(ends[1], pose * Point3::new(0.0, 0.0, 0.4)));
    assert_eq!(radius.to_bits(), 0.05_f64.to_bits());
    let sphere = cesmpc_replay::solid(&Primitive::Sphere { radius: 0.07 }, &pose);
    let cesmpc_replay::Solid::Sphere { centre, radius } = sphere else { panic!("a sphere") };
    assert!(near(centre, pose * Point3::origin()));
    assert_eq!(radius.to_bits(), 0.07_f64.to_bits());
}

/// The pendulum with a sphere on its body but no rotations of its own:
/// the sphere is drawn unturned (the identity quaternion at every frame).
struct Unturned;

impl Scene for Unturned {
    fn joints(&self) -> usize {
        Pendulum.joints()
    }
    fn plane_normal(&self) -> Option<[f64; 3]> {
        Pendulum.plane_normal()
    }
    fn skeleton(&self, q: &[f64]) -> Vec<[f64; 3]> {
        Pendulum.skeleton(q)
    }
    fn path(&self) -> Vec<[f64; 3]> {
        Pendulum.path()
    }
    fn tolerance(&self) -> f64 {
        Pendulum.tolerance()
    }
    fn at_limit(&self, joint: usize, q: f64, qd: f64) -> AtLimit {
        Pendulum.at_limit(joint, q, qd)
    }
    fn contour_errors(&self, q: &[f64]) -> Vec<f64> {
        Pendulum.contour_errors(q)
    }
    fn shapes(&self) -> Vec<cesmpc_replay::Shape> {
        let solid = cesmpc_replay::Solid::Sphere { centre: [0.5, 0.0, 0.0], radius: 0.05 };
        vec![cesmpc_replay::Shape { body: Some(0), solid }]
    }
}

#[test]
fn a_body_without_its_rotation_is_drawn_unturned() {
    let page = data(&cesmpc_replay::section(&Unturned, &[swing(4, None)]).unwrap());
    assert_eq!(integers(&page["bodies"]), [0]);
    assert_eq!(integers(&page["runs"][0]["rotations"]), [10_000, 0, 0, 0].repeat(4));
    assert_eq!(page["shapes"][0]["points"], serde_json::json!([5000, 0, 0]));
    assert_eq!(page["shapes"][0]["radius"], 500);
}
