//! The per-solve tails of the shared condensed-QP sets, timed as
//! `../shared/tools/anchors/hpipm` times HPIPM: the set solved in order,
//! one pass to warm the caches and then 5 passes, each solve cold (the QP
//! copied in, equilibrated, factorised and solved by the dual active set,
//! from zero); per instance the median over the passes, then over the
//! instances the median, 99th percentile and maximum of those medians
//! (nearest rank, as the anchor's), and the most iterations. Each
//! minimiser is checked against the set's reference. Not run in CI:
//! `cargo bench -p cesmpc-qp --bench tails`.

use std::hint::black_box;
use std::time::Instant;

use cesmpc_qp::{BoxQp, DualActiveSet, ScaledSolve};

#[path = "../tests/common/mod.rs"]
mod common;
use common::{load_instances, load_per_instance};

const PASSES: usize = 5;

/// The `p`-quantile of sorted `values`, at rank `round(p (n - 1))` as the
/// anchor's harness takes it.
fn quantile(sorted: &[f64], p: f64) -> f64 {
    sorted[((p * (sorted.len() - 1) as f64).round() as usize).min(sorted.len() - 1)]
}

/// Times every QP of `set` (with its reference minimiser) and prints the
/// line of `name`.
fn report(name: &str, set: &[(BoxQp, Vec<f64>)]) {
    let m = set[0].0.dim();
    let (mut solver, mut scaled) = (DualActiveSet::new(m, 10 * m), ScaledSolve::new(m));
    let (mut work, mut x) = (set[0].0.clone(), vec![0.0; m]);
    let mut times = vec![[0.0; PASSES]; set.len()];
    let (mut most_iterations, mut worst_error) = (0, 0.0_f64);
    for pass in 0..=PASSES {
        for (i, (qp, reference)) in set.iter().enumerate() {
            x.fill(0.0);
            let start = Instant::now();
            work.clone_from(qp);
            let info = scaled.solve(&mut work, &mut solver, &mut x);
            let time = start.elapsed().as_secs_f64() * 1e6;
            if pass > 0 {
                times[i][pass - 1] = time;
            }
            most_iterations = most_iterations.max(black_box(info).iterations);
            let scale = 1.0 + reference.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            let error = x.iter().zip(reference).fold(0.0_f64, |a, (u, v)| a.max((u - v).abs()));
            worst_error = worst_error.max(error / scale);
        }
    }
    let mut medians: Vec<f64> = times
        .iter_mut()
        .map(|t| {
            t.sort_by(f64::total_cmp);
            t[PASSES / 2]
        })
        .collect();
    medians.sort_by(f64::total_cmp);
    println!(
        "{name:<16} {:>9} {:>5} {:>10.2} {:>10.2} {:>10.2} {:>10} {:>14.1e}",
        set.len(),
        m,
        quantile(&medians, 0.5),
        quantile(&medians, 0.99),
        medians[medians.len() - 1],
        most_iterations,
        worst_error
    );
}

fn main() {
    println!(
        "{:<16} {:>9} {:>5} {:>10} {:>10} {:>10} {:>10} {:>14}",
        "set", "instances", "n", "p50 [us]", "p99 [us]", "max [us]", "max iter.", "|x - x_ref|"
    );
    for name in ["z10-r1e-6", "z10-r1e-8"] {
        let (base, instances) = load_instances(&format!("{name}.json"));
        let set: Vec<(BoxQp, Vec<f64>)> = instances
            .into_iter()
            .map(|instance| {
                let mut qp = base.clone();
                for (i, f) in instance.f.iter().enumerate() {
                    qp.f[i] = *f;
                }
                (qp, instance.x)
            })
            .collect();
        report(name, &set);
    }
    for name in ["ur5-z10-r1e-8", "ur5-z10-r1e-9"] {
        report(name, &load_per_instance(&format!("{name}.json")));
    }
}
