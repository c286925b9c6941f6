use nalgebra::SVector;

use crate::golden::golden_section;
use crate::path::Path;

/// The exact contour error: the distance from a point to the nearest point
/// of the whole desired path (ERRATA 6), not the tangent estimate of eq. (9).
///
/// The path is sampled densely once. A query finds the best few local minima
/// of the sampled distance and refines each by golden-section search on the
/// bracket between its grid neighbours, where the distance is unimodal for a
/// fine enough grid. The grid is split into blocks with bounding circles
/// (radius grown by the largest sample spacing, so that they also cover the
/// path between samples): a block whose lower bound exceeds the best sampled
/// distance so far cannot hold the nearest point and is skipped. Queries do
/// not allocate.
pub struct ContourDistance<'a, P: ?Sized, const D: usize> {
    path: &'a P,
    grid: Vec<SVector<f64, D>>,
    blocks: Vec<Block<D>>,
    closed: bool,
}

/// A run of consecutive grid samples and a circle that covers them.
struct Block<const D: usize> {
    start: usize,
    end: usize,
    center: SVector<f64, D>,
    radius: f64,
}

/// Local minima refined per query.
const CANDIDATES: usize = 3;
/// Golden-section iterations: the bracket (two grid steps) shrinks by
/// 0.618^36 ≈ 3e-8, to below 1e-10 in the path parameter for 4096 samples.
/// The distance is flat at its minimum, so in floating point the search
/// finds the parameter only to about the square root of the rounding error
/// (measured: 2.4e-9 on a circle of 5 cm) and the distance to the rounding
/// of the squared distances (measured: 2.8e-12 m for points on a circle of
/// 10 cm, `crates/scenario/tests/plan.rs`).
const GOLDEN_ITERATIONS: usize = 36;
/// Samples per block.
const BLOCK: usize = 64;

impl<'a, P: Path<D> + ?Sized, const D: usize> ContourDistance<'a, P, D> {
    /// Samples `path` at `resolution` points (at least 16).
    pub fn new(path: &'a P, resolution: usize) -> Self {
        let closed = path.is_closed();
        let n = resolution.max(16);
        let denom = if closed { n as f64 } else { (n - 1) as f64 };
        let grid: Vec<SVector<f64, D>> = (0..n).map(|i| path.point(i as f64 / denom)).collect();
        let spacing = (0..n).map(|i| (grid[(i + 1) % n] - grid[i]).norm()).fold(0.0, f64::max);
        let blocks = (0..n)
            .step_by(BLOCK)
            .map(|start| {
                let end = (start + BLOCK).min(n);
                let center = grid[start..end].iter().sum::<SVector<f64, D>>() / (end - start) as f64;
                let radius = grid[start..end].iter().map(|g| (g - center).norm()).fold(0.0, f64::max) + spacing;
                Block { start, end, center, radius }
            })
            .collect();
        Self { path, grid, blocks, closed }
    }

    fn param(&self, i: usize) -> f64 {
        let n = self.grid.len();
        if self.closed { i as f64 / n as f64 } else { i as f64 / (n - 1) as f64 }
    }

    fn d2(&self, i: usize, p: &SVector<f64, D>) -> f64 {
        (self.grid[i] - p).norm_squared()
    }

    /// Whether grid point `i` is a local minimum of the sampled distance.
    fn is_local_minimum(&self, i: usize, d2: f64, p: &SVector<f64, D>) -> bool {
        let n = self.grid.len();
        let (before, after) = if self.closed {
            (Some((i + n - 1) % n), Some((i + 1) % n))
        } else {
            (i.checked_sub(1), (i + 1 < n).then_some(i + 1))
        };
        [before, after].into_iter().flatten().all(|j| d2 <= self.d2(j, p))
    }

    /// Nearest path parameter and the distance to it, m.
    pub fn nearest(&self, p: &SVector<f64, D>) -> (f64, f64) {
        let lower = |b: &Block<D>| ((b.center - p).norm() - b.radius).max(0.0);
        // An upper bound from the block that looks nearest.
        let first = self.blocks.iter().min_by(|a, b| lower(a).total_cmp(&lower(b))).expect("at least 16 samples");
        let mut bound = (first.start..first.end).map(|i| self.d2(i, p)).fold(f64::INFINITY, f64::min);
        // The best CANDIDATES local minima (index, squared distance), sorted.
        let mut minima = [(usize::MAX, f64::INFINITY); CANDIDATES];
        for block in &self.blocks {
            let lb = lower(block);
            if lb * lb > bound {
                continue;
            }
            for i in block.start..block.end {
                let d2 = self.d2(i, p);
                bound = bound.min(d2);
                if d2 < minima[CANDIDATES - 1].1 && self.is_local_minimum(i, d2, p) {
                    minima[CANDIDATES - 1] = (i, d2);
                    minima.sort_by(|a, b| a.1.total_cmp(&b.1));
                }
            }
        }
        let step = self.param(1) - self.param(0);
        let mut best = (self.param(minima[0].0), minima[0].1);
        for &(i, _) in minima.iter().filter(|m| m.0 != usize::MAX) {
            let s = self.param(i);
            let (mut lo, mut hi) = (s - step, s + step);
            if !self.closed {
                lo = lo.max(0.0);
                hi = hi.min(1.0);
            }
            let (s_min, d_min) = self.golden(p, lo, hi);
            if d_min < best.1 {
                best = (s_min, d_min);
            }
        }
        let s = if self.closed { best.0.rem_euclid(1.0) } else { best.0 };
        (s, best.1.sqrt())
    }

    /// Distance from `p` to the path, m.
    pub fn distance(&self, p: &SVector<f64, D>) -> f64 {
        self.nearest(p).1
    }

    fn golden(&self, p: &SVector<f64, D>, a: f64, b: f64) -> (f64, f64) {
        golden_section(|s| (self.path.point(s) - p).norm_squared(), a, b, GOLDEN_ITERATIONS)
    }
}
