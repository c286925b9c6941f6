//! `cargo xtask sweep` and `cargo xtask merge`.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result, bail};
use cesmpc_sweep::{Point, Sweep, merge, resume, run_points};

use crate::output::with_output_folder;

/// `--shard K/N`, with K taken from SLURM_ARRAY_TASK_ID or
/// JOB_COMPLETION_INDEX when given as `N` alone or not at all with a count.
pub fn parse_shard(arg: Option<&str>) -> Result<(usize, usize)> {
    let Some(arg) = arg else { return Ok((0, 1)) };
    let (k, n) = match arg.split_once('/') {
        Some((k, n)) => (Some(k.to_owned()), n.to_owned()),
        None => (None, arg.to_owned()),
    };
    let n: usize = n.parse().with_context(|| format!("--shard {arg}: N must be a positive integer"))?;
    let k = match k {
        Some(k) => k,
        None => std::env::var("SLURM_ARRAY_TASK_ID")
            .or_else(|_| std::env::var("JOB_COMPLETION_INDEX"))
            .with_context(|| format!("--shard {arg}: give K/N, or set SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX"))?,
    };
    let k: usize = k.parse().with_context(|| format!("--shard: K = `{k}` must be an integer"))?;
    if n == 0 || k >= n {
        bail!("--shard {k}/{n}: need 0 <= K < N (shards are numbered from 0)");
    }
    Ok((k, n))
}

pub(crate) fn utc(t: SystemTime) -> String {
    let secs = t.duration_since(UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z", rem / 3600, rem % 3600 / 60, rem % 60)
}

fn git_revision() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
        .unwrap_or_else(|| "unknown".into())
}

fn host() -> String {
    std::fs::read_to_string("/etc/hostname").map(|h| h.trim().to_owned()).unwrap_or_else(|_| "unknown".into())
}

pub struct Options<'a> {
    pub file: &'a Path,
    pub threads: Option<usize>,
    pub out: Option<&'a Path>,
    pub resume: bool,
    pub shard: Option<&'a str>,
}

pub fn sweep(o: Options) -> Result<()> {
    let sweep = Sweep::load(o.file)?;
    let (k, n) = parse_shard(o.shard)?;
    let out: PathBuf = o.out.map_or_else(|| Path::new("out").join("sweeps").join(&sweep.name), Path::to_path_buf);
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let results = out.join("results.csv");
    if results.exists() && !o.resume {
        bail!("{} exists: pass --resume to continue it, or choose another --out", results.display());
    }
    let done = if o.resume { resume(&results, &sweep)? } else { Vec::new() };
    let points: Vec<&Point> = sweep.shard(k, n).filter(|p| done.binary_search(&p.index).is_err()).collect();
    let in_shard = sweep.shard(k, n).count();
    let threads = o.threads.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().context("cannot start the thread pool")?;
    println!(
        "sweep {}: {} points in total, {} in shard {k}/{n}, {} already done, {} to run on {threads} threads -> {}",
        sweep.name,
        sweep.points.len(),
        in_shard,
        in_shard - points.len(),
        points.len(),
        results.display()
    );
    let started = SystemTime::now();
    let clock = Instant::now();
    let total = points.len();
    let bar = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(total as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} points, {per_sec}, ETA {eta}")
                .expect("static template"),
        );
        bar
    });
    let last_line = std::sync::Mutex::new(Instant::now());
    let totals = pool.install(|| {
        run_points(&sweep, &points, &results, |count| match &bar {
            Some(b) => b.set_position(count as u64),
            None => {
                let mut last = last_line.lock().expect("progress lock");
                if last.elapsed().as_secs_f64() >= 5.0 || count == total {
                    let rate = count as f64 / clock.elapsed().as_secs_f64().max(1e-9);
                    eprintln!(
                        "{count}/{total} points, {rate:.2} points/s, ETA {:.0} s",
                        (total - count) as f64 / rate.max(1e-9)
                    );
                    *last = Instant::now();
                }
            }
        })
    })?;
    if let Some(b) = bar {
        b.finish();
    }
    let wall = clock.elapsed().as_secs_f64();
    let info = serde_json::json!({
        "sweep": sweep.name,
        "sweep_file": o.file.display().to_string(),
        "git_revision": git_revision(),
        "host": host(),
        "threads": threads,
        "shard": { "index": k, "count": n },
        "start": utc(started),
        "end": utc(SystemTime::now()),
        "wall_time_s": wall,
        "points_total": sweep.points.len(),
        "points_in_shard": in_shard,
        "points_run": totals.run,
        "points_skipped": in_shard - points.len(),
        "points_failed": totals.failures,
        "points_per_second": totals.run as f64 / wall.max(1e-9),
    });
    let figures = with_output_folder(&out, |folder| {
        folder.write_bytes("sweep.json", serde_json::to_string_pretty(&info)?.as_bytes())?;
        // Figures of a whole sweep only, not of one shard.
        if n == 1 { crate::sweep_plot::all(&sweep, &results, folder) } else { Ok(0) }
    })?;
    println!(
        "ran {} points in {wall:.1} s ({:.2} points/s), {} with errors or failed runs; wrote {} and sweep.json",
        totals.run,
        totals.run as f64 / wall.max(1e-9),
        totals.failures,
        results.display()
    );
    if n == 1 {
        println!("wrote {figures} figures (SVG and PNG) to {}", out.display());
    }
    Ok(())
}

pub fn merge_dirs(dirs: &[PathBuf], out: Option<&Path>) -> Result<()> {
    let Some(first) = dirs.first() else { bail!("name at least one shard folder") };
    let info: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(first.join("sweep.json"))
            .with_context(|| format!("cannot read {}/sweep.json", first.display()))?,
    )?;
    let total = info["points_total"].as_u64().context("sweep.json has no points_total")? as usize;
    let out: PathBuf = out.map_or_else(
        || {
            first.with_file_name(format!(
                "{}-merged",
                first.file_name().map(|f| f.to_string_lossy()).unwrap_or_default()
            ))
        },
        Path::to_path_buf,
    );
    std::fs::create_dir_all(&out)?;
    let inputs: Vec<PathBuf> = dirs.iter().map(|d| d.join("results.csv")).collect();
    let refs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    merge(&refs, &out.join("results.csv"), total)?;
    println!("merged {} shards: all {total} points present once -> {}", dirs.len(), out.join("results.csv").display());
    Ok(())
}
