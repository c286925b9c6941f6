//! `cargo xtask run`.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::Result;
use cesmpc_scenario::{ControllerRun, Robot, RunsVisitor, Scenario, Setup};

use crate::console::say;
use crate::output::{OutputFolder, with_output_folder};
use crate::report::{self, Block, Stamp};
use crate::table::Table;
use crate::{figure, plot, table};

/// The built-in default scenario (the same text as `scenarios/paper-circle.toml`).
pub(crate) const DEFAULT_SCENARIO: &str = include_str!("../../scenarios/paper-circle.toml");

/// Resolves the scenario argument: a file, or a name in `scenarios/`.
pub(crate) fn load(arg: Option<&Path>) -> Result<Scenario> {
    let Some(arg) = arg else {
        say!("scenario: built-in default `paper-circle` (scenarios/paper-circle.toml)")?;
        return Ok(Scenario::from_toml(DEFAULT_SCENARIO, "built-in paper-circle")?);
    };
    let named = Path::new("scenarios").join(arg).with_extension("toml");
    let path = if !arg.exists() && named.exists() { named } else { arg.to_path_buf() };
    say!("scenario: {}", path.display())?;
    Ok(Scenario::load(&path)?)
}

/// `replay`: report.html has the 3-D replay of the runs.
pub fn run(scenario: Option<&Path>, out: Option<&Path>, force: bool, replay: bool) -> Result<()> {
    let scenario = load(scenario)?;
    let setup = scenario.build()?;
    let out: PathBuf = out.map_or_else(|| Path::new("out").join(setup.name()), Path::to_path_buf);
    refuse_to_overwrite(&out, force)?;
    setup.run_all_visit(Outputs { scenario: &scenario, out: &out, replay })?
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
    scenario: &'a Scenario,
    out: &'a Path,
    replay: bool,
}

impl RunsVisitor for Outputs<'_> {
    type Output = Result<()>;

    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(
        self,
        setup: &Setup<R, N, D>,
        runs: &[ControllerRun<N, D>],
    ) -> Result<()> {
        say!("{}", table::header(setup, self.scenario.description()))?;
        for t in tables(setup, runs) {
            say!("{t}")?;
        }
        for note in notes(runs) {
            say!("{note}")?;
        }
        let figures = write_folder(setup, runs, self.scenario, self.out, self.replay)?.len();
        say!(
            "\nwrote {} CSV logs, metrics.csv, {figures} figures (SVG and PNG) and report.html to {}",
            runs.len(),
            self.out.display()
        )?;
        Ok(())
    }
}

/// The tables of a run, in the order they are printed.
pub(crate) fn tables<R, const N: usize, const D: usize>(
    setup: &Setup<R, N, D>,
    runs: &[ControllerRun<N, D>],
) -> Vec<Table> {
    let mut tables = vec![table::contour_table(runs), table::joint_table(runs), table::step_table(runs)];
    tables.extend(table::dual_mode_table(runs));
    tables.extend(table::fault_table(setup, runs));
    tables
}

/// A line for every run that stopped early.
fn notes<const N: usize, const D: usize>(runs: &[ControllerRun<N, D>]) -> Vec<String> {
    runs.iter()
        .filter_map(|run| match &run.log.outcome {
            cesmpc_sim::Outcome::Failed { t, reason } => {
                Some(format!("note: {} stopped at t = {t:.3} s: {reason}", run.name))
            }
            _ => None,
        })
        .collect()
}

/// Writes a run's folder whole: the CSV logs, `metrics.csv`, the figures and
/// `report.html` (with the runs' replay when `replay`); returns the
/// figures.
pub(crate) fn write_folder<R: Robot<N, D>, const N: usize, const D: usize>(
    setup: &Setup<R, N, D>,
    runs: &[ControllerRun<N, D>],
    scenario: &Scenario,
    out: &Path,
    replay: bool,
) -> Result<Vec<figure::Drawn>> {
    with_output_folder(out, |folder| {
        write_logs(setup, runs, folder)?;
        folder.write_bytes("metrics.csv", table::metrics_csv(setup, runs).as_bytes())?;
        let figures = plot::all(setup, runs, folder)?;
        let mut blocks = vec![Block::Paragraph(table::header(setup, scenario.description()))];
        blocks.extend(notes(runs).into_iter().map(Block::Paragraph));
        blocks.push(Block::Heading("Tables".into()));
        blocks.extend(tables(setup, runs).into_iter().map(Block::Table));
        blocks.push(Block::Heading("Figures".into()));
        blocks.extend(figures.iter().map(|(name, svg)| Block::Figure { name, svg }));
        if replay {
            blocks.push(Block::Heading("Replay".into()));
            let runs: Vec<cesmpc_replay::Run> = runs.iter().map(cesmpc_replay::Run::of).collect();
            blocks.push(Block::Replay(cesmpc_replay::section(setup, &runs)?));
        }
        let text = scenario.text().map_or_else(|| format!("{:#?}", scenario.spec()), str::to_owned);
        blocks.push(Block::Text { title: format!("Scenario ({})", scenario.source), text });
        let page = report::page(&format!("Run of {}", setup.name), &blocks, &Stamp::here());
        folder.write_bytes("report.html", page.as_bytes())?;
        Ok(figures)
    })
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
