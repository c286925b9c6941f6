//! `cargo xtask`: the project's command line.
//!
//! * `cargo xtask run [SCENARIO] [--out DIR]`: runs every controller of a
//!   scenario (default: the built-in `paper-circle`), prints the metrics
//!   table, writes CSV logs, figures and `report.html`.
//! * `cargo xtask sweep FILE [--threads N] [--out DIR] [--resume] [--shard K/N]`:
//!   runs a parameter sweep in parallel into `results.csv` and `sweep.json`,
//!   with figures.
//! * `cargo xtask merge DIR... [--out DIR] [--check]`: merges shard outputs
//!   (or only checks that every point is present once).
//! * `cargo xtask reproduce [--out DIR] [--doc FILE] [--img DIR]`: the
//!   paper's section 4 in two conditions and two weight sets, its claims
//!   checked, into `docs/reproduction.md`.
//! * `cargo xtask fault-matrix [--doc FILE]`: every injected fault on every
//!   controller of two scenarios, into `docs/fault-matrix.md`.
//! * `cargo xtask bench-report [--quick] [--from DIR]`: runs the criterion
//!   benchmarks and writes the tables of `docs/benchmarks.md` and the figure
//!   of step time against the horizon.

mod bench_plot;
mod bench_report;
mod bench_results;
mod bench_tables;
mod console;
mod fault_matrix;
mod figure;
mod latency;
mod output;
mod plot;
mod report;
mod reproduce;
mod run;
mod scene;
mod style;
mod sweep;
mod sweep_plot;
mod table;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "cargo xtask", about = "cesmpc tasks", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one scenario with all its controllers: metrics table, CSV logs, figures.
    Run {
        /// Scenario file, or the name of one in scenarios/ (default: built-in paper-circle).
        scenario: Option<PathBuf>,
        /// Output folder (default: out/<scenario name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Overwrite the results of an earlier run in the output folder.
        #[arg(long)]
        force: bool,
        /// Leave the 3-D replay of the runs out of report.html.
        #[arg(long)]
        no_replay: bool,
    },
    /// Run a parameter sweep (scenarios/sweeps/*.toml) in parallel.
    Sweep {
        /// Sweep file.
        file: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Output folder (default: out/sweeps/<sweep name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Continue an interrupted sweep in the output folder.
        #[arg(long)]
        resume: bool,
        /// Run shard K of N (0-based); `--shard N` takes K from
        /// SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX.
        #[arg(long)]
        shard: Option<String>,
    },
    /// Merge the results of sweep shards, checking that no point is missing or duplicated.
    Merge {
        /// Shard output folders (each with results.csv and sweep.json).
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output folder (default: <first>-merged).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Only check that every point is present once; write nothing.
        #[arg(long)]
        check: bool,
    },
    /// Run every injected fault on every controller of the paper's and the
    /// mismatched scenario and write the matrix into docs/fault-matrix.md.
    FaultMatrix {
        /// Markdown file to update between its fault-matrix markers.
        #[arg(long, default_value = "docs/fault-matrix.md")]
        doc: PathBuf,
    },
    /// Reproduce the paper's experiment (section 4): two conditions, the paper's and the
    /// recommended weights, every controller; writes the run folders and report.html, the
    /// tables of docs/reproduction.md and its figures in docs/img/reproduction/.
    Reproduce {
        /// Output folder.
        #[arg(long, default_value = "out/reproduction")]
        out: PathBuf,
        /// Markdown file to update between its reproduction markers.
        #[arg(long, default_value = "docs/reproduction.md")]
        doc: PathBuf,
        /// Folder of the documentation's figures.
        #[arg(long, default_value = "docs/img/reproduction")]
        img: PathBuf,
    },
    /// Measure the tails of each controller's step time (wall and thread CPU time) over
    /// many steps: the scenario, then episodes from random starts around the path's start.
    Latency {
        /// Scenario file, or the name of one in scenarios/.
        scenario: PathBuf,
        /// Steps per controller (default: 1e5, and 1e6 where the first 1e5 say that takes under a minute).
        #[arg(long)]
        steps: Option<usize>,
        /// Largest start offset from the path's start per joint, rad.
        #[arg(long, default_value_t = 0.3)]
        start_error: f64,
        /// Seed of the random starts.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Pin the measuring thread (and any stress threads) to this core.
        #[arg(long)]
        pin: Option<usize>,
        /// Ask for real-time priority (SCHED_FIFO 80); says so when refused.
        #[arg(long)]
        realtime: bool,
        /// Busy neighbour threads running beside the measurement.
        #[arg(long, default_value_t = 0)]
        stress: usize,
        /// Output folder of the histogram (default: out/latency/<scenario name>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run the criterion benchmarks and write the tables of docs/benchmarks.md and
    /// docs/img/step_vs_horizon.svg/png (takes about 10 minutes; --quick about 3).
    BenchReport {
        /// Shorter measurements (noisier).
        #[arg(long)]
        quick: bool,
        /// Report the criterion results already in this folder (e.g. target/criterion) instead of running.
        #[arg(long)]
        from: Option<PathBuf>,
        /// Markdown file to update between its bench-report markers.
        #[arg(long, default_value = "docs/benchmarks.md")]
        doc: PathBuf,
        /// Folder of the figure.
        #[arg(long, default_value = "docs/img")]
        img: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run { scenario, out, force, no_replay } => {
            run::run(scenario.as_deref(), out.as_deref(), force, !no_replay)
        }
        Command::Sweep { file, threads, out, resume, shard } => {
            sweep::sweep(sweep::Options { file: &file, threads, out: out.as_deref(), resume, shard: shard.as_deref() })
        }
        Command::Merge { dirs, out, check } => sweep::merge_dirs(&dirs, out.as_deref(), check),
        Command::FaultMatrix { doc } => fault_matrix::fault_matrix(&doc),
        Command::Reproduce { out, doc, img } => reproduce::with_pinned_blas()
            .and_then(|()| reproduce::reproduce(&reproduce::Options { out: &out, doc: &doc, img: &img })),
        Command::Latency { scenario, steps, start_error, seed, pin, realtime, stress, out } => {
            latency::latency(&latency::Options {
                scenario: &scenario,
                steps,
                start_error,
                seed,
                pin,
                realtime,
                stress,
                out: out.as_deref(),
            })
        }
        Command::BenchReport { quick, from, doc, img } => {
            bench_report::bench_report(&bench_report::Options { quick, from: from.as_deref(), doc: &doc, img: &img })
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
