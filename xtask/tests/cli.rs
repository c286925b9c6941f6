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
    for fig in ["path", "contour_error", "joint_error", "torque"] {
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
    let _ = std::fs::remove_dir_all(&out);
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
    let o = xtask(&["merge", dir.join("shard0").to_str().unwrap(), "--out", merged.to_str().unwrap()], &dir);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("missing"));
    let _ = std::fs::remove_dir_all(&dir);
}
