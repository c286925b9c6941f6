//! `cargo xtask latency`: the tails of the control step's wall time and
//! thread CPU time over many steps, each controller of a scenario run over
//! episodes that start from random postures around the path's start (the
//! transients of a start anywhere), with the step's QP fallbacks, the limits
//! and the settled contour error of every episode.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use cesmpc_control::{Controller, ControllerError, JointState, ReferenceWindow, Step};
use cesmpc_model::TaylorStep;
use cesmpc_scenario::{Robot, Setup, SetupVisitor};
use cesmpc_sim::{StepTimeTails, quantile};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::console::say;
use crate::figure::{self, DrawResult, Figure};
use crate::output::with_output_folder;
use crate::style::{controller_color, grid_shape, panels};
use crate::table::{Table, significant};

/// What `cargo xtask latency` is asked for.
pub struct Options<'a> {
    pub scenario: &'a Path,
    /// Steps per controller; `None`: 1e5, and 1e6 where the first 1e5 say
    /// that takes under a minute.
    pub steps: Option<usize>,
    /// Largest start offset per joint from the path's start, rad.
    pub start_error: f64,
    pub seed: u64,
    /// The core to pin the measuring thread (and the stress neighbours) to.
    pub pin: Option<usize>,
    /// Ask for SCHED_FIFO priority 80.
    pub realtime: bool,
    /// Busy neighbour threads.
    pub stress: usize,
    pub out: Option<&'a Path>,
}

/// The three OS calls of the measurement: libc offers them only as `unsafe`
/// functions, each used here with values it documents as valid.
#[allow(unsafe_code)]
mod os {
    use anyhow::{Result, bail};

    /// The thread's CPU time, s (`CLOCK_THREAD_CPUTIME_ID`).
    pub fn thread_cpu_time() -> f64 {
        let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant.
        let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &raw mut ts) };
        if rc == 0 { ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9 } else { f64::NAN }
    }

    /// Pins the calling thread to `core`.
    pub fn pin_to(core: usize) -> Result<()> {
        // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET writes within it.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(core, &mut set);
            if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &raw const set) != 0 {
                bail!("cannot pin to core {core}: {}", std::io::Error::last_os_error());
            }
        }
        Ok(())
    }

    /// Asks for SCHED_FIFO priority 80 for the calling thread; the answer as a
    /// sentence for the console.
    pub fn realtime_priority() -> String {
        let param = libc::sched_param { sched_priority: 80 };
        // SAFETY: `param` is a valid sched_param; 0 is the calling thread.
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &raw const param) };
        if rc == 0 {
            "real-time priority: SCHED_FIFO 80".to_owned()
        } else {
            format!(
                "real-time priority refused ({}): the steps ran at normal priority, so the OS may preempt them; \
                 it needs root, CAP_SYS_NICE or an rtprio limit (ulimit -r)",
                std::io::Error::last_os_error()
            )
        }
    }
}
use os::{pin_to, realtime_priority, thread_cpu_time};

/// `count` busy threads (pinned to `core` where given) until the guard drops.
struct Stress {
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl Stress {
    fn start(count: usize, core: Option<usize>) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let threads = (0..count)
            .map(|i| {
                let stop = Arc::clone(&stop);
                std::thread::spawn(move || {
                    if let Some(core) = core {
                        let _ = pin_to(core);
                    }
                    let mut x = 1.0 + i as f64;
                    while !stop.load(Ordering::Relaxed) {
                        for _ in 0..10_000 {
                            x = (x * 1.000_000_1).sqrt() + 1e-9;
                        }
                        std::hint::black_box(x);
                    }
                })
            })
            .collect();
        Self { stop, threads }
    }
}

impl Drop for Stress {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// The default steps per controller, and the count where that takes under a
/// minute.
const SHORT: usize = 100_000;
const LONG: usize = 1_000_000;

/// One timed step.
#[derive(Clone, Copy)]
struct Sample {
    /// Wall time, s.
    wall: f64,
    /// The thread's CPU time, s.
    cpu: f64,
    /// The step's QP iterations (`None`: no QP, e.g. the local law).
    iterations: Option<usize>,
    /// The step ran out of iterations and took a certified answer.
    fallback: bool,
}

/// A controller whose steps are timed.
struct Timed<'a, C: ?Sized> {
    inner: &'a mut C,
    times: &'a mut Vec<Sample>,
}

impl<C: Controller<N, D> + ?Sized, const N: usize, const D: usize> Controller<N, D> for Timed<'_, C> {
    cesmpc_control::forward_controller!(inner: name, report_fields, window_len, set_torque_limit, set_disturbance, prepare);

    fn step(
        &mut self,
        k: usize,
        state: &JointState<N>,
        window: &ReferenceWindow<'_, N, D>,
    ) -> Result<Step<N>, ControllerError> {
        let (cpu, wall) = (thread_cpu_time(), Instant::now());
        let step = self.inner.step(k, state, window);
        let (wall, cpu) = (wall.elapsed().as_secs_f64(), thread_cpu_time() - cpu);
        let qp = step.as_ref().ok().and_then(|s| s.report.qp);
        self.times.push(Sample {
            wall,
            cpu,
            iterations: qp.map(|r| r.iterations),
            fallback: qp.is_some_and(|r| r.status.is_fallback()),
        });
        step
    }
}

/// A controller's per-step iteration budget and deadline (s), if any.
type Bound = (Option<usize>, Option<f64>);

/// One controller's measurements over its episodes.
struct Measured {
    name: String,
    /// The per-step iteration budget and deadline of its scenario table.
    budget: Bound,
    times: Vec<Sample>,
    /// The CPU time of each episode's first step, s.
    first_steps: Vec<f64>,
    episodes: usize,
    fallbacks: usize,
    beyond_limits: usize,
    /// Largest position use and `|q'| / limit` of the true states.
    limit_worst: (f64, f64),
    /// Largest |τ| / limit of the commands.
    torque_ratio: f64,
    /// Settled contour RMS of each episode, m.
    contour: Vec<f64>,
}

struct Episodes<'a> {
    options: &'a Options<'a>,
    /// Each controller's budget and deadline, by name.
    budgets: Vec<(String, Bound)>,
}

/// SplitMix64: the seeded starts.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[-1, 1)`.
    fn symmetric(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

impl SetupVisitor for Episodes<'_> {
    type Output = Result<(Vec<Measured>, f64)>;

    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) -> Self::Output {
        let o = self.options;
        let names: Vec<String> = setup.controllers()?.iter().map(|c| c.name().to_owned()).collect();
        let mut all = Vec::new();
        for name in names {
            let mut rng = SplitMix(o.seed);
            let budget = self.budgets.iter().find(|(n, _)| *n == name).map_or((None, None), |(_, b)| *b);
            let mut m = Measured {
                name: name.clone(),
                budget,
                times: Vec::new(),
                first_steps: Vec::new(),
                episodes: 0,
                fallbacks: 0,
                beyond_limits: 0,
                limit_worst: (0.0, 0.0),
                torque_ratio: 0.0,
                contour: Vec::new(),
            };
            let first = setup.reference.at(setup.reference.approach_steps()).q;
            say!("{name}: measuring")?;
            let mut target = o.steps.unwrap_or(SHORT);
            let started = Instant::now();
            let mut refused = 0;
            while m.times.len() < target {
                // Episode 0 is the scenario's own start; the others start at
                // rest within `start_error` of the path's start on every joint.
                let episode = if m.episodes == 0 {
                    setup.clone()
                } else {
                    let offset = first.map(|_| o.start_error * rng.symmetric());
                    // A start beyond the position limits is drawn again.
                    match setup.starting_at(first + offset) {
                        Ok(s) => s,
                        Err(e) => {
                            refused += 1;
                            if refused >= 1000 {
                                return Err(anyhow::Error::new(e).context("1000 starts refused; the last"));
                            }
                            continue;
                        }
                    }
                };
                let mut controller = episode.controller(&name)?.context("the scenario's controller")?;
                let before = m.times.len();
                let run = episode.run(&mut Timed { inner: controller.as_mut(), times: &mut m.times })?;
                m.first_steps.extend(m.times.get(before).map(|t| t.cpu));
                m.episodes += 1;
                m.fallbacks += run.metrics.qp_fallback_steps;
                if let Some(u) = &run.metrics.limit_use {
                    m.beyond_limits += u.position_steps + u.velocity_steps;
                    m.limit_worst = (m.limit_worst.0.max(u.position_worst), m.limit_worst.1.max(u.velocity_worst));
                }
                let limit = episode.plant_settings.torque_limit;
                for row in &run.log.rows {
                    m.torque_ratio = m.torque_ratio.max(row.tau_command.zip_map(&limit, |t, l| t.abs() / l).max());
                }
                m.contour.push(run.metrics.contour_rms_settled);
                // By default 1e5 steps, and 1e6 where the first 1e5 say that
                // takes under a minute.
                if o.steps.is_none() && target == SHORT && m.times.len() >= SHORT {
                    let per_step = started.elapsed().as_secs_f64() / m.times.len() as f64;
                    if per_step * (LONG as f64) < 60.0 {
                        target = LONG;
                    }
                }
            }
            say!(
                "{name}: {} steps in {} episodes, {:.1} s",
                m.times.len(),
                m.episodes,
                started.elapsed().as_secs_f64()
            )?;
            all.push(m);
        }
        Ok((all, fallback_cost(setup)?))
    }
}

/// "p50 / p99 / p99.9 / p99.99 / max" of step times in s, shown in us.
fn tails(values: &[f64]) -> String {
    StepTimeTails::of(values).values().map(|v| significant(v * 1e6)).join(" / ")
}

fn table(measured: &[Measured]) -> Table {
    let rows = measured
        .iter()
        .map(|m| {
            let first = m.first_steps.iter().copied().fold(f64::NAN, f64::max);
            vec![
                m.name.clone(),
                format!("{} / {}", m.times.len(), m.episodes),
                tails(&m.times.iter().map(|t| t.wall).collect::<Vec<_>>()),
                tails(&m.times.iter().map(|t| t.cpu).collect::<Vec<_>>()),
                significant(first * 1e6),
                m.fallbacks.to_string(),
                m.beyond_limits.to_string(),
                format!("{} / {}", significant(m.limit_worst.0), significant(m.limit_worst.1)),
                significant(m.torque_ratio),
                significant(quantile(&m.contour, 0.5) * 1e3),
            ]
        })
        .collect();
    let header = [
        "controller",
        "steps / episodes",
        "wall p50 / p99 / p99.9 / p99.99 / max [us]",
        "CPU p50 / p99 / p99.9 / p99.99 / max [us]",
        "first step CPU max [us]",
        "QP fallbacks",
        "steps beyond a limit",
        "worst position / speed use",
        "max |tau|/limit",
        "contour RMS settled, median [mm]",
    ];
    Table::new("Step time over every episode (CPU: the thread's own time)", &header, rows)
}

/// The CPU time of a step that solves its QPs in `k` iterations without a
/// fallback, bounded from the steps measured: the least concave majorant
/// (upper hull) of the slowest step at each `k`. A tangent `F + c k` of the
/// hull bounds every measured step; `c` is the cost of one more iteration
/// there, and beyond the largest `k` seen the last segment's line is the
/// estimate.
struct CostModel {
    /// The hull's vertices `(k, s)`, increasing in `k`.
    hull: Vec<(f64, f64)>,
}

impl CostModel {
    fn fit(times: &[Sample]) -> Option<Self> {
        let mut slowest = std::collections::BTreeMap::<usize, f64>::new();
        for t in times.iter().filter(|t| !t.fallback) {
            if let Some(k) = t.iterations {
                let m = slowest.entry(k).or_insert(0.0);
                *m = m.max(t.cpu);
            }
        }
        let mut hull: Vec<(f64, f64)> = Vec::new();
        for (k, m) in slowest {
            let p = (k as f64, m);
            // Pop the last vertex while it lies on or below the chord from
            // the one before it to `p`.
            while let [.., a, b] = hull[..] {
                if (b.1 - a.1) * (p.0 - a.0) <= (p.1 - a.1) * (b.0 - a.0) {
                    hull.pop();
                } else {
                    break;
                }
            }
            hull.push(p);
        }
        (!hull.is_empty()).then_some(Self { hull })
    }

    /// The tangent `(F, c)` of the hull at `k` iterations, s and s per
    /// iteration: the line of the hull's segment over `k` (the first or
    /// the last beyond the ends); where the hull falls, the level of its
    /// peak (`c = 0`).
    fn tangent(&self, k: f64) -> (f64, f64) {
        let peak = self.hull.iter().map(|v| v.1).fold(f64::NEG_INFINITY, f64::max);
        let segment = self.hull.windows(2).find(|w| k <= w[1].0).or_else(|| self.hull.windows(2).last());
        match segment {
            Some(&[a, b]) if b.1 > a.1 => {
                let c = (b.1 - a.1) / (b.0 - a.0);
                (a.1 - c * a.0, c)
            }
            _ => (peak, 0.0),
        }
    }
}

/// The measured cost of a fallback, s: twice the slowest evaluation of the
/// model's Taylor step (mass matrix, its inverse and the bias) over 200 of
/// the reference's samples, each after 8 MiB written (so with cold caches,
/// as a fallback runs after a long solve), which bounds the local law (one
/// inverse dynamics) tried and refused followed by the clamped law's
/// inverse dynamics or the feasible iterate's mass matrix; the shifted plan
/// is a copy.
fn fallback_cost<R: Robot<N, D>, const N: usize, const D: usize>(setup: &Setup<R, N, D>) -> Result<f64> {
    let mut slowest = 0.0_f64;
    let mut evict = vec![0_u8; 8 << 20];
    let samples = setup.steps.min(200);
    for k in 0..samples {
        evict.iter_mut().step_by(64).for_each(|b| *b = b.wrapping_add(1));
        std::hint::black_box(&evict);
        let r = setup.reference.at(k * setup.steps / samples.max(1));
        let cpu = thread_cpu_time();
        let step = TaylorStep::at(&setup.model, &r.q, &r.qd, setup.plant_settings.period)?;
        slowest = slowest.max(thread_cpu_time() - cpu);
        std::hint::black_box(step);
    }
    Ok(2.0 * slowest)
}

/// What bounds each controller's step: `F + B c + T_fb` with the budget `B`.
fn bound_table(measured: &[Measured], fallback: f64) -> Table {
    let us = |v: f64| significant(v * 1e6);
    let rows = measured
        .iter()
        .map(|m| {
            let iterations = m.times.iter().filter_map(|t| t.iterations).max();
            // The tangent at the budget, else at the largest count seen.
            let at = m.budget.0.or(iterations).unwrap_or(0) as f64;
            let model = CostModel::fit(&m.times);
            let tangent = model.as_ref().map(|c| c.tangent(at));
            let cpu_max = m.times.iter().map(|t| t.cpu).fold(f64::NAN, f64::max);
            let fallback_max = m.times.iter().filter(|t| t.fallback).map(|t| t.cpu).fold(f64::NAN, f64::max);
            // Out of iterations: F + B c; past the deadline D: D plus the
            // slowest step without an iteration (a step's fixed work and
            // one factorisation, the longest between two checks).
            let by_iterations = m.budget.0.zip(tangent).map(|(b, (f, c))| f + b as f64 * c);
            let by_deadline = m.budget.1.zip(model.as_ref()).map(|(d, c)| d + c.tangent(0.0).0);
            let bound = match (by_iterations, by_deadline) {
                (None, None) => "-".to_owned(),
                (a, b) => us(a.unwrap_or(f64::INFINITY).min(b.unwrap_or(f64::INFINITY)) + fallback),
            };
            vec![
                m.name.clone(),
                match m.budget {
                    (None, None) => "-".to_owned(),
                    (b, d) => {
                        let b = b.map(|b| format!("{b} it."));
                        let d = d.map(|d| format!("{} us", significant(d * 1e6)));
                        b.into_iter().chain(d).collect::<Vec<_>>().join(", ")
                    }
                },
                iterations.map_or("-".to_owned(), |k| k.to_string()),
                tangent.map_or("-".to_owned(), |(f, _)| us(f)),
                tangent.map_or("-".to_owned(), |(_, c)| us(c)),
                model.as_ref().map_or("-".to_owned(), |c| us(c.tangent(0.0).0)),
                us(fallback),
                bound,
                us(cpu_max),
                if fallback_max.is_nan() { "-".to_owned() } else { us(fallback_max) },
            ]
        })
        .collect();
    let header = [
        "controller",
        "budget B, deadline D",
        "iterations, max",
        "F [us]",
        "c [us/iteration]",
        "F(0) [us]",
        "T_fb [us]",
        "bound [us]",
        "CPU max [us]",
        "CPU max, fallback steps [us]",
    ];
    Table::new(
        "The step's work: CPU <= F + c k, the tangent at B (else at the largest k) of the upper hull of the \
         slowest step per iteration count k without a fallback; bound: F + B c, or D + F(0) with a deadline, \
         plus a fallback's cost T_fb (twice the slowest Taylor step, cold caches)",
        &header,
        rows,
    )
}

/// Histograms of the step's thread CPU time, one panel per controller.
struct Histogram<'a> {
    name: &'a str,
    measured: &'a [Measured],
}

impl Figure for Histogram<'_> {
    fn name(&self) -> &str {
        "latency"
    }
    fn size(&self) -> (u32, u32) {
        let (rows, cols) = grid_shape(self.measured.len());
        (cols as u32 * 520, rows as u32 * 380 + 50)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let title = format!("{}: step thread CPU time, steps per bin (log-spaced bins)", self.name);
        let areas = panels(root, &title, grid_shape(self.measured.len()))?;
        let floor = 1e-7;
        let all = || self.measured.iter().flat_map(|m| m.times.iter().map(|t| t.cpu.max(floor)));
        let (lo, hi) = all().fold((f64::INFINITY, 0.0_f64), |(a, b), v| (a.min(v), b.max(v)));
        let bins = 60;
        let (llo, lhi) = (lo.log10(), (hi * 1.0001).log10().max(lo.log10() + 1e-3));
        for (m, area) in self.measured.iter().zip(&areas) {
            let mut counts = vec![0_usize; bins];
            for t in &m.times {
                let b = ((t.cpu.max(floor).log10() - llo) / (lhi - llo) * bins as f64) as usize;
                counts[b.min(bins - 1)] += 1;
            }
            let edge = |b: usize| 10f64.powf(llo + (lhi - llo) * b as f64 / bins as f64) * 1e6;
            let top = counts.iter().copied().max().unwrap_or(1).max(1) as f64 * 2.0;
            let c = controller_color(&m.name);
            let mut chart = ChartBuilder::on(area)
                .caption(&m.name, ("sans-serif", 17).into_font().color(&c))
                .margin(8)
                .x_label_area_size(36)
                .y_label_area_size(60)
                .build_cartesian_2d((edge(0)..edge(bins)).log_scale(), (0.5..top).log_scale())?;
            chart
                .configure_mesh()
                .label_style(("sans-serif", 13))
                .axis_desc_style(("sans-serif", 14))
                .x_desc("CPU time [us]")
                .y_desc("steps")
                .x_label_formatter(&|v| format!("{v}"))
                .y_label_formatter(&|v| format!("{v:.0e}"))
                .draw()?;
            chart.draw_series(
                counts
                    .iter()
                    .enumerate()
                    .filter(|(_, n)| **n > 0)
                    .map(|(b, n)| Rectangle::new([(edge(b), 0.5), (edge(b + 1), *n as f64)], c.mix(0.6).filled())),
            )?;
        }
        Ok(())
    }
}

pub fn latency(o: &Options<'_>) -> Result<()> {
    if !(o.start_error >= 0.0 && o.start_error.is_finite()) {
        bail!("--start-error must be finite and >= 0, got {}", o.start_error);
    }
    let scenario = crate::run::load(Some(o.scenario))?;
    let setup = scenario.build()?;
    if let Some(core) = o.pin {
        pin_to(core)?;
        say!("pinned to core {core}")?;
    }
    if o.realtime {
        say!("{}", realtime_priority())?;
    }
    let stress = (o.stress > 0).then(|| Stress::start(o.stress, o.pin));
    if o.stress > 0 {
        say!("{} busy neighbour thread(s){}", o.stress, o.pin.map_or(String::new(), |c| format!(" on core {c}")))?;
    }
    let budgets = scenario.spec().controller.0.iter().map(|(name, c)| (name.clone(), c.budget())).collect();
    figure::register_font();
    let (measured, fallback) = setup.visit(Episodes { options: o, budgets })?;
    drop(stress);
    let out: PathBuf = o.out.map_or_else(|| Path::new("out/latency").join(setup.name()), Path::to_path_buf);
    say!("\n{}", table(&measured))?;
    say!("\n{}", bound_table(&measured, fallback))?;
    with_output_folder(&out, |folder| {
        figure::save(&Histogram { name: setup.name(), measured: &measured }, folder).map(|_| ())
    })?;
    say!("wrote latency.svg and latency.png to {}", out.display())?;
    Ok(())
}
