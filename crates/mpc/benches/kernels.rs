//! The dense kernel inside every active-set solve: the Cholesky
//! factorisation of a k x k block (k <= N Z), by faer and by a plain
//! left-looking loop, to decide with numbers which to use for the small
//! sizes of the condensed QP (a right-looking loop of contiguous column
//! updates was measured too: 2.09 µs at k = 20 against faer's 1.61, and
//! dropped). Not run in CI.

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{LltRegularization, cholesky_in_place, cholesky_in_place_scratch};
use faer::{Mat, Par};

fn spd(k: usize) -> Mat<f64> {
    Mat::from_fn(k, k, |i, j| if i == j { k as f64 + 1.0 } else { 1.0 / (1.0 + (i + j) as f64) })
}

/// Plain right-looking Cholesky on a column-major buffer (lower triangle).
fn plain_cholesky(a: &mut [f64], k: usize) -> bool {
    for j in 0..k {
        let mut d = a[j * k + j];
        for p in 0..j {
            d -= a[p * k + j] * a[p * k + j];
        }
        if d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        a[j * k + j] = d;
        for i in (j + 1)..k {
            let mut s = a[j * k + i];
            for p in 0..j {
                s -= a[p * k + i] * a[p * k + j];
            }
            a[j * k + i] = s / d;
        }
    }
    true
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("cholesky");
    for k in [10usize, 20, 40, 80] {
        let a = spd(k);
        let mut work = a.clone();
        let mut stack = MemBuffer::new(cholesky_in_place_scratch::<f64>(k, Par::Seq, Default::default()));
        group.bench_with_input(BenchmarkId::new("faer", k), &k, |b, _| {
            b.iter(|| {
                work.copy_from(&a);
                let r = cholesky_in_place(
                    work.as_mut(),
                    LltRegularization::default(),
                    Par::Seq,
                    MemStack::new(&mut stack),
                    Default::default(),
                );
                black_box(r.is_ok())
            })
        });
        let flat: Vec<f64> = (0..k * k).map(|idx| a[(idx % k, idx / k)]).collect();
        let mut buf = flat.clone();

        group.bench_with_input(BenchmarkId::new("plain", k), &k, |b, &k| {
            b.iter(|| {
                buf.copy_from_slice(&flat);
                black_box(plain_cholesky(&mut buf, k))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
