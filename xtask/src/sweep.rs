//! `cargo xtask sweep` and `cargo xtask merge`.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime};

use anyhow::{Context, Result, bail};
use cesmpc_sweep::{Point, Sweep, check_shards, merge, resume, run_points};

use crate::console::say;
use crate::output::with_output_folder;
use crate::report::{self, Block, Stamp, git_revision, host, utc};
use crate::table::Table;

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
    say!(
        "sweep {}: {} points in total, {} in shard {k}/{n}, {} already done, {} to run on {threads} threads -> {}",
        sweep.name,
        sweep.points.len(),
        in_shard,
        in_shard - points.len(),
        points.len(),
        results.display()
    )?;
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
        let json = serde_json::to_string_pretty(&info)?;
        folder.write_bytes("sweep.json", json.as_bytes())?;
        // Figures of a whole sweep only, not of one shard.
        let figures = if n == 1 { crate::sweep_plot::all(&sweep, &results, folder)? } else { Vec::new() };
        let page = sweep_page(&sweep, o.file, &results, &json, &figures)?;
        folder.write_bytes("report.html", page.as_bytes())?;
        Ok(figures.len())
    })?;
    say!(
        "ran {} points in {wall:.1} s ({:.2} points/s), {} with errors or failed runs; wrote {} and sweep.json",
        totals.run,
        totals.run as f64 / wall.max(1e-9),
        totals.failures,
        results.display()
    )?;
    if n == 1 {
        say!("wrote {figures} figures (SVG and PNG) and report.html to {}", out.display())?;
    }
    Ok(())
}

/// Rows of results.csv shown in report.html (the file has them all).
const REPORT_ROWS: usize = 500;

/// The sweep's `report.html`: the results table, the figures, the sweep
/// file and the run's `sweep.json`.
fn sweep_page(
    sweep: &Sweep,
    file: &Path,
    results: &Path,
    json: &str,
    figures: &[crate::figure::Drawn],
) -> Result<String> {
    let mut reader = csv::Reader::from_path(results).with_context(|| format!("cannot read {}", results.display()))?;
    let header: Vec<String> = reader.headers()?.iter().map(str::to_owned).collect();
    let mut rows = Vec::new();
    let mut total = 0;
    for record in reader.records() {
        let record = record?;
        total += 1;
        if rows.len() < REPORT_ROWS {
            rows.push(record.iter().map(str::to_owned).collect());
        }
    }
    let shown = if total > rows.len() { format!(" (the first {} of {total} rows)", rows.len()) } else { String::new() };
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    let mut blocks = vec![Block::Paragraph(format!(
        "{} points of the sweep `{}` over {}; every row of results.csv is a point and a controller.",
        sweep.points.len(),
        sweep.name,
        sweep.axes.iter().map(|a| a.field.as_str()).collect::<Vec<_>>().join(" x ")
    ))];
    blocks.push(Block::Heading("Figures".into()));
    blocks.extend(figures.iter().map(|(name, svg)| Block::Figure { name, svg }));
    blocks.push(Block::Heading("Results".into()));
    blocks.push(Block::Table(Table::new(&format!("results.csv{shown}"), &header, rows)));
    let text = std::fs::read_to_string(file).unwrap_or_default();
    blocks.push(Block::Text { title: format!("Sweep file ({})", file.display()), text });
    blocks.push(Block::Text { title: "sweep.json".into(), text: json.to_owned() });
    Ok(report::page(&format!("Sweep {}", sweep.name), &blocks, &Stamp::here()))
}

pub fn merge_dirs(dirs: &[PathBuf], out: Option<&Path>, check: bool) -> Result<()> {
    let Some(first) = dirs.first() else { bail!("name at least one shard folder") };
    // A shard writes sweep.json when it ends: any ended shard gives the
    // sweep's size (a cancelled one has none).
    let mut shards = Vec::new();
    for dir in dirs {
        if let Ok(text) = std::fs::read_to_string(dir.join("sweep.json")) {
            let info: serde_json::Value =
                serde_json::from_str(&text).with_context(|| format!("{}/sweep.json does not parse", dir.display()))?;
            shards.push(info);
        }
    }
    let Some(info) = shards.first().cloned() else {
        bail!(
            "none of the {} shard folders holds a sweep.json (a shard writes it when it ends): no shard has ended",
            dirs.len()
        )
    };
    let total = info["points_total"].as_u64().context("sweep.json has no points_total")? as usize;
    let inputs: Vec<PathBuf> = dirs.iter().map(|d| d.join("results.csv")).collect();
    let refs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    if check {
        check_shards(&refs, total)?;
        say!("{} shards: all {total} points present once", dirs.len())?;
        return Ok(());
    }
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
    let results = out.join("results.csv");
    merge(&refs, &results, total)?;
    say!("merged {} shards: all {total} points present once -> {}", dirs.len(), results.display())?;
    // The merged folder as a whole sweep's: sweep.json with every shard's
    // provenance and, when the sweep file is found from here, the figures
    // and report.html.
    let merged = serde_json::json!({
        "sweep": info["sweep"],
        "sweep_file": info["sweep_file"],
        "points_total": total,
        "merged_from": dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>(),
        "shards": shards,
    });
    let file = PathBuf::from(info["sweep_file"].as_str().unwrap_or_default());
    let sweep = Sweep::load(&file).ok();
    let figures = with_output_folder(&out, |folder| {
        let json = serde_json::to_string_pretty(&merged)?;
        folder.write_bytes("sweep.json", json.as_bytes())?;
        let Some(sweep) = &sweep else { return Ok(None) };
        let figures = crate::sweep_plot::all(sweep, &results, folder)?;
        let page = sweep_page(sweep, &file, &results, &json, &figures)?;
        folder.write_bytes("report.html", page.as_bytes())?;
        Ok(Some(figures.len()))
    })?;
    match figures {
        Some(n) => say!("wrote sweep.json, {n} figures (SVG and PNG) and report.html to {}", out.display())?,
        None => say!(
            "wrote sweep.json to {}; the sweep file {} is not found from here, so no figures or report.html",
            out.display(),
            file.display()
        )?,
    }
    Ok(())
}
