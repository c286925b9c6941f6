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
