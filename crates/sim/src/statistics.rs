//! Statistics of a run's step times: the quantiles a real-time loop is
//! judged by, for `cargo xtask latency`, the run metrics, Python
//! (`cesmpc.step_time_tails`) and C (`cesmpc_step_time_tails`).

/// The `p`-quantile of `sorted` (increasing), by nearest rank: the
/// smallest value with at least a fraction `p` of the values at or below
/// it (`p` clamped to the first and the last value); NaN when empty.
pub fn quantile_sorted(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// The `p`-quantile of `values` in any order ([`quantile_sorted`] of a
/// sorted copy; NaN sorts last); NaN when empty.
pub fn quantile(values: &[f64], p: f64) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    quantile_sorted(&sorted, p)
}

/// The tail of a distribution of step times (or of any values, in their
/// unit): nearest-rank quantiles ([`quantile_sorted`]) and the maximum.
/// Every field is NaN for no values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepTimeTails {
    /// Number of values.
    pub count: usize,
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// 99.99th percentile.
    pub p9999: f64,
    /// Largest value.
    pub max: f64,
}

impl StepTimeTails {
    /// The tails of `values` (any order).
    pub fn of(values: &[f64]) -> Self {
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        let q = |p| quantile_sorted(&sorted, p);
        Self {
            count: sorted.len(),
            p50: q(0.5),
            p99: q(0.99),
            p999: q(0.999),
            p9999: q(0.9999),
            max: sorted.last().copied().unwrap_or(f64::NAN),
        }
    }

    /// `p50, p99, p99.9, p99.99, max`, in that order.
    pub fn values(&self) -> [f64; 5] {
        [self.p50, self.p99, self.p999, self.p9999, self.max]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Nearest rank on 1..=100 and on a shuffled set of 10 000: the
    /// quantile is the value of rank `ceil(p n)`.
    #[test]
    fn quantiles_are_the_nearest_rank() {
        let hundred: Vec<f64> = (1..=100).map(f64::from).collect();
        for (p, want) in [(0.0, 1.0), (0.5, 50.0), (0.99, 99.0), (0.991, 100.0), (1.0, 100.0)] {
            assert_eq!(quantile(&hundred, p).to_bits(), f64::to_bits(want), "p = {p}");
        }
        assert_eq!(quantile(&[3.0, 1.0, 2.0], 0.5).to_bits(), 2.0_f64.to_bits());
        assert!(quantile(&[], 0.5).is_nan());
        // 10 000 values in a scrambled order (a multiplicative permutation).
        let values: Vec<f64> = (0..10_000_u64).map(|i| ((i * 7_919) % 10_000) as f64).collect();
        let tails = StepTimeTails::of(&values);
        assert_eq!(tails.count, 10_000);
        assert_eq!(tails.values().map(f64::to_bits), [4_999.0, 9_899.0, 9_989.0, 9_998.0, 9_999.0].map(f64::to_bits));
        let none = StepTimeTails::of(&[]);
        assert!(none.values().iter().all(|v| v.is_nan()) && none.count == 0);
    }
}
