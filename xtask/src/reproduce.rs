//! `cargo xtask reproduce`: the paper's experiment (section 4) in one
//! command. Two conditions (`scenarios/reproduction/`: the simulation of
//! section 4.1, and an experiment-like stand-in for the platform of section
//! 4.2), each with the paper's weights (R = 0) and with the recommended
//! R = 1e-8 (ERRATA 10), every controller of the paper: CTC, the MPC of
//! \[33\] as printed and as its one-step minimiser, the condensed MPC
//! (λ = 0) and CES-MPC in its single, terminal and dual modes. Each of the
//! four runs gets the folder of `cargo xtask run` (logs, metrics, figures,
//! `report.html`); the paper's quantities and its claims, checked one by
//! one, are written between the markers of `docs/reproduction.md` and into
//! `report.html` of the output folder; the figures of the paper-weight runs
//! go to `docs/img/reproduction/`.

use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use cesmpc_scenario::{ControllerRun, Robot, RunsVisitor, Scenario, Setup};

use crate::console::say;
use crate::output::{splice, with_output_folder};
use crate::report::{self, Block, Stamp};
use crate::table::Table;
use crate::table::significant;

/// The two conditions: name and scenario text.
const CONDITIONS: [(&str, &str); 2] = [
    ("simulation", include_str!("../../scenarios/reproduction/simulation.toml")),
    ("experiment-like", include_str!("../../scenarios/reproduction/experiment-like.toml")),
];

/// The recommended torque weight R, 1/(N m)² (ERRATA 10: R = 0 leaves the
/// MPC's velocity chatter undamped).
pub const RECOMMENDED_R: f64 = 1e-8;

/// The weight sets every condition runs with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Weights {
    /// The paper's: Q1 = 10 I, Q2 = 0, R = 0.
    Paper,
    /// The same with R = 1e-8 for the condensed MPCs.
    Recommended,
}

impl Weights {
    fn label(self) -> &'static str {
        match self {
            Weights::Paper => "paper weights (R = 0)",
            Weights::Recommended => "recommended (R = 1e-8)",
        }
    }
    fn suffix(self) -> &'static str {
        match self {
            Weights::Paper => "",
            Weights::Recommended => "-recommended",
        }
    }
}

/// One of the four runs: a condition with a weight set.
struct Setting {
    condition: &'static str,
    /// The condition's scenario text.
    text: &'static str,
    weights: Weights,
}

impl Setting {
    fn all() -> Vec<Self> {
        CONDITIONS
            .iter()
            .flat_map(|&(condition, text)| {
                [Weights::Paper, Weights::Recommended].map(|weights| Setting { condition, text, weights })
            })
            .collect()
    }
    fn name(&self) -> String {
        format!("{}{}", self.condition, self.weights.suffix())
    }
    fn label(&self) -> String {
        format!("{}, {}", self.condition, self.weights.label())
    }
    /// The scenario: the condition's file, with R = 1e-8 on every MPC and
    /// CES-MPC table for the recommended weights.
    fn scenario(&self) -> Result<Scenario> {
        let text = self.text;
        let source = format!("scenarios/reproduction/{}.toml", self.condition);
        if self.weights == Weights::Paper {
            return Ok(Scenario::from_toml(text, &source)?);
        }
        // The text with `r = 0` replaced in the MPC and CES-MPC tables (the
        // comments kept; checked by a test against the parsed scenario).
        let mut text =
            text.replacen(&format!("name = \"{}\"", self.condition), &format!("name = \"{}\"", self.name()), 1);
        let mut pieces: Vec<String> = text.split("\n[controller.").map(str::to_owned).collect();
        for piece in pieces.iter_mut().skip(1) {
            let name = piece.split(']').next().unwrap_or("").to_owned();
            let kind = piece
                .lines()
                .find_map(|l| l.strip_prefix("kind = \"").and_then(|k| k.split('"').next()))
                .unwrap_or(&name)
                .to_owned();
            if kind == "mpc" || kind == "ces-mpc" {
                *piece = piece.replacen("\nr = 0\n", &format!("\nr = {RECOMMENDED_R:e}  # recommended\n"), 1);
            }
        }
        text = pieces.join("\n[controller.");
        Ok(Scenario::from_toml(&text, &format!("{source} (recommended weights)"))?)
    }
}

/// The quantities the paper reports, and what its claims need, of one
/// controller's run.
#[derive(Debug, Clone)]
struct Row {
    name: String,
    completed: bool,
    contour_max: f64,
    contour_rms: f64,
    contour_max_settled: f64,
    contour_rms_settled: f64,
    settle_time: Option<f64>,
    /// Signed mean of q - q_r per joint, deg (the paper's "mean error").
    joint_mean: Vec<f64>,
    /// Mean of |q - q_r| per joint, deg.
    joint_mean_abs: Vec<f64>,
    /// Applied torque range per joint over the first second, N m.
    torque_first_second: Vec<(f64, f64)>,
    /// Total variation of the applied torque per joint, N m.
    variation: Vec<f64>,
    /// Fraction of steps with the applied torque at its limit on some joint.
    at_limit: f64,
    /// The same over the steps from [`TRANSIENT`] on.
    at_limit_after_transient: f64,
    /// Dual mode: the time from which the run stays in the terminal set
    /// (the local law to the end), if it does.
    stays_local_from: Option<f64>,
}

impl Row {
    /// The row of `run` on an arm with the torque limits `limit` (N m).
    fn of<const N: usize, const D: usize>(run: &ControllerRun<N, D>, limit: &[f64]) -> Self {
        let m = &run.metrics;
        let at = |tau: &[f64]| tau.iter().zip(limit).any(|(t, l)| t.abs() >= l * (1.0 - 1e-9));
        // The fraction of the steps from `from` (s) on with a torque at its limit.
        let fraction = |from: f64| {
            let (at_limit, steps) = run
                .log
                .rows
                .iter()
                .filter(|r| r.t >= from)
                .fold((0, 0), |(n, all), r| (n + usize::from(at(r.tau.as_slice())), all + 1));
            at_limit as f64 / steps.max(1) as f64
        };
        let (at_limit, at_limit_after_transient) = (fraction(f64::NEG_INFINITY), fraction(TRANSIENT));
        let stays_local_from = crate::table::dual_reports(run).and_then(|modes| {
            let last_mpc = modes.iter().rposition(|m| !crate::table::is_local(m));
            match last_mpc {
                None => run.log.rows.first().map(|r| r.t),
                Some(k) => run.log.rows.get(k + 1).map(|r| r.t),
            }
        });
        Self {
            name: run.name.clone(),
            completed: m.completed,
            contour_max: m.contour_max,
            contour_rms: m.contour_rms,
            contour_max_settled: m.contour_max_settled,
            contour_rms_settled: m.contour_rms_settled,
            settle_time: m.settle_time,
            joint_mean: m.joint_error_mean.iter().copied().collect(),
            joint_mean_abs: m.joint_error_mean_abs.iter().copied().collect(),
            torque_first_second: m.torque_first_second.iter().map(|r| (r.min, r.max)).collect(),
            variation: m.torque_variation.iter().copied().collect(),
            at_limit,
            at_limit_after_transient,
            stays_local_from,
        }
    }
}

/// One setting's rows and figures.
struct Outcome {
    setting: Setting,
    rows: Vec<Row>,
    figures: Vec<crate::figure::Drawn>,
    folder: PathBuf,
}

/// Runs a setup, writes its folder as `cargo xtask run` does, and keeps
/// the rows.
struct RunSetting<'a> {
    scenario: &'a Scenario,
    out: Option<&'a Path>,
}

impl RunsVisitor for RunSetting<'_> {
    type Output = Result<(Vec<Row>, Vec<crate::figure::Drawn>)>;
    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(
        self,
        setup: &Setup<R, N, D>,
        runs: &[ControllerRun<N, D>],
    ) -> Self::Output {
        let figures = match self.out {
            Some(out) => crate::run::write_folder(setup, runs, self.scenario, out, true)?,
            None => Vec::new(),
        };
        let limit = setup.plant_settings.torque_limit;
        Ok((runs.iter().map(|r| Row::of(r, limit.as_slice())).collect(), figures))
    }
}

/// Runs the four settings; with `out`, writes each one's folder.
fn run_all(out: Option<&Path>) -> Result<Vec<Outcome>> {
    Setting::all()
        .into_iter()
        .map(|setting| {
            let scenario = setting.scenario()?;
            let folder = out.map(|o| o.join(setting.name())).unwrap_or_default();
            let (rows, figures) = scenario
                .build()?
                .run_all_visit(RunSetting { scenario: &scenario, out: out.map(|_| folder.as_path()) })?
                .with_context(|| setting.label())?;
            Ok(Outcome { setting, rows, figures, folder })
        })
        .collect()
}

fn mm(v: f64) -> String {
    significant(v * 1e3)
}

fn joints4(v: &[f64]) -> String {
    v.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(" / ")
}

fn joints(v: &[f64]) -> String {
    v.iter().map(|x| significant(*x)).collect::<Vec<_>>().join(" / ")
}

/// The paper's quantities of one setting.
fn quantities(o: &Outcome) -> Table {
    let rows = o
        .rows
        .iter()
        .map(|r| {
            let mut row = vec![
                r.name.clone(),
                mm(r.contour_max),
                mm(r.contour_rms),
                mm(r.contour_max_settled),
                r.settle_time.map_or("never".into(), |t| format!("{t:.3}")),
                joints(&r.joint_mean),
                joints(&r.joint_mean_abs),
            ];
            row.extend(
                r.torque_first_second.iter().map(|(lo, hi)| format!("{} to {}", significant(*lo), significant(*hi))),
            );
            row.push(joints(&r.variation));
            row.push(significant(100.0 * r.at_limit));
            if !r.completed {
                row[0].push_str(" (stopped)");
            }
            row
        })
        .collect();
    Table::new(
        &o.setting.label(),
        &[
            "controller",
            "max contour [mm]",
            "RMS contour [mm]",
            "max after 1 s [mm]",
            "settle [s]",
            "mean e, joint 1 / 2 [deg]",
            "mean |e|, joint 1 / 2 [deg]",
            "tau1 first 1 s [N m]",
            "tau2 first 1 s [N m]",
            "torque variation, joint 1 / 2 [N m]",
            "at a torque limit [%]",
        ],
        rows,
    )
}

/// The CES-MPC modes whose claims are checked.
const MODES: [&str; 3] = ["ces-mpc-single", "ces-mpc-terminal", "ces-mpc-dual"];

/// A yes/no verdict with the numbers it rests on.
fn verdict(holds: bool, numbers: String) -> String {
    format!("{} ({numbers})", if holds { "yes" } else { "no" })
}

/// The claims of the paper checked in one setting: a row per claim and
/// CES-MPC mode.
fn claims(o: &Outcome) -> Vec<(String, String)> {
    let find = |n: &str| o.rows.iter().find(|r| r.name == n);
    let (Some(ctc), Some(mpc)) = (find("ctc"), find("mpc")) else { return Vec::new() };
    let width = |r: &Row, j: usize| r.torque_first_second[j].1 - r.torque_first_second[j].0;
    let settle = |r: &Row| r.settle_time.unwrap_or(f64::INFINITY);
    let time = |r: &Row| r.settle_time.map_or("never".to_owned(), |t| format!("{t:.3} s"));
    let mut out = Vec::new();
    for mode in MODES {
        let Some(ces) = find(mode) else { continue };
        let short = mode.trim_start_matches("ces-mpc-");
        out.push((
            format!("contour RMS smaller than CTC's and MPC's ({short})"),
            verdict(
                ces.contour_rms < ctc.contour_rms && ces.contour_rms < mpc.contour_rms,
                format!("{} vs {} / {} mm", mm(ces.contour_rms), mm(ctc.contour_rms), mm(mpc.contour_rms)),
            ),
        ));
        out.push((
            format!("max contour error smaller ({short})"),
            verdict(
                ces.contour_max < ctc.contour_max && ces.contour_max < mpc.contour_max,
                format!("{} vs {} / {} mm", mm(ces.contour_max), mm(ctc.contour_max), mm(mpc.contour_max)),
            ),
        ));
        out.push((
            format!("converges faster: settles in the 1 mm tube first ({short})"),
            verdict(
                settle(ces) < settle(ctc) && settle(ces) < settle(mpc),
                format!("{} vs {} / {}", time(ces), time(ctc), time(mpc)),
            ),
        ));
        let larger = (0..ces.joint_mean_abs.len()).filter(|&j| ces.joint_mean_abs[j] > mpc.joint_mean_abs[j]).count();
        out.push((
            format!("joint tracking error larger than MPC's ({short})"),
            verdict(
                larger == ces.joint_mean_abs.len(),
                format!("mean |e| {} vs {} deg", joints4(&ces.joint_mean_abs), joints4(&mpc.joint_mean_abs)),
            ),
        ));
        let n = ces.torque_first_second.len();
        let smaller = (0..n).filter(|&j| width(ces, j) < width(mpc, j)).count();
        out.push((
            format!("torque range in the first second smaller than MPC's ({short})"),
            verdict(
                smaller == n,
                format!(
                    "{} vs {} N m",
                    (0..n).map(|j| format!("{:.2}", width(ces, j))).collect::<Vec<_>>().join(" / "),
                    (0..n).map(|j| format!("{:.2}", width(mpc, j))).collect::<Vec<_>>().join(" / ")
                ),
            ),
        ));
        let smaller = (0..n).filter(|&j| ces.variation[j] < mpc.variation[j]).count();
        out.push((
            format!("total torque variation smaller than MPC's ({short})"),
            verdict(
                smaller == n,
                format!(
                    "{} vs {} N m",
                    ces.variation.iter().map(|v| format!("{v:.1}")).collect::<Vec<_>>().join(" / "),
                    mpc.variation.iter().map(|v| format!("{v:.1}")).collect::<Vec<_>>().join(" / ")
                ),
            ),
        ));
    }
    if let Some(dual) = find("ces-mpc-dual") {
        let stays = dual.stays_local_from.map_or("never stays in the terminal set".to_owned(), |t| {
            format!("in the terminal set from {t:.3} s to the end")
        });
        out.push((
            "the dual mode is stable: runs to the end and stays in its terminal set once there".to_owned(),
            verdict(
                dual.completed && dual.stays_local_from.is_some(),
                match dual.settle_time {
                    Some(t) => format!("{stays}; in the 1 mm tube from {t:.3} s"),
                    None => format!("{stays}; never settles in the 1 mm tube"),
                },
            ),
        ));
    }
    out
}

/// The start transient excluded from the bound count of the deployable
/// claims, s.
const TRANSIENT: f64 = 0.5;

/// The targets of the deployable CES-MPC, checked in every
/// setting that has the deployable rows: settled contour RMS at most
/// 0.25 mm, torque variation at most twice CTC's on every joint, a torque at
/// its bound in at most 1 % of the steps after 0.5 s, and a settled contour
/// RMS below CTC's and the deployable MPC's.
fn deployable_table(outcomes: &[Outcome]) -> Table {
    let with: Vec<&Outcome> =
        outcomes.iter().filter(|o| o.rows.iter().any(|r| r.name == "ces-mpc-deployable")).collect();
    let per: Vec<Vec<(String, String)>> = with
        .iter()
        .map(|o| {
            let find = |n: &str| o.rows.iter().find(|r| r.name == n);
            let (Some(ces), Some(ctc), Some(mpc)) = (find("ces-mpc-deployable"), find("ctc"), find("mpc-deployable"))
            else {
                return Vec::new();
            };
            let list = |v: &[f64]| v.iter().map(|x| format!("{x:.1}")).collect::<Vec<_>>().join(" / ");
            let within = (0..ces.variation.len()).all(|j| ces.variation[j] <= 2.0 * ctc.variation[j]);
            vec![
                (
                    "settled contour RMS at most 0.25 mm".to_owned(),
                    verdict(ces.contour_rms_settled <= 0.25e-3, format!("{} mm", mm(ces.contour_rms_settled))),
                ),
                (
                    "torque variation at most twice CTC's on every joint".to_owned(),
                    verdict(within, format!("{} vs {} N m", list(&ces.variation), list(&ctc.variation))),
                ),
                (
                    format!("a torque at its bound in at most 1 % of the steps after {TRANSIENT} s"),
                    verdict(
                        ces.at_limit_after_transient <= 0.01,
                        format!("{:.1} %", 100.0 * ces.at_limit_after_transient),
                    ),
                ),
                (
                    "settled contour RMS below CTC's and the deployable MPC's".to_owned(),
                    verdict(
                        ces.contour_rms_settled < ctc.contour_rms_settled
                            && ces.contour_rms_settled < mpc.contour_rms_settled,
                        format!(
                            "{} vs {} / {} mm",
                            mm(ces.contour_rms_settled),
                            mm(ctc.contour_rms_settled),
                            mm(mpc.contour_rms_settled)
                        ),
                    ),
                ),
            ]
        })
        .collect();
    side_by_side(
        "The deployable configuration against its targets",
        "target (ces-mpc-deployable); numbers: CES-MPC vs CTC (raw readings) / deployable MPC",
        &with,
        &per,
    )
}

/// Verdicts of several settings side by side: a row per statement (named
/// as in the first setting), a column per setting.
fn side_by_side(title: &str, first_column: &str, outcomes: &[&Outcome], per: &[Vec<(String, String)>]) -> Table {
    let rows = per
        .first()
        .map(|first| {
            first
                .iter()
                .enumerate()
                .map(|(i, (statement, _))| {
                    let mut row = vec![statement.clone()];
                    row.extend(per.iter().map(|c| c.get(i).map_or(String::new(), |(_, v)| v.clone())));
                    row
                })
                .collect()
        })
        .unwrap_or_default();
    let labels: Vec<String> = outcomes.iter().map(|o| o.setting.label()).collect();
    let mut header = vec![first_column];
    header.extend(labels.iter().map(String::as_str));
    Table::new(title, &header, rows)
}

/// The claims of every setting side by side.
fn claims_table(outcomes: &[Outcome]) -> Table {
    let per: Vec<Vec<(String, String)>> = outcomes.iter().map(claims).collect();
    let all: Vec<&Outcome> = outcomes.iter().collect();
    side_by_side(
        "The paper's claims, setting by setting",
        "claim (CES-MPC mode); numbers: CES-MPC vs CTC / MPC",
        &all,
        &per,
    )
}

/// The generated sections of docs/reproduction.md: marker name and text.
/// The generated sections of docs/reproduction.md from the claims table
/// and the quantities table of every setting (titled by its label).
fn sections(claims: &Table, deployable: &Table, quantities: &[Table]) -> Vec<(&'static str, String)> {
    let mut quantities_md = String::new();
    for table in quantities {
        let _ = write!(quantities_md, "\n**{}**\n\n{}", table.title, table.markdown());
    }
    vec![
        ("reproduction-claims", claims.markdown()),
        ("reproduction-deployable", deployable.markdown()),
        ("reproduction-quantities", quantities_md),
    ]
}

/// The figures copied into the documentation (PNG, paper weights).
const DOC_FIGURES: [&str; 5] = ["path", "contour_error", "joint_error", "torque", "mode"];

pub struct Options<'a> {
    pub out: &'a Path,
    pub doc: &'a Path,
    pub img: &'a Path,
}

/// The OpenBLAS kernels the reproduction runs with on x86-64, whatever the
/// CPU: the SDP of the terminal ingredients calls BLAS, and the kernels of
/// another CPU family (e.g. AVX-512 ones) round differently, which the
/// chattering terminal mode under encoder noise amplifies into the third
/// digit of the experiment-like condition's numbers. Haswell's (AVX2, FMA)
/// run on every x86-64 CPU of the last decade, Intel's and AMD's alike.
const BLAS_CORE: &str = "Haswell";

/// Runs this command again with OpenBLAS pinned to [`BLAS_CORE`] (read by
/// the library when it loads, so the process must start with it), unless
/// the variable is already set (by the user, or by this re-run) or the CPU
/// lacks AVX2 and FMA; returns only when it does not run again.
///
/// # Errors
/// When the command cannot be started again.
pub fn with_pinned_blas() -> Result<()> {
    #[cfg(all(unix, target_arch = "x86_64"))]
    if std::env::var_os("OPENBLAS_CORETYPE").is_none()
        && std::arch::is_x86_feature_detected!("avx2")
        && std::arch::is_x86_feature_detected!("fma")
    {
        use std::os::unix::process::CommandExt;
        let exe = std::env::current_exe().context("cannot find the running executable")?;
        let error = std::process::Command::new(exe)
            .args(std::env::args_os().skip(1))
            .env("OPENBLAS_CORETYPE", BLAS_CORE)
            .exec();
        return Err(error).context("cannot run the reproduction again with OPENBLAS_CORETYPE set");
    }
    Ok(())
}

pub fn reproduce(o: &Options) -> Result<()> {
    let clock = Instant::now();
    let outcomes = run_all(Some(o.out))?;
    let claims = claims_table(&outcomes);
    let deployable = deployable_table(&outcomes);
    let tables: Vec<Table> = outcomes.iter().map(quantities).collect();
    for (marker, text) in sections(&claims, &deployable, &tables) {
        splice(o.doc, marker, &text)?;
    }
    std::fs::create_dir_all(o.img).with_context(|| format!("cannot create {}", o.img.display()))?;
    for outcome in outcomes.iter().filter(|x| x.setting.weights == Weights::Paper) {
        for figure in DOC_FIGURES {
            let from = outcome.folder.join(format!("{figure}.png"));
            let to = o.img.join(format!("{}-{figure}.png", outcome.setting.name()));
            std::fs::copy(&from, &to).with_context(|| format!("cannot copy {} to {}", from.display(), to.display()))?;
        }
    }
    let mut blocks = vec![Block::Paragraph(
        "The paper's experiment (section 4) in two conditions, each with the paper's weights and with the recommended \
         R = 1e-8; every run's own folder (below) has its logs, metrics, figures and report.html. docs/reproduction.md \
         explains the settings and discusses the claims."
            .into(),
    )];
    say!("{claims}")?;
    say!("{deployable}")?;
    for table in &tables {
        say!("{table}")?;
    }
    blocks.push(Block::Table(claims));
    blocks.push(Block::Table(deployable));
    for (outcome, table) in outcomes.iter().zip(tables) {
        blocks.push(Block::Heading(outcome.setting.label()));
        blocks.push(Block::Paragraph(format!("Folder: {}", outcome.folder.display())));
        blocks.push(Block::Table(table));
        blocks.extend(outcome.figures.iter().map(|(name, svg)| Block::Figure { name, svg }));
    }
    with_output_folder(o.out, |folder| {
        folder.write_bytes("report.html", report::page("Reproduction of the paper", &blocks, &Stamp::here()).as_bytes())
    })?;
    say!(
        "\nwrote {} run folders and report.html to {}, the tables to {}, the figures to {} ({:.1} s)",
        outcomes.len(),
        o.out.display(),
        o.doc.display(),
        o.img.display(),
        clock.elapsed().as_secs_f64()
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_recommended_weights_change_only_the_torque_weight_of_the_condensed_mpcs() {
        let (condition, text) = CONDITIONS[0];
        assert_eq!(condition, "simulation");
        let paper = Setting { condition, text, weights: Weights::Paper }.scenario().unwrap();
        let recommended = Setting { condition, text, weights: Weights::Recommended }.scenario().unwrap();
        assert_eq!(recommended.name(), "simulation-recommended");
        let (a, b) = (&paper.spec().controller.0, &recommended.spec().controller.0);
        assert_eq!(a.len(), b.len());
        let mut changed = 0;
        for ((name, x), (_, y)) in a.iter().zip(b) {
            use cesmpc_scenario::spec::ControllerSpec::{CesMpc, Mpc};
            use cesmpc_scenario::spec::{CesMpcSpec, MpcSpec};
            match (x, y) {
                (
                    CesMpc(CesMpcSpec { r, .. }) | Mpc(MpcSpec { r, .. }),
                    CesMpc(CesMpcSpec { r: r2, .. }) | Mpc(MpcSpec { r: r2, .. }),
                ) => {
                    assert_eq!(
                        (r.0.as_slice(), r2.0.as_slice()),
                        ([0.0].as_slice(), [RECOMMENDED_R].as_slice()),
                        "{name}"
                    );
                    changed += 1;
                }
                _ => assert_eq!(x, y, "{name}"),
            }
        }
        assert_eq!(changed, 4);
    }
}
