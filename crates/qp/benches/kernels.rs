//! The dense kernels of the active-set solves, to decide with numbers which
//! to use at the small sizes of the condensed QP. Not run in CI.
//!
//! - `cholesky/*`: the factorisation of a k x k block (k <= N Z) by faer and
//!   by a plain left-looking loop (a right-looking loop of contiguous column
//!   updates was measured too: 2.09 µs at k = 20 against faer's 1.61, and
//!   dropped).
//! - `inverse/*`: the explicit inverse of the dual active set, by the
//!   shipped Gauss–Jordan sweeps ([`SpdInverse`]) and by the former route,
//!   faer's Cholesky, `W = L⁻¹` by rows and `S = Wᵀ W` by rank-one updates.
//!   Also measured and dropped: the sweeps without run-time dispatch (SSE2
//!   only; 4.9 µs at k = 20), on the lower triangle only (shorter rows, no
//!   faster: 5.1 µs), and faer's triangular inverse and product (about 1.5
//!   times the former route). `inverse/faer/*` is faer's whole route
//!   (`llt::inverse`): slower up to k = 60 (29.9 against 28.2 µs), faster
//!   at 80 (54.7 against 67.9 µs), one run on 2026-12-17.

// A workspace build's Clarabel calls BLAS (see this crate's Cargo.toml).
use cesmpc_blas as _;
use std::hint::black_box;

use cesmpc_qp::kernels::SpdInverse;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{LltRegularization, cholesky_in_place, cholesky_in_place_scratch};
use faer::{Mat, MatMut, MatRef, Par};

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
    for k in [10usize, 20, 40, 60, 80] {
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

/// The former route of [`SpdInverse`]: faer's Cholesky `A = L Lᵀ`,
/// `W = L⁻¹` by rows and `S = Wᵀ W` by rank-one updates with those rows.
struct CholeskyInverse {
    l: Vec<f64>,
    w: Vec<f64>,
    stack: MemBuffer,
}

impl CholeskyInverse {
    fn new(m: usize) -> Self {
        let stack = MemBuffer::new(cholesky_in_place_scratch::<f64>(m, Par::Seq, Default::default()));
        Self { l: vec![0.0; m * m], w: vec![0.0; m * m], stack }
    }

    fn invert(&mut self, a: MatRef<'_, f64>, s: &mut [f64]) -> bool {
        let m = a.nrows();
        let (l, w) = (&mut self.l, &mut self.w);
        let mut factor = MatMut::from_column_major_slice_mut(l, m, m);
        factor.copy_from(a);
        let stack = MemStack::new(&mut self.stack);
        if cholesky_in_place(factor, LltRegularization::default(), Par::Seq, stack, Default::default()).is_err() {
            return false;
        }
        w.fill(0.0);
        for i in 0..m {
            let (above, row) = w.split_at_mut(i * m);
            let row = &mut row[..m];
            row[i] = 1.0;
            for c in 0..i {
                axpy(&mut row[..=c], -l[c * m + i], &above[c * m..c * m + c + 1]);
            }
            let inv = 1.0 / l[i * m + i];
            for v in &mut row[..=i] {
                *v *= inv;
            }
        }
        s.fill(0.0);
        for c in 0..m {
            let row = &w[c * m..c * m + c + 1];
            for (j, &x) in row.iter().enumerate() {
                axpy(&mut s[j * m + j..j * m + c + 1], x, &row[j..]);
            }
        }
        for j in 0..m {
            for i in (j + 1)..m {
                s[i * m + j] = s[j * m + i];
            }
        }
        true
    }
}

/// faer's own route: Cholesky, `llt::inverse` (triangular inverse and the
/// triangular product `L⁻ᵀ L⁻¹`, lower triangle), mirrored.
struct FaerInverse {
    l: Mat<f64>,
    out: Mat<f64>,
    stack: MemBuffer,
}

impl FaerInverse {
    fn new(m: usize) -> Self {
        let req = cholesky_in_place_scratch::<f64>(m, Par::Seq, Default::default())
            .or(faer::linalg::cholesky::llt::inverse::inverse_scratch::<f64>(m, Par::Seq));
        Self { l: Mat::zeros(m, m), out: Mat::zeros(m, m), stack: MemBuffer::new(req) }
    }

    fn invert(&mut self, a: MatRef<'_, f64>, s: &mut [f64]) -> bool {
        let m = a.nrows();
        self.l.copy_from(a);
        let stack = MemStack::new(&mut self.stack);
        if cholesky_in_place(self.l.as_mut(), LltRegularization::default(), Par::Seq, stack, Default::default())
            .is_err()
        {
            return false;
        }
        let stack = MemStack::new(&mut self.stack);
        faer::linalg::cholesky::llt::inverse::inverse(self.out.as_mut(), self.l.as_ref(), Par::Seq, stack);
        for j in 0..m {
            for i in j..m {
                let v = self.out[(i, j)];
                s[j * m + i] = v;
                s[i * m + j] = v;
            }
        }
        true
    }
}

fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

fn bench_inverse(c: &mut Criterion) {
    let mut group = c.benchmark_group("inverse");
    for k in [10usize, 20, 40, 60, 80] {
        let a = spd(k);
        let (mut sweep, mut by_sweep) = (SpdInverse::new(k), vec![0.0; k * k]);
        let (mut cholesky, mut by_cholesky) = (CholeskyInverse::new(k), vec![0.0; k * k]);
        assert!(sweep.invert(&a, &mut by_sweep) && cholesky.invert(a.as_ref(), &mut by_cholesky));
        let gap = by_sweep.iter().zip(&by_cholesky).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(gap < 1e-12, "k = {k}: the two inverses differ by {gap:e}");
        group.bench_with_input(BenchmarkId::new("sweep", k), &k, |b, _| {
            b.iter(|| black_box(sweep.invert(&a, &mut by_sweep)))
        });
        group.bench_with_input(BenchmarkId::new("cholesky", k), &k, |b, _| {
            b.iter(|| black_box(cholesky.invert(a.as_ref(), &mut by_cholesky)))
        });
        let (mut faer_route, mut by_faer) = (FaerInverse::new(k), vec![0.0; k * k]);
        assert!(faer_route.invert(a.as_ref(), &mut by_faer));
        let gap = by_sweep.iter().zip(&by_faer).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(gap < 1e-12, "k = {k}: faer's inverse differs by {gap:e}");
        group.bench_with_input(BenchmarkId::new("faer", k), &k, |b, _| {
            b.iter(|| black_box(faer_route.invert(a.as_ref(), &mut by_faer)))
        });
    }
    group.finish();
}

criterion_group!(benches, bench, bench_inverse);
criterion_main!(benches);
