//! `cargo xtask run` as a user sees it: outputs on success, a one-paragraph
//! message and a non-zero exit on bad input, never a panic or backtrace.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn xtask(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xtask")).args(args).current_dir(dir).output().unwrap()
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cesmpc-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn default_run_prints_the_table_and_writes_logs_and_figures() {
    let out = temp_dir("default");
    let o = xtask(&["run", "--out", out.to_str().unwrap()], &workspace());
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    for needle in ["paper-circle", "RMS [mm]", "ctc", "mpc33-printed", "mpc33-one-step", "ces-mpc", "mean |e| [deg]"] {
        assert!(stdout.contains(needle), "missing {needle} in\n{stdout}");
    }
    for file in ["ctc.csv", "mpc33-printed.csv", "mpc33-one-step.csv", "mpc.csv", "ces-mpc.csv", "metrics.csv"] {
        assert!(out.join(file).is_file(), "{file}");
    }
    for fig in ["path", "contour_error", "joint_error", "torque", "limit_use"] {
        for ext in ["svg", "png"] {
            let f = out.join(format!("{fig}.{ext}"));
            assert!(std::fs::metadata(&f).map(|m| m.len() > 1000).unwrap_or(false), "{}", f.display());
        }
    }
    let csv = std::fs::read_to_string(out.join("ctc.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(header.starts_with("t [s],q1_true [rad]") && header.contains("contour_error [m]"), "{header}");
    assert_eq!(csv.lines().count(), 2751);
    let csv = std::fs::read_to_string(out.join("ces-mpc.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for column in ["qp_status", "qp_iterations [-]", "active_bounds [-]", "qp_time [us]", "sync_error_norm [rad]"] {
        assert!(header.contains(column), "{column} missing in {header}");
    }
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    check_report(&html, 6, 3);
    for needle in ["Run of paper-circle", "Contour error (exact", "[controller.ces-mpc-dual]", "commit <code>"] {
        assert!(html.contains(needle), "{needle} missing in report.html");
    }
    // The replay is there (its nine runs' data), and left out on request.
    assert!(html.contains("<h2>Replay</h2>") && html.matches("\"error_um\":").count() == 9);
    replay_frames_are_the_logged_poses(&html, &std::fs::read_to_string(out.join("ctc.csv")).unwrap());
    let bare = temp_dir("no-replay");
    let o = xtask(&["run", "--out", bare.to_str().unwrap(), "--no-replay"], &workspace());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let without = std::fs::read_to_string(bare.join("report.html")).unwrap();
    check_report(&without, 6, 3);
    assert!(!without.contains("<h2>Replay</h2>") && !without.contains("<script"));
    let _ = std::fs::remove_dir_all(&bare);
    // A second run into the same folder is refused, unless --force.
    let before = std::fs::read(out.join("metrics.csv")).unwrap();
    let o = xtask(&["run", "--out", out.to_str().unwrap()], &workspace());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && stderr.contains("--force"), "{stderr}");
    assert_eq!(std::fs::read(out.join("metrics.csv")).unwrap(), before, "nothing was written");
    let o = xtask(&["run", "--out", out.to_str().unwrap(), "--force"], &workspace());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(&out);
}

/// The replay's frames of `ctc` are its logged poses (`csv`, the run's log):
/// at each frame's time, the shoulder at the base, the elbow at `l1 (cos q1,
/// sin q1)` of the logged `q1` (a joint order reversed puts it at `q2`'s
/// angle) and the tip at the logged `x, y`, to the page's 0.1 mm; the first
/// 25 steps are frames one by one.
fn replay_frames_are_the_logged_poses(html: &str, csv: &str) {
    let data = replay_data(html);
    let run = data["runs"].as_array().unwrap().iter().find(|r| r["name"] == "ctc").expect("ctc's frames");
    let unit = data["unit"].as_f64().unwrap();
    let values = |key: &str| -> Vec<f64> { run[key].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect() };
    let (t, points) = (values("t"), values("points"));
    let rows = log_rows(csv);
    assert_eq!(points.len(), t.len() * 4 * 3);
    assert!(t.len() > 300 && t.len() <= 400, "{} frames", t.len());
    for (f, ms) in t.iter().enumerate() {
        let row = rows.iter().find(|r| (r[0] * 1e3 - ms).abs() < 0.5).expect("a logged step at each frame");
        if f < 25 {
            assert!((row[0] - 0.002 * f as f64).abs() < 1e-9, "frame {f} at {} s", row[0]);
        }
        let point = |i: usize| [0, 1, 2].map(|c| points[(f * 4 + i) * 3 + c] * unit);
        let near = |a: [f64; 3], b: [f64; 3]| (0..3).all(|c| (a[c] - b[c]).abs() <= 0.6 * unit);
        let elbow = [0.2 * row[1].cos(), 0.2 * row[1].sin(), 0.0];
        assert!(near(point(0), [0.0; 3]) && near(point(1), [0.0; 3]), "frame {f}: the base");
        assert!(near(point(2), elbow), "frame {f}: elbow {:?} against {elbow:?}", point(2));
        assert!(near(point(3), [row[17], row[18], 0.0]), "frame {f}: tip {:?}", point(3));
    }
}

/// The replay's data in a `report.html`.
pub(crate) fn replay_data(html: &str) -> serde_json::Value {
    let start = html.find("id=\"replay-data\">").expect("the replay's data") + "id=\"replay-data\">".len();
    serde_json::from_str(&html[start..start + html[start..].find("</script>").unwrap()]).unwrap()
}

/// The first 19 columns of a two-joint run's CSV log (time to `y`), row by
/// row.
pub(crate) fn log_rows(csv: &str) -> Vec<Vec<f64>> {
    csv.lines().skip(1).map(|l| l.split(',').take(19).map(|v| v.parse().unwrap()).collect()).collect()
}

/// The structure of a `report.html`: a whole HTML page with the stamp,
/// `figures` inline SVG figures and at least `tables` tables, balanced
/// tags, and nothing it would load from elsewhere: no script but the
/// replay's two (its data and its code, inline).
fn check_report(html: &str, figures: usize, tables: usize) {
    let html = &match html.split_once("<section id=\"replay\">") {
        Some((before, rest)) => {
            let (section, after) = rest.split_once("</section>").expect("the replay's section is closed");
            assert_eq!(section.matches("<script").count(), 2, "the replay's scripts");
            assert_eq!(section.matches("</script>").count(), 2, "the replay's scripts");
            assert!(section.contains("<script type=\"application/json\" id=\"replay-data\">"));
            for external in ["src=", "href=", "http://", "https://", "fetch(", "import("] {
                assert!(!section.contains(external), "the replay refers elsewhere: {external}");
            }
            format!("{before}{after}")
        }
        None => html.to_owned(),
    };
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    assert!(html.contains("id=\"stamp\""));
    for (open, close) in [("<table>", "</table>"), ("<figure", "</figure>"), ("<svg", "</svg>"), ("<pre>", "</pre>")] {
        assert_eq!(html.matches(open).count(), html.matches(close).count(), "{open}");
    }
    assert_eq!(html.matches("<figure").count(), figures);
    assert_eq!(html.matches("<svg").count(), figures);
    assert!(html.matches("<table>").count() >= tables);
    let without_namespace = html.replace("xmlns=\"http://www.w3.org/2000/svg\"", "");
    for external in ["src=", "href=", "http://", "https://", "<script", "<link"] {
        assert!(!without_namespace.contains(external), "report.html refers elsewhere: {external}");
    }
}

fn expect_failure(text: &str, needles: &[&str]) {
    let dir = temp_dir("bad");
    let file = dir.join("bad.toml");
    std::fs::write(&file, text).unwrap();
    let o = xtask(&["run", file.to_str().unwrap(), "--out", dir.join("out").to_str().unwrap()], &dir);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "expected failure");
    assert!(stderr.starts_with("error: "), "{stderr}");
    assert!(!stderr.contains("panicked") && !stderr.contains("backtrace"), "{stderr}");
    for n in needles {
        assert!(stderr.contains(n), "missing `{n}` in {stderr}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn default_text() -> String {
    std::fs::read_to_string(workspace().join("scenarios/paper-circle.toml")).unwrap()
}

#[test]
fn unknown_key_fails_with_its_name_and_the_file() {
    expect_failure(
        &default_text().replace("[plant]", "[plant]\ntorque_limits = 3"),
        &["unknown field", "torque_limits", "bad.toml"],
    );
}

#[test]
fn negative_mass_fails_naming_the_field() {
    expect_failure(&default_text().replace("m2 = 0.25 ", "m2 = -0.25 "), &["arm.m2", "-0.25", "> 0"]);
}

#[test]
fn unreachable_circle_fails_with_the_reason() {
    expect_failure(&default_text().replace("radius = 0.1 ", "radius = 0.3 "), &["out of reach", "reachable"]);
}

#[test]
fn missing_file_fails_cleanly() {
    let dir = temp_dir("missing");
    let o = xtask(&["run", "no-such-scenario.toml"], &dir);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && stderr.contains("cannot read scenario") && stderr.contains("no-such-scenario.toml"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A disk that fills up during the writes (a file-size limit, which fails
/// the same write calls with EFBIG) and a folder that cannot be created:
/// a clear error, and no file under a result's name, partial or whole.
#[test]
fn a_full_disk_or_an_unwritable_folder_leaves_no_result_files() {
    let dir = temp_dir("full");
    let file = dir.join("short.toml");
    std::fs::write(&file, default_text().replace("duration = 5.5", "duration = 1.0")).unwrap();
    let out = dir.join("out");
    // 400 blocks of 512 bytes: the first CSV log fits, a later one does not.
    let script = format!(
        "trap '' XFSZ; ulimit -f 400; exec '{}' run '{}' --out '{}'",
        env!("CARGO_BIN_EXE_xtask"),
        file.display(),
        out.display()
    );
    let o = Command::new("sh").args(["-c", &script]).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{stderr}");
    assert!(stderr.contains("cannot write") && stderr.contains("File too large"), "{stderr}");
    assert!(stderr.contains("removed the") && !stderr.contains("removed the 0 files"), "{stderr}");
    let left: Vec<_> = std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert!(left.is_empty(), "{left:?}");
    // Without the limit the same run writes everything.
    let o = xtask(&["run", file.to_str().unwrap(), "--out", out.to_str().unwrap()], &dir);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("metrics.csv").is_file() && out.join("torque.png").is_file());
    // An output folder below a plain file cannot be created.
    let blocked = dir.join("short.toml").join("out");
    let o = xtask(&["run", file.to_str().unwrap(), "--out", blocked.to_str().unwrap()], &dir);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && stderr.contains("cannot create output folder"), "{stderr}");
    let o = xtask(&["sweep", "scenarios/sweeps/horizon.toml", "--out", blocked.to_str().unwrap()], &workspace());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && stderr.contains("cannot create") && stderr.contains("short.toml"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `cargo xtask sweep` end to end on a small sweep of the default scenario:
/// results, sweep.json and figures; a second run refuses to overwrite, and
/// `--resume` finds nothing left to do; shards from the scheduler's index
/// variable merge back.
#[test]
fn sweep_command_runs_resumes_and_shards() {
    let dir = temp_dir("sweep");
    let base = workspace().join("scenarios/paper-circle.toml");
    let file = dir.join("tiny.toml");
    std::fs::write(
        &file,
        format!(
            "name = \"tiny\"\nbase = \"{}\"\ncontrollers = [\"ctc\"]\n[[axis]]\nfield = \"controller.ctc.kp\"\nvalues = [100, 200, 300]\n[[axis]]\nfield = \"run.duration\"\nvalues = [0.2]\n",
            base.display()
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let args = ["sweep", file.to_str().unwrap(), "--threads", "2", "--out", out.to_str().unwrap()];
    let o = xtask(&args, &dir);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let results = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert_eq!(results.lines().count(), 4, "{results}");
    let info = std::fs::read_to_string(out.join("sweep.json")).unwrap();
    assert!(
        info.contains("\"points_run\": 3") && info.contains("git_revision") && info.contains("\"threads\": 2"),
        "{info}"
    );
    assert!(out.join("contour_rms-vs-controller_ctc_kp.png").is_file());
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let figures = std::fs::read_dir(&out)
        .unwrap()
        .filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "svg"))
        .count();
    check_report(&html, figures, 1);
    assert!(html.contains("Sweep tiny") && html.contains("controller.ctc.kp") && html.contains("points_run"));
    let again = xtask(&args, &dir);
    assert!(!again.status.success() && String::from_utf8_lossy(&again.stderr).contains("--resume"));
    let mut resume = args.to_vec();
    resume.push("--resume");
    let o = xtask(&resume, &dir);
    assert!(o.status.success() && String::from_utf8_lossy(&o.stdout).contains("3 already done, 0 to run"));
    // Shards 0 and 1 of 2 from JOB_COMPLETION_INDEX, then merge.
    for k in 0..2 {
        let shard_out = dir.join(format!("shard{k}"));
        let o = Command::new(env!("CARGO_BIN_EXE_xtask"))
            .args(["sweep", file.to_str().unwrap(), "--shard", "2", "--out", shard_out.to_str().unwrap()])
            .env("JOB_COMPLETION_INDEX", k.to_string())
            .env_remove("SLURM_ARRAY_TASK_ID")
            .current_dir(&dir)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let merged = dir.join("merged");
    let o = xtask(
        &[
            "merge",
            dir.join("shard0").to_str().unwrap(),
            dir.join("shard1").to_str().unwrap(),
            "--out",
            merged.to_str().unwrap(),
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read_to_string(merged.join("results.csv")).unwrap().lines().count(), 4);
    // The merged folder is a whole sweep's: both shards' provenance, the
    // figures and the report.
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(merged.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(info["shards"].as_array().map(Vec::len), Some(2), "{info}");
    assert_eq!(info["points_total"], 3);
    assert!(std::fs::read_to_string(merged.join("report.html")).unwrap().contains("Sweep tiny"));
    assert!(std::fs::read_dir(&merged).unwrap().any(|e| e.unwrap().path().extension().is_some_and(|x| x == "svg")));
    let o = xtask(&["merge", dir.join("shard0").to_str().unwrap(), "--out", merged.to_str().unwrap()], &dir);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("missing"));
    // Shard 0 cancelled before it ended (no sweep.json, no rows): the merge
    // takes the sweep's size from shard 1 and names the missing point.
    let cancelled = dir.join("cancelled");
    std::fs::create_dir_all(&cancelled).unwrap();
    std::fs::write(
        cancelled.join("results.csv"),
        std::fs::read_to_string(dir.join("shard0/results.csv")).unwrap().lines().next().unwrap().to_owned() + "\n",
    )
    .unwrap();
    let o = xtask(
        &[
            "merge",
            cancelled.to_str().unwrap(),
            dir.join("shard1").to_str().unwrap(),
            "--out",
            merged.to_str().unwrap(),
        ],
        &dir,
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && stderr.contains("missing (1 of 3 present)"), "{stderr}");
    // Shard 0 never started (a task still queued: an empty folder): its
    // points are named as missing, and its folder as not run.
    let queued = dir.join("queued");
    std::fs::create_dir_all(&queued).unwrap();
    let o = xtask(&["merge", queued.to_str().unwrap(), dir.join("shard1").to_str().unwrap(), "--check"], &dir);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && stderr.contains("missing (1 of 3 present)"), "{stderr}");
    assert!(stderr.contains("has not run") && stderr.contains("queued/results.csv"), "{stderr}");
    // --check reports completeness and writes nothing.
    let shard = |k: usize| dir.join(format!("shard{k}")).to_str().unwrap().to_owned();
    let unwritten = dir.join("unwritten");
    let o = xtask(&["merge", &shard(0), &shard(1), "--check", "--out", unwritten.to_str().unwrap()], &dir);
    assert!(o.status.success() && String::from_utf8_lossy(&o.stdout).contains("all 3 points present once"));
    assert!(!unwritten.exists(), "--check wrote {}", unwritten.display());
    let o = xtask(&["merge", &shard(1), "--check"], &dir);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("2 points are missing"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Writes one synthetic criterion result (median `ns`) under `dir`.
fn criterion_result(dir: &Path, group: &str, function: &str, ns: f64) {
    let d = dir.join(group.replace('/', "_")).join(function).join("new");
    std::fs::create_dir_all(&d).unwrap();
    let full = format!("{group}/{function}");
    std::fs::write(
        d.join("benchmark.json"),
        format!(r#"{{"group_id":"{group}","function_id":"{function}","full_id":"{full}"}}"#),
    )
    .unwrap();
    let ci = format!(r#"{{"lower_bound":{},"upper_bound":{}}}"#, 0.9 * ns, 1.1 * ns);
    std::fs::write(
        d.join("estimates.json"),
        format!(r#"{{"median":{{"point_estimate":{ns},"confidence_interval":{ci}}}}}"#),
    )
    .unwrap();
}

#[test]
fn bench_report_writes_tables_between_the_markers_and_the_figure() {
    let dir = temp_dir("bench-report");
    let criterion = dir.join("criterion");
    criterion_result(&criterion, "step", "active-set", 4200.0);
    criterion_result(&criterion, "step", "clarabel", 300_000.0);
    criterion_result(&criterion, "qp/z10-r1e-6", "dual-active-set", 7000.0);
    criterion_result(&criterion, "dual", "local-law", 340.0);
    criterion_result(&criterion, "scenario", "paper-circle", 4.0e8);
    for (z, ns) in [(5, 1000.0), (10, 3000.0), (20, 9000.0), (40, 27000.0)] {
        criterion_result(&criterion, "horizon", &format!("Z={z}"), ns);
    }
    let doc = dir.join("benchmarks.md");
    std::fs::write(
        &doc,
        "# Benchmarks\n\nhand-written text\n\n<!-- bench-report:begin -->\nold\n<!-- bench-report:end -->\n\ntail\n",
    )
    .unwrap();
    let img = dir.join("img");
    let args = [
        "bench-report",
        "--from",
        criterion.to_str().unwrap(),
        "--doc",
        doc.to_str().unwrap(),
        "--img",
        img.to_str().unwrap(),
    ];
    let o = xtask(&args, &workspace());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&doc).unwrap();
    assert!(
        text.starts_with("# Benchmarks\n\nhand-written text\n")
            && text.ends_with("<!-- bench-report:end -->\n\ntail\n"),
        "{text}"
    );
    assert!(!text.contains("\nold\n"), "the old section is replaced");
    for needle in [
        "| active-set | 4.20 | 3.78 .. 4.62 | 71.4 |",
        "median <= 5 µs | 4.20 µs (active-set) | met |",
        "faster than the C dual active-set solver (6 µs) | 7.00 µs (dual-active-set) | **not met** |",
        "| 0.340 µs | met |",
        "t ~ Z^1.58",
        "| 400 ms | met |",
        "| ces-mpc-single | dual-active-set |",
    ] {
        assert!(text.contains(needle), "missing {needle} in\n{text}");
    }
    for ext in ["svg", "png"] {
        assert!(img.join(format!("step_vs_horizon.{ext}")).is_file());
    }
    // No results: a one-line error, no change to the file.
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let o = xtask(&["bench-report", "--from", empty.to_str().unwrap(), "--doc", doc.to_str().unwrap()], &workspace());
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("no criterion results"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(std::fs::read_to_string(&doc).unwrap(), text);
}

/// `cargo xtask fault-matrix`: every fault on every controller of the base
/// scenarios (the deployable configurations behind the estimator included)
/// completes with every torque within its limits (the command
/// fails otherwise), and the matrix lands between the markers.
#[test]
fn fault_matrix_runs_every_fault_and_writes_the_doc() {
    let dir = temp_dir("faults");
    let doc = dir.join("fault-matrix.md");
    std::fs::write(&doc, "# kept\n<!-- fault-matrix:begin -->\nstale\n<!-- fault-matrix:end -->\ntail\n").unwrap();
    let o = xtask(&["fault-matrix", "--doc", doc.to_str().unwrap()], &workspace());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&doc).unwrap();
    assert!(text.starts_with("# kept\n") && text.ends_with("tail\n") && !text.contains("stale"), "{text}");
    for needle in [
        "paper-circle.toml",
        "lemniscate-mismatch.toml",
        "experiment-like.toml",
        "ces-mpc-deployable",
        "frozen encoder",
        "Every run completed",
    ] {
        assert!(text.contains(needle), "{needle} missing");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A scenario with a fault: the run prints the guard's table, and the
/// metrics and logs say what the guard did.
#[test]
fn a_faulted_run_reports_the_guard_in_the_table_the_metrics_and_the_logs() {
    let dir = temp_dir("fault-run");
    let file = dir.join("faulted.toml");
    let text = default_text().replace("duration = 5.5", "duration = 1.5")
        + "\n[[fault]]\nkind = \"nan-measurement\"\nstart = 1.0\nend = 1.1\n";
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    let o = xtask(&["run", file.to_str().unwrap(), "--out", out.to_str().unwrap()], &dir);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        stdout.contains("Guard (NaN readings from 1 s to 1.1 s)") && stdout.contains("readings replaced"),
        "{stdout}"
    );
    let metrics = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    let head: Vec<&str> = metrics.lines().next().unwrap().split(',').collect();
    let column = head.iter().position(|h| *h == "readings_replaced [-]").expect("guard column");
    for row in metrics.lines().skip(1) {
        assert_eq!(row.split(',').nth(column), Some("50"), "{row}");
    }
    let log = std::fs::read_to_string(out.join("ces-mpc.csv")).unwrap();
    assert!(log.lines().next().unwrap().contains("measurement_fault [0 none"), "log columns");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn reproduce_writes_the_runs_the_report_the_tables_and_the_figures() {
    let dir = temp_dir("reproduce");
    let (out, doc, img) = (dir.join("out"), dir.join("reproduction.md"), dir.join("img"));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(&doc, "# kept\n<!-- reproduction-claims:begin -->\nold\n<!-- reproduction-claims:end -->\ntail\n")
        .unwrap();
    let args =
        ["reproduce", "--out", out.to_str().unwrap(), "--doc", doc.to_str().unwrap(), "--img", img.to_str().unwrap()];
    let o = xtask(&args, &workspace());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for run in ["simulation", "simulation-recommended", "experiment-like", "experiment-like-recommended"] {
        let folder = out.join(run);
        assert!(folder.join("ces-mpc-dual.csv").is_file() && folder.join("metrics.csv").is_file(), "{run}");
        check_report(&std::fs::read_to_string(folder.join("report.html")).unwrap(), 6, 3);
    }
    check_report(&std::fs::read_to_string(out.join("report.html")).unwrap(), 24, 5);
    let text = std::fs::read_to_string(&doc).unwrap();
    assert!(text.starts_with("# kept\n") && text.contains("tail\n") && !text.contains("\nold\n"), "{text}");
    assert!(text.contains("<!-- reproduction-quantities:begin -->") && text.contains("the dual mode is stable"));
    for condition in ["simulation", "experiment-like"] {
        for figure in ["path", "contour_error", "joint_error", "torque", "mode"] {
            assert!(img.join(format!("{condition}-{figure}.png")).is_file(), "{condition}-{figure}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The output of a 7-joint arm fits a 160-column terminal, and every contour
/// error shows three significant digits (no `0.000` for a small error).
/// Checked to fail with the joint table of one row per controller (430
/// columns on the Panda) and with three fixed decimals.
#[test]
fn a_seven_joint_run_prints_tables_that_fit_160_columns() {
    let dir = temp_dir("panda");
    let text = std::fs::read_to_string(workspace().join("scenarios/panda-circle.toml")).unwrap();
    let mut pieces: Vec<&str> = text.split("\n[controller.").collect();
    pieces
        .retain(|p| !p.starts_with(|c: char| c.is_ascii_lowercase()) || p.starts_with("ctc]") || p.starts_with("mpc]"));
    let urdf = workspace().join("scenarios/robots/panda.urdf");
    let text = pieces.join("\n[controller.").replace("robots/panda.urdf", &urdf.display().to_string());
    let (before, after) = text.split_once("duration = ").unwrap();
    let after = after.split_once('\n').unwrap().1;
    let file = dir.join("panda.toml");
    std::fs::write(&file, format!("{before}duration = 1.2\n{after}")).unwrap();
    let o = xtask(&["run", file.to_str().unwrap(), "--out", dir.join("out").to_str().unwrap()], &dir);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("joint 7") && stdout.contains("mean |e| [deg]"), "{stdout}");
    // Every line but those naming the (temporary) files.
    let lines: Vec<&str> =
        stdout.lines().filter(|l| !l.starts_with("wrote ") && !l.starts_with("scenario: ")).collect();
    if let Some(wide) = lines.iter().find(|l| l.chars().count() > 160) {
        panic!("{} columns: {wide}", wide.chars().count());
    }
    let contour = stdout.lines().skip_while(|l| !l.starts_with("Contour error")).skip(3).take(2);
    for row in contour {
        // Lengths in mm; the settle time (column 5) has the sampling's resolution.
        for (i, cell) in row.split_whitespace().skip(1).enumerate().filter(|(i, _)| *i != 4) {
            let digits = cell.trim_start_matches(['-', '0', '.']).chars().filter(char::is_ascii_digit).count();
            assert!(cell == "never" || cell.contains('e') || digits >= 3, "column {i}: `{cell}` in {row}");
        }
    }
}

/// `cargo xtask run | head`: standard output closed before the first line.
/// The run still finishes, writes its files and exits with success, without
/// a panic (before, the first line panicked and no file was written).
#[test]
fn a_closed_standard_output_is_not_a_failure() {
    let out = temp_dir("closed-stdout");
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let o = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["run", "--out", out.to_str().unwrap()])
        .current_dir(workspace())
        .stdout(writer)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(out.join("metrics.csv").is_file() && out.join("report.html").is_file());
}

/// `cargo xtask latency`: both tables for every controller, the bound beside
/// the measured max, the histogram figure, the answer to `--realtime`
/// (granted or refused, said either way), and a bad option refused.
#[test]
fn latency_prints_the_tails_and_the_bound_and_draws_the_histogram() {
    let out = temp_dir("latency");
    let args = ["latency", "latency/ur5-deployable", "--steps", "3000", "--realtime", "--out", out.to_str().unwrap()];
    let o = xtask(&args, &workspace());
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    for needle in [
        "CPU p50 / p99 / p99.9 / p99.99 / max [us]",
        "bound [us]",
        "ces-mpc-deployable-budget",
        "ces-mpc-deployable-deadline-300us",
        "1000 us",
        "real-time priority",
    ] {
        assert!(stdout.contains(needle), "missing {needle} in\n{stdout}");
    }
    for ext in ["svg", "png"] {
        let f = out.join(format!("latency.{ext}"));
        assert!(std::fs::metadata(&f).map(|m| m.len() > 1000).unwrap_or(false), "{}", f.display());
    }
    let o = xtask(&["latency", "latency/ur5-deployable", "--start-error=-1"], &workspace());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && stderr.contains("--start-error") && !stderr.contains("panicked"), "{stderr}");
}
