//! `cargo xtask`: the project's command line.
//!
//! * `cargo xtask run [SCENARIO] [--out DIR]`: runs every controller of a
//!   scenario (default: the built-in `paper-circle`), prints the metrics
//!   table, writes CSV logs and figures.

mod plot;
mod run;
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
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run { scenario, out } => run::run(scenario.as_deref(), out.as_deref()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
