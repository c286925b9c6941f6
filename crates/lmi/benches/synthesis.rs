//! Time of the terminal-set synthesis (criterion). Not run in CI.

use std::hint::black_box;

use cesmpc_lmi::{TerminalSetProblem, synthesize};
use criterion::{Criterion, criterion_group, criterion_main};

fn bench(c: &mut Criterion) {
    let problem =
        TerminalSetProblem::double_integrator(0.002, &[10.0, 10.0], &[0.0, 0.0], &[0.0, 0.0], &[50.0, 50.0]).unwrap();
    c.bench_function("lmi/paper-weights-n2", |b| b.iter(|| black_box(synthesize(&problem).unwrap())));
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
