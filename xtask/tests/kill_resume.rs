//! A running sweep killed with SIGKILL at random moments, several times, then
//! resumed: the results equal an uninterrupted run's, with no lost,
//! duplicated or torn rows, and no partial file left under a result's name.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

const SWEEP: &str = r#"
name = "killed"
controllers = ["ctc", "mpc", "ces"]

[scenario]
name = "kill-test"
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
duration = 0.6
initial_error = [0.03, -0.03]
[scenario.controller.ctc]
kp = 300
kd = 20
[scenario.controller.mpc]
kind = "ces-mpc"
mode = "single"
lambda = 0.0
[scenario.controller.ces]
kind = "ces-mpc"
mode = "single"

[[axis]]
field = "controller.ctc.kp"
values = [100, 150, 200, 250, 300, 350]

[[axis]]
field = "controller.ces.lambda"
linear = { from = 0.0, to = 3.0, count = 10 }
"#;

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cesmpc-kill-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn sweep_command(file: &Path, out: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_xtask"));
    c.args(["sweep", file.to_str().unwrap(), "--threads", "2", "--resume", "--out", out.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    c
}

/// The rows of `results.csv` keyed by (point, controller), without the
/// measured times; panics on a duplicated key or a row of the wrong width.
fn rows(path: &Path) -> BTreeMap<(usize, String), Vec<String>> {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let head = reader.headers().unwrap().clone();
    let clock = |h: &str| h.starts_with("wall_time") || h.starts_with("step_time");
    let mut rows = BTreeMap::new();
    for record in reader.records() {
        let record = record.unwrap();
        assert_eq!(record.len(), head.len(), "a torn row: {record:?}");
        let key = (record[0].parse::<usize>().unwrap(), record[3].to_owned());
        let values: Vec<String> =
            record.iter().zip(&head).filter(|(_, h)| !clock(h)).map(|(v, _)| v.to_owned()).collect();
        assert!(rows.insert(key.clone(), values).is_none(), "a duplicated row: {key:?}");
    }
    rows
}

/// xorshift64*: the kill moments, repeatable from the printed seed.
fn next(state: &mut u64) -> f64 {
    *state ^= *state >> 12;
    *state ^= *state << 25;
    *state ^= *state >> 27;
    (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
}

#[test]
fn a_sweep_killed_at_random_moments_and_resumed_equals_an_uninterrupted_run() {
    let dir = temp_dir("sweep");
    let file = dir.join("killed.toml");
    std::fs::write(&file, SWEEP).unwrap();

    let full = dir.join("full");
    let clock = Instant::now();
    assert!(sweep_command(&file, &full).status().unwrap().success());
    let uninterrupted = clock.elapsed();
    let expected = rows(&full.join("results.csv"));
    assert_eq!(expected.len(), 60 * 3);

    let seed: u64 = std::env::var("CESMPC_KILL_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(0x5eed_cafe);
    println!("kill seed {seed}, uninterrupted run {uninterrupted:?}");
    let mut state = seed.max(1);
    let killed = dir.join("killed");
    let mut kills = 0;
    for _ in 0..8 {
        // A moment within what is left to run.
        let done = std::fs::read_to_string(killed.join("results.csv")).map_or(0, |t| t.lines().count());
        let left = 1.0 - done as f64 / (expected.len() + 1) as f64;
        let mut child = sweep_command(&file, &killed).spawn().unwrap();
        let at = uninterrupted.mul_f64(left * next(&mut state));
        std::thread::sleep(at);
        if child.try_wait().unwrap().is_none() {
            child.kill().unwrap(); // SIGKILL on Unix
            kills += 1;
        }
        let _ = child.wait();
    }
    assert!(kills >= 4, "only {kills} of 8 runs were still going when killed: the sweep is too short");
    assert!(sweep_command(&file, &killed).status().unwrap().success());
    assert_eq!(rows(&killed.join("results.csv")), expected);
    // Every figure and sweep.json exist whole; no partial file remains.
    let names = |d: &Path| -> Vec<String> {
        let mut n: Vec<String> =
            std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        n.sort();
        n
    };
    assert_eq!(names(&killed), names(&full));
    assert!(!names(&killed).iter().any(|n| n.starts_with(".partial")), "{:?}", names(&killed));
    let _ = std::fs::remove_dir_all(&dir);
}
