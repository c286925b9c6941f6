//! The Markdown that `cargo xtask bench-report` writes: machine, targets and
//! one table per benchmark group.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;
use std::time::SystemTime;

use crate::bench_results::{Estimate, commands};

/// Closed-loop step-time percentiles of one controller with one backend, µs.
pub(crate) struct ClosedLoop {
    pub controller: String,
    pub backend: &'static str,
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

/// What the numbers were measured on.
pub(crate) struct Machine {
    cpu: String,
    cores: usize,
    memory_gib: f64,
    os: String,
    rustc: String,
    commit: String,
    date: String,
}

fn first_line(command: &mut Command) -> Option<String> {
    let out = command.output().ok().filter(|o| o.status.success())?;
    Some(String::from_utf8_lossy(&out.stdout).lines().next().unwrap_or("").trim().to_owned())
}

fn proc_field(file: &str, key: &str) -> Option<String> {
    let text = std::fs::read_to_string(file).ok()?;
    let line = text.lines().find(|l| l.starts_with(key))?;
    Some(line.split_once([':', '='])?.1.trim().trim_matches('"').to_owned())
}

impl Machine {
    pub(crate) fn detect(root: &Path) -> Self {
        let unknown = || "unknown".to_owned();
        let dirty =
            first_line(Command::new("git").args(["status", "--porcelain", "--untracked-files=no"]).current_dir(root))
                .is_some_and(|l| !l.is_empty());
        let commit = first_line(Command::new("git").args(["rev-parse", "--short", "HEAD"]).current_dir(root))
            .map_or_else(unknown, |c| if dirty { format!("{c} + uncommitted changes") } else { c });
        let memory_gib = proc_field("/proc/meminfo", "MemTotal")
            .and_then(|v| v.trim_end_matches("kB").trim().parse::<f64>().ok())
            .map_or(f64::NAN, |kb| kb / 1024.0 / 1024.0);
        Self {
            cpu: proc_field("/proc/cpuinfo", "model name").unwrap_or_else(unknown),
            cores: std::thread::available_parallelism().map_or(0, |n| n.get()),
            memory_gib,
            os: proc_field("/etc/os-release", "PRETTY_NAME").unwrap_or_else(unknown),
            rustc: first_line(Command::new(std::env::var_os("RUSTC").unwrap_or_else(|| "rustc".into())).arg("-V"))
                .unwrap_or_else(unknown),
            commit,
            date: crate::report::utc(SystemTime::now()),
        }
    }
}

/// Microseconds with a precision that suits the size.
fn us(ns: f64) -> String {
    let v = ns / 1e3;
    if v < 1.0 {
        format!("{v:.3}")
    } else if v < 100.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.0}")
    }
}

fn ci(e: &Estimate) -> String {
    format!("{} .. {}", us(e.low), us(e.high))
}

/// `(N, [(Z, estimate)])` of the `growth/N=<n>/Z=<z>` benchmarks, by N
/// and Z.
pub(crate) fn growth_points(estimates: &BTreeMap<String, Estimate>) -> Vec<(usize, Vec<(f64, Estimate)>)> {
    let mut by_n: BTreeMap<usize, Vec<(f64, Estimate)>> = BTreeMap::new();
    for (id, e) in estimates {
        let Some(rest) = id.strip_prefix("growth/N=") else { continue };
        let Some((n, z)) = rest.split_once("/Z=") else { continue };
        if let (Ok(n), Ok(z)) = (n.parse(), z.parse()) {
            by_n.entry(n).or_default().push((z, *e));
        }
    }
    by_n.into_iter()
        .map(|(n, mut points)| {
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            (n, points)
        })
        .collect()
}

/// `(Z, estimate)` of the `horizon/Z=<z>` benchmarks, by Z.
pub(crate) fn horizon_points(estimates: &BTreeMap<String, Estimate>) -> Vec<(f64, Estimate)> {
    let mut points: Vec<(f64, Estimate)> =
        estimates.iter().filter_map(|(id, e)| Some((id.strip_prefix("horizon/Z=")?.parse().ok()?, *e))).collect();
    points.sort_by(|a, b| a.0.total_cmp(&b.0));
    points
}

/// Least-squares fit `ln t = a + p ln Z`: `(a, p)`, t in ns.
pub(crate) fn growth_fit(points: &[(f64, Estimate)]) -> (f64, f64) {
    let n = points.len() as f64;
    let (xs, ys): (Vec<f64>, Vec<f64>) = points.iter().map(|(z, e)| (z.ln(), e.median.ln())).unzip();
    let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
    let p = sxy / sxx;
    (my - p * mx, p)
}

/// The growth exponent `p` of [`growth_fit`].
pub(crate) fn growth_exponent(points: &[(f64, Estimate)]) -> f64 {
    growth_fit(points).1
}

const BACKENDS: [&str; 3] = ["active-set", "dual-active-set", "clarabel"];
/// The shared-instance bench that inverts the common Hessian once.
const INVERSE_ONCE: &str = "dual-active-set-inverse-once";
/// The reference C dual active-set solver of the performance issue,
/// median per shared instance from a cold start, µs (not measured here).
const C_REFERENCE_US: [(&str, f64); 2] = [("z10-r1e-8", 25.0), ("z10-r1e-6", 6.0)];

struct Report<'a> {
    e: &'a BTreeMap<String, Estimate>,
    out: String,
}

impl Report<'_> {
    fn get(&self, id: &str) -> Option<&Estimate> {
        self.e.get(id)
    }

    /// The fastest of the exact backends in `group`: (backend, estimate).
    fn best_exact(&self, group: &str) -> Option<(&'static str, Estimate)> {
        BACKENDS[..2]
            .iter()
            .filter_map(|b| Some((*b, *self.get(&format!("{group}/{b}"))?)))
            .min_by(|a, b| a.1.median.total_cmp(&b.1.median))
    }

    fn line(&mut self, s: &str) {
        self.out.push_str(s);
        self.out.push('\n');
    }

    fn backend_table(&mut self, groups: &[(&str, &str)], extra: &[&str]) {
        let mut header = "| backend |".to_owned();
        let mut rule = "| --- |".to_owned();
        for (_, label) in groups {
            let _ = write!(header, " {label} [µs] | 95 % CI [µs] | Clarabel / this |");
            rule.push_str(" --- | --- | --- |");
        }
        self.line(&header);
        self.line(&rule);
        for backend in BACKENDS.iter().chain(extra) {
            let mut row = format!("| {backend} |");
            for (group, _) in groups {
                match self.get(&format!("{group}/{backend}")) {
                    Some(e) => {
                        let ratio = self
                            .get(&format!("{group}/clarabel"))
                            .map_or_else(|| "–".to_owned(), |c| format!("{:.1}", c.median / e.median));
                        let _ = write!(row, " {} | {} | {ratio} |", us(e.median), ci(e));
                    }
                    None => row.push_str(" not measured | | |"),
                }
            }
            self.line(&row);
        }
    }

    fn simple_table(&mut self, title: &str, prefix: &str) {
        let rows: Vec<(String, Estimate)> =
            self.e.iter().filter_map(|(id, e)| Some((id.strip_prefix(prefix)?.to_owned(), *e))).collect();
        self.line(&format!("| {title} | median [µs] | 95 % CI [µs] |"));
        self.line("| --- | --- | --- |");
        if rows.is_empty() {
            self.line("| not measured | | |");
        }
        for (name, e) in rows {
            self.line(&format!("| {name} | {} | {} |", us(e.median), ci(&e)));
        }
    }
}

fn verdict(met: Option<bool>) -> &'static str {
    match met {
        Some(true) => "met",
        Some(false) => "**not met**",
        None => "not measured",
    }
}

/// The generated Markdown section.
pub(crate) fn render(
    estimates: &BTreeMap<String, Estimate>,
    closed_loop: &[ClosedLoop],
    machine: &Machine,
    invocation: &str,
    quick: bool,
) -> String {
    let mut r = Report { e: estimates, out: String::new() };
    header(&mut r, machine, invocation, quick);
    targets(&mut r, closed_loop);
    step_and_solver_tables(&mut r, closed_loop);
    horizon_table(&mut r);
    ur5_tables(&mut r);
    growth_table(&mut r);
    scenario_and_kernel_tables(&mut r);
    r.out
}

/// Where, when and how the report was made.
fn header(r: &mut Report<'_>, machine: &Machine, invocation: &str, quick: bool) {
    r.line("## Measured by `cargo xtask bench-report`\n");
    r.line("Generated; edit the code in `xtask/src/bench_tables.rs`, not this section.\n");
    r.line(&format!(
        "- machine: {}, {} cores, {:.0} GiB, {}\n- toolchain: {}, release profile\n- commit: {}\n- date: {}\n- command: `{invocation}`{}",
        machine.cpu,
        machine.cores,
        machine.memory_gib,
        machine.os,
        machine.rustc,
        machine.commit,
        machine.date,
        if quick { " (quick: short measurements, noisier)" } else { "" }
    ));
    r.line("\nIt runs (when not given `--from`):\n\n```sh");
    for c in commands(quick) {
        r.line(&c);
    }
    r.line("```\n");
    r.line(
        "Times are criterion's medians over its samples (each sample is the mean of many iterations), with 95 % \
         confidence intervals; closed-loop percentiles are single runs of the default scenario in this process. The \
         machine is a shared virtual machine whose speed drifts by up to about 1.8x between minutes for the same \
         binary: compare rows of one report, and use the Cholesky kernel rows at the end as a speed reference.\n",
    );
}

/// The performance targets, each with its measurement and verdict: the
/// paper's arm's step and dual mode here, then the solvers' and the robots'.
fn targets(r: &mut Report<'_>, closed_loop: &[ClosedLoop]) {
    r.line("### Targets of the performance issue\n");
    r.line("| target | measured | verdict |");
    r.line("| --- | --- | --- |");
    let step = r.best_exact("step");
    r.line(&format!(
        "| CES-MPC step (Z = 10, R = 1e-8, states of the closed loop), median <= 5 µs | {} | {} |",
        step.map_or_else(|| "–".into(), |(b, e)| format!("{} µs ({b})", us(e.median))),
        verdict(step.map(|(_, e)| e.median <= 5e3))
    ));
    for (controller, label) in [("ces-mpc-r1e-8", "R = 1e-8"), ("ces-mpc-single", "R = 0 (paper)")] {
        let best = closed_loop
            .iter()
            .filter(|c| c.controller == controller && c.backend != "clarabel")
            .min_by(|a, b| a.p99.total_cmp(&b.p99));
        r.line(&format!(
            "| CES-MPC step in closed loop, {label}, p99 <= 20 µs | {} | {} |",
            best.map_or_else(
                || "–".into(),
                |c| format!("p99 {:.1} µs, p50 {:.2} µs, max {:.0} µs ({})", c.p99, c.p50, c.max, c.backend)
            ),
            verdict(best.map(|c| c.p99 <= 20.0))
        ));
    }
    let local = r.get("dual/local-law").copied();
    r.line(&format!(
        "| Dual mode inside Ω (local law) < 1 µs | {} | {} |",
        local.map_or_else(|| "–".into(), |e| format!("{} µs", us(e.median))),
        verdict(local.map(|e| e.median < 1e3))
    ));
    let cone = r.get("dual/mpc-cone").copied();
    r.line(&format!(
        "| Dual mode outside Ω (MPC with the terminal cone): report | {} | reported |",
        cone.map_or_else(|| "–".into(), |e| format!("{} µs", us(e.median)))
    ));
    solver_targets(r);
    robot_targets(r, closed_loop);
}

/// The targets on the shared QP instances, the horizon and the whole
/// default scenario.
fn solver_targets(r: &mut Report<'_>) {
    let estimates = r.e;
    for (file, reference) in C_REFERENCE_US {
        let best = r.best_exact(&format!("qp/{file}"));
        let clarabel = r.get(&format!("qp/{file}/clarabel")).copied();
        let once = r.get(&format!("qp/{file}/{INVERSE_ONCE}")).copied();
        r.line(&format!(
            "| Shared instances {file}, cold start: faster than the C dual active-set solver ({reference} µs) | {}{}{} | {} |",
            best.map_or_else(|| "–".into(), |(b, e)| format!("{} µs ({b})", us(e.median))),
            match (best, clarabel) {
                (Some((_, e)), Some(c)) => format!("; Clarabel {} µs, {:.1}x slower", us(c.median), c.median / e.median),
                _ => String::new(),
            },
            once.map_or_else(String::new, |e| format!("; with H inverted once for all instances {} µs", us(e.median))),
            verdict(best.map(|(_, e)| e.median < reference * 1e3))
        ));
    }
    let points = horizon_points(estimates);
    r.line(&format!(
        "| Cost against the horizon Z = 5 .. 80: growth exponent | {} | reported |",
        if points.len() >= 2 { format!("t ~ Z^{:.2}", growth_exponent(&points)) } else { "–".into() }
    ));
    let scenario = r.get("scenario/paper-circle").copied();
    r.line(&format!(
        "| Whole default scenario (all controllers, SDP, metrics; no files) well under a second (<= 0.5 s) | {} | {} |",
        scenario.map_or_else(|| "–".into(), |e| format!("{:.0} ms", e.median / 1e6)),
        verdict(scenario.map(|e| e.median <= 0.5e9))
    ));
}

/// The targets on the UR5 and the Panda, and on allocations.
fn robot_targets(r: &mut Report<'_>, closed_loop: &[ClosedLoop]) {
    let estimates = r.e;
    let ur5 = r.get("ur5-step/ces-mpc").copied();
    r.line(&format!(
        "| UR5 from URDF (Z = 10, 60 torque variables): CES-MPC step median <= 40 µs | {} | {} |",
        ur5.map_or_else(|| "–".into(), |e| format!("{} µs", us(e.median))),
        verdict(ur5.map(|e| e.median <= 40e3))
    ));
    // A target on a closed-loop run's p50 and p99 (µs).
    let closed_loop_row = |target: &str, controller: &str, (p50, p99): (f64, f64)| {
        let run = closed_loop.iter().find(|c| c.controller == controller);
        format!(
            "| {target} | {} | {} |",
            run.map_or_else(
                || "–".into(),
                |c| format!("p50 {:.1} µs, p99 {:.1} µs, max {:.0} µs", c.p50, c.p99, c.max)
            ),
            verdict(run.map(|c| c.p50 <= p50 && c.p99 <= p99))
        )
    };
    r.line(&closed_loop_row(
        "UR5 CES-MPC step in closed loop (`ur5-circle.toml`): median <= 40 µs, p99 <= 100 µs",
        "ur5-circle/ces-mpc",
        (40.0, 100.0),
    ));
    r.line(&closed_loop_row(
        "UR5 CES-MPC step, terminal mode, in closed loop (`ur5-circle.toml`): p50 <= 10 µs, p99 <= 25 µs",
        "ur5-circle/ces-mpc-terminal",
        (10.0, 25.0),
    ));
    let growth = growth_points(estimates);
    let seven = growth.iter().find(|(n, _)| *n == 7).map(|(_, points)| points);
    let at_40 = seven.and_then(|p| p.iter().find(|(z, _)| (*z - 40.0).abs() < 0.5)).map(|(_, e)| e.median);
    let from_10: Vec<(f64, Estimate)> =
        seven.map(|p| p.iter().filter(|(z, _)| *z >= 10.0).cloned().collect()).unwrap_or_default();
    let exponent = (from_10.len() >= 2).then(|| growth_exponent(&from_10));
    r.line(&format!(
        "| N = 7 (Panda) at Z = 40: CES-MPC step <= 100 µs, growing at most linearly in Z from 10 to 40 | {}; \
         exponent {} | {} |",
        at_40.map_or_else(|| "–".into(), |t| format!("{} µs", us(t))),
        exponent.map_or_else(|| "–".into(), |p| format!("{p:.2}")),
        verdict(at_40.zip(exponent).map(|(t, p)| t <= 100e3 && p <= 1.0))
    ));
    let ur5_qp = r.best_exact("qp/ur5-z10-r1e-8");
    r.line(&format!(
        "| UR5 QP sets (an H per instance), cold start: at most half of HPIPM's dense speed mode (set-up + solve), \
         measured side by side with `anchors/hpipm` | dense backends: ur5-z10-r1e-8: {}; ur5-z10-r1e-9: {} | not \
         decided here (HPIPM and the structured solve, `cargo bench -p cesmpc-urdf --bench qp_sets`, are not run by \
         this report; docs/performance.md, \"Against the anchors\") |",
        ur5_qp.map_or_else(|| "–".into(), |(b, e)| format!("{} µs ({b})", us(e.median))),
        r.best_exact("qp/ur5-z10-r1e-9").map_or_else(|| "–".into(), |(b, e)| format!("{} µs ({b})", us(e.median))),
    ));
    r.line(
        "| Zero heap allocations per control step | checked by `crates/mpc/tests/allocations.rs` (both exact \
         backends and the local law) and `crates/urdf/tests/allocations.rs` (the UR5), not a benchmark | tested |\n",
    );
}

/// The control step per backend, the closed loop's percentiles, the shared
/// QP instances, the dual mode and every controller's step.
fn step_and_solver_tables(r: &mut Report<'_>, closed_loop: &[ClosedLoop]) {
    r.line("### Control step, single mode (CES-MPC, Z = 10, n = 2)\n");
    r.line(
        "One `PredictiveController::step` (synchronisation error, condensed QP, equilibration, solve) on the 2750 \
         states of a closed-loop run of the default scenario, in order (warm starts as in closed loop). Benchmarks \
         `step/*` (R = 1e-8) and `step-r0/*` (the paper's R = 0).\n",
    );
    r.backend_table(&[("step", "R = 1e-8"), ("step-r0", "R = 0")], &[]);

    r.line("\n### Closed loop: step-time percentiles per backend\n");
    r.line(
        "The default scenario's single-mode predictive controllers, each run with every backend (2750 steps, wall \
         time of each `step` as logged by the engine).\n",
    );
    r.line("| controller | backend | p50 [µs] | p99 [µs] | max [µs] |");
    r.line("| --- | --- | --- | --- | --- |");
    for c in closed_loop {
        r.line(&format!("| {} | {} | {:.2} | {:.1} | {:.0} |", c.controller, c.backend, c.p50, c.p99, c.max));
    }

    r.line("\n### Shared QP instances, cold start\n");
    r.line(
        "One solve per instance (equilibration, factorisation and solve; cycling through the 1000 instances of each \
         file, warm start zero). `dual-active-set-inverse-once`: all instances of a file share H, so H is \
         equilibrated and inverted once and each instance costs only the solve. The C dual active-set solver's 25 / \
         6 µs are the performance issue's reference on this machine, not measured by this report.\n",
    );
    r.backend_table(&[("qp/z10-r1e-8", "z10-r1e-8"), ("qp/z10-r1e-6", "z10-r1e-6")], &[INVERSE_ONCE]);

    r.line("\n### Dual mode\n");
    r.simple_table("step", "dual/");

    r.line("\n### One step of every controller of the default scenario\n");
    r.line("On the states of that controller's own closed-loop run, in order.\n");
    r.simple_table("controller", "controller-step/");
}

/// The step time against the horizon, with local and fitted exponents.
fn horizon_table(r: &mut Report<'_>) {
    let points = horizon_points(r.e);
    r.line("\n### Step time against the horizon (single mode, R = 1e-8, active set)\n");
    r.line("| Z | median [µs] | 95 % CI [µs] | local exponent |");
    r.line("| --- | --- | --- | --- |");
    for (i, (z, e)) in points.iter().enumerate() {
        let local = if i == 0 {
            "–".to_owned()
        } else {
            let (z0, e0) = points[i - 1];
            format!("{:.2}", (e.median / e0.median).ln() / (z / z0).ln())
        };
        r.line(&format!("| {z} | {} | {} | {local} |", us(e.median), ci(e)));
    }
    if points.len() >= 2 {
        r.line(&format!(
            "\nLeast-squares growth exponent over all Z: **{:.2}**.\n\n![step time against the horizon](img/step_vs_horizon.png)",
            growth_exponent(&points)
        ));
    }
}

/// The UR5's control step and its QP sets.
fn ur5_tables(r: &mut Report<'_>) {
    r.line("\n### UR5 from URDF: control step (Z = 10, 60 torque variables)\n");
    r.line(
        "One step on the states of the controller's own closed-loop run on the circle of `ur5-circle.toml`, in \
         order (`crates/urdf/benches/step.rs`).\n",
    );
    r.simple_table("controller", "ur5-step/");

    r.line("\n### UR5 QP sets, cold start (an H per instance)\n");
    r.line(
        "20 of the shared 100 instances of each file (`crates/qp/tests/data/ur5-*.json`), cycling; each solve \
         equilibrates and factorises its own H.\n",
    );
    r.backend_table(&[("qp/ur5-z10-r1e-8", "ur5-z10-r1e-8"), ("qp/ur5-z10-r1e-9", "ur5-z10-r1e-9")], &[]);
}

/// The step time against the joint count and the horizon.
fn growth_table(r: &mut Report<'_>) {
    let estimates = r.e;
    let growth = growth_points(estimates);
    r.line("\n### Step time against the joint count and the horizon (CES-MPC, single mode, R = 1e-8)\n");
    r.line(
        "N = 2: the paper's arm from URDF, followed in its plane; 3: the UR5's first three joints; 6: the UR5; 7: \
         the Panda. Each on the states of its own closed-loop run on a circle. Median µs.\n",
    );
    let zs: Vec<f64> = {
        let mut zs: Vec<f64> = growth.iter().flat_map(|(_, p)| p.iter().map(|(z, _)| *z)).collect();
        zs.sort_by(f64::total_cmp);
        zs.dedup();
        zs
    };
    let mut header = "| N |".to_owned();
    let mut rule = "| --- |".to_owned();
    for z in &zs {
        let _ = write!(header, " Z = {z} |");
        rule.push_str(" --- |");
    }
    r.line(&format!("{header} exponent in Z |"));
    r.line(&format!("{rule} --- |"));
    if growth.is_empty() {
        r.line("| not measured | |");
    }
    for (n, points) in &growth {
        let mut row = format!("| {n} |");
        for z in &zs {
            match points.iter().find(|(pz, _)| pz.total_cmp(z).is_eq()) {
                Some((_, e)) => {
                    let _ = write!(row, " {} |", us(e.median));
                }
                None => row.push_str(" – |"),
            }
        }
        let exponent = if points.len() >= 2 { format!("{:.2}", growth_exponent(points)) } else { "–".into() };
        r.line(&format!("{row} {exponent} |"));
    }
    if !growth.is_empty() {
        r.line("\n![step time against the joint count and the horizon](img/step_vs_joints.png)");
    }
}

/// The whole default scenario, the SDP, and the kernels.
fn scenario_and_kernel_tables(r: &mut Report<'_>) {
    r.line("\n### Whole default scenario, terminal-set synthesis\n");
    r.line("| what | median [ms] | 95 % CI [ms] |");
    r.line("| --- | --- | --- |");
    for (id, what) in [
        ("scenario/paper-circle", "default scenario: parse, build (SDP), simulate all controllers, metrics"),
        ("lmi/paper-weights-n2", "terminal-set SDP synthesis (Clarabel, paper weights)"),
    ] {
        match r.get(id).copied() {
            Some(e) => {
                r.line(&format!("| {what} | {:.1} | {:.1} .. {:.1} |", e.median / 1e6, e.low / 1e6, e.high / 1e6))
            }
            None => r.line(&format!("| {what} | not measured | |")),
        }
    }

    r.line("\n### Explicit inverse of the dual active set (k x k)\n");
    r.line("`sweep`: the shipped Gauss–Jordan sweeps of `kernels::SpdInverse`; `cholesky`: the former route (faer's Cholesky, `L⁻¹` by rows, `L⁻ᵀ L⁻¹`).\n");
    r.simple_table("variant / k", "inverse/");

    r.line("\n### Cholesky kernel (speed reference)\n");
    r.simple_table("variant / k", "cholesky/");
}
