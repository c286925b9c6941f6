//! `cargo xtask run`.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::Result;
use cesmpc_scenario::{ControllerRun, Robot, Scenario, Setup, SetupVisitor};

use crate::output::{OutputFolder, with_output_folder};
use crate::{plot, table};

/// The built-in default scenario (the same text as `scenarios/paper-circle.toml`).
pub(crate) const DEFAULT_SCENARIO: &str = include_str!("../../scenarios/paper-circle.toml");

/// Resolves the scenario argument: a file, or a name in `scenarios/`.
fn load(arg: Option<&Path>) -> Result<Scenario> {
    let Some(arg) = arg else {
        println!("scenario: built-in default `paper-circle` (scenarios/paper-circle.toml)");
        return Ok(Scenario::from_toml(DEFAULT_SCENARIO, "built-in paper-circle")?);
    };
    let named = Path::new("scenarios").join(arg).with_extension("toml");
    let path = if !arg.exists() && named.exists() { named } else { arg.to_path_buf() };
    println!("scenario: {}", path.display());
    Ok(Scenario::load(&path)?)
}

pub fn run(scenario: Option<&Path>, out: Option<&Path>, force: bool) -> Result<()> {
    let scenario = load(scenario)?;
    let setup = scenario.build()?;
    let out: PathBuf = out.map_or_else(|| Path::new("out").join(setup.name()), Path::to_path_buf);
    refuse_to_overwrite(&out, force)?;
    setup.visit(Outputs { description: &scenario.spec.description, out: &out })
}

/// Existing results are never overwritten silently: an output folder that
/// already holds files is refused unless `force` is given.
fn refuse_to_overwrite(out: &Path, force: bool) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(out) else { return Ok(()) };
    let count = entries.count();
    if count > 0 && !force {
        anyhow::bail!(
            "{} already holds {count} files (an earlier run?): pass --force to overwrite them, or choose another --out",
            out.display()
        );
    }
    Ok(())
}

/// Runs every controller of a setup and writes the tables, logs and figures.
struct Outputs<'a> {
    description: &'a str,
    out: &'a Path,
}

impl SetupVisitor for Outputs<'_> {
    type Output = Result<()>;

    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) -> Result<()> {
        write_outputs(setup, self.description, self.out)
    }
}

fn write_outputs<R: Robot<N, D>, const N: usize, const D: usize>(
    setup: &Setup<R, N, D>,
    description: &str,
    out: &Path,
) -> Result<()> {
    let runs = setup.run_all()?;

    println!("{}", table::header(setup, description));
    println!("{}", table::contour_table(&runs));
    println!("{}", table::joint_table(&runs));
    if let Some(dual) = table::dual_mode_table(&runs) {
        println!("{dual}");
    }
    if let Some(faults) = table::fault_table(setup, &runs) {
        println!("{faults}");
    }
    for run in &runs {
        if let cesmpc_sim::Outcome::Failed { t, reason } = &run.log.outcome {
            println!("note: {} stopped at t = {t:.3} s: {reason}", run.name);
        }
    }
    let figures = with_output_folder(out, |folder| {
        write_logs(setup, &runs, folder)?;
        folder.write_bytes("metrics.csv", table::metrics_csv(setup, &runs).as_bytes())?;
        plot::all(setup, &runs, folder)
    })?;
    println!("\nwrote {} CSV logs, metrics.csv and {} figures (SVG and PNG) to {}", runs.len(), figures, out.display());
    Ok(())
}

fn write_logs<R, const N: usize, const D: usize>(
    setup: &Setup<R, N, D>,
    runs: &[ControllerRun<N, D>],
    out: &mut OutputFolder,
) -> Result<()> {
    for run in runs {
        out.write(&format!("{}.csv", run.name), |path| {
            let file = File::create(path)?;
            Ok(cesmpc_sim::write_csv(BufWriter::new(file), &run.log, &setup.reference, &run.metrics)?)
        })?;
    }
    Ok(())
}
