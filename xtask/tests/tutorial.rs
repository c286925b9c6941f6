//! docs/first-experiment.md runs as written: its files are written into an
//! empty folder, its `cargo xtask` commands run there in order, and what the
//! text says they produce is checked.

use std::path::{Path, PathBuf};
use std::process::Command;

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The fenced blocks of a Markdown text: (info string, body).
fn blocks(text: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut lines = text.lines();
    while let Some(line) = lines.next() {
        if let Some(info) = line.strip_prefix("```").filter(|i| !i.is_empty()) {
            let body: Vec<&str> = lines.by_ref().take_while(|l| !l.starts_with("```")).collect();
            out.push((info.to_owned(), body.join("\n") + "\n"));
        }
    }
    out
}

fn metric(csv: &str, controller: &str, column: &str) -> f64 {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at = header.iter().position(|h| *h == column).unwrap_or_else(|| panic!("no {column}"));
    let row = lines.find(|l| l.split(',').next() == Some(controller)).unwrap_or_else(|| panic!("no {controller}"));
    row.split(',').nth(at).unwrap().parse().unwrap()
}

#[test]
fn the_first_experiment_runs_as_written() {
    let text = std::fs::read_to_string(workspace().join("docs/first-experiment.md")).unwrap();
    let dir = std::env::temp_dir().join(format!("cesmpc-tutorial-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut commands = 0;
    for (info, body) in blocks(&text) {
        match info.split_once(' ') {
            Some(("toml", file)) => std::fs::write(dir.join(file), &body).unwrap(),
            _ if info == "sh" => {
                for line in body.lines().filter(|l| !l.trim().is_empty()) {
                    let args: Vec<&str> = line.split_whitespace().collect();
                    assert_eq!(args[..2], ["cargo", "xtask"], "only xtask commands: {line}");
                    let o =
                        Command::new(env!("CARGO_BIN_EXE_xtask")).args(&args[2..]).current_dir(&dir).output().unwrap();
                    assert!(o.status.success(), "{line}: {}", String::from_utf8_lossy(&o.stderr));
                    commands += 1;
                }
            }
            _ => {}
        }
    }
    assert_eq!(commands, 3);
    let out = |p: &str| dir.join("out").join(p);
    for file in ["paper-circle/report.html", "my-ellipse/report.html", "my-ellipse/ces-mpc-lambda5.csv"] {
        assert!(out(file).is_file(), "{file}");
    }
    // "both CES-MPC variants with a contour error RMS about a third of CTC's";
    // "the two λ differ by about 2 %".
    let metrics = std::fs::read_to_string(out("my-ellipse/metrics.csv")).unwrap();
    let rms = |c: &str| metric(&metrics, c, "contour_rms [m]");
    for ces in ["ces-mpc", "ces-mpc-lambda5"] {
        let ratio = rms(ces) / rms("ctc");
        assert!((0.25..0.45).contains(&ratio), "{ces}: {ratio}");
    }
    assert!((rms("ces-mpc-lambda5") / rms("ces-mpc") - 1.0).abs() < 0.03);
    // The sweep: six points, lowest RMS near λ = 1, the range about 2 %.
    let results = std::fs::read_to_string(out("sweeps/my-lambda/results.csv")).unwrap();
    let mut rows: Vec<(f64, f64)> = {
        let mut lines = results.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let at = |c: &str| header.iter().position(|h| *h == c).unwrap();
        let (l, r) = (at("controller.ces-mpc.lambda"), at("contour_rms [m]"));
        lines
            .map(|line| {
                let cells: Vec<&str> = line.split(',').collect();
                (cells[l].parse().unwrap(), cells[r].parse().unwrap())
            })
            .collect()
    };
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert_eq!(rows.len(), 6);
    let best = rows.iter().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
    assert!((0.5..=2.0).contains(&best.0), "best λ {}", best.0);
    let worst = rows.iter().map(|r| r.1).fold(0.0, f64::max);
    assert!(worst / best.1 - 1.0 < 0.04, "{rows:?}");
    assert!(out("sweeps/my-lambda/report.html").is_file() && out("sweeps/my-lambda/sweep.json").is_file());
    let _ = std::fs::remove_dir_all(Path::new(&dir));
}
