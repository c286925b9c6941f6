use cesmpc_model::{InvalidParameter, TorqueBounds, Vector};
use rayon::prelude::*;

use crate::LmiError;

/// Where the local law will be used: reference states `(q_r, q_r', q_r'')`
/// along the path, and how far the arm may be from them (the extent of Ω).
#[derive(Debug, Clone, PartialEq)]
pub struct OperatingRegion<const N: usize> {
    /// Reference samples `(q, q', q'')`, rad, rad/s, rad/s².
    pub samples: Vec<(Vector<N>, Vector<N>, Vector<N>)>,
    /// Largest position deviation from the reference inside Ω (Euclidean
    /// norm over the joints), rad.
    pub position_margin: f64,
    /// Largest velocity deviation from the reference inside Ω (Euclidean
    /// norm over the joints), rad/s.
    pub velocity_margin: f64,
    /// Fraction of the proved bound that is returned (e.g. 0.9), in (0, 1].
    pub safety: f64,
}

/// Samples per block of the first, coarse pass of
/// [`v_max_from_torque_limits`].
pub const BLOCK: usize = 8;

/// A uniform acceleration bound `v_max` for which the local law
/// `tau = M(q)(q''_r + v) + C(q, q') q' + G(q)` respects `|tau_j| <= limit_j`
/// over the whole operating region, proved rather than sampled:
///
/// `|tau_j| <= |(M q''_r + C q' + G)_j| + sum_k |M_jk| |v_k|`, so with
/// `|v_k| <= α` for all k the limit holds when
/// `α <= (limit_j - |(M q''_r + C q' + G)_j|) / sum_k |M_jk|`.
/// At every sample, the model's [`TorqueBounds`] bound the torque and the
/// row sum of `M` from above over every state within `position_margin`
/// and `velocity_margin` (Euclidean norms over the joints) of the
/// reference (affine arithmetic, rounding covered), so the minimum over
/// the samples holds at every such state, not only at visited points. The
/// result is multiplied by `safety`, margin for what the region leaves out
/// (the arm between reference samples, a model that differs from the
/// plant's).
///
/// The minimum is found without bounding every sample: a first pass bounds
/// blocks of [`BLOCK`] consecutive samples at once (the region around the
/// middle sample grown by the block's spread, the acceleration's spread
/// added through the row sum), which can only be lower than the bound of
/// any of their samples; then blocks are bounded sample by sample in
/// increasing order of their block bound: the lowest block, then every
/// block whose bound is below what it gave (both in parallel, rayon). The
/// result equals the minimum over every sample.
///
/// # Errors
/// [`LmiError::NoMargin`] when the torque the reference needs somewhere in
/// the region of a sample may reach a limit; [`LmiError::InvalidParameter`]
/// for bad margins or safety, or no samples.
pub fn v_max_from_torque_limits<R: TorqueBounds<N> + Sync, const N: usize>(
    model: &R,
    region: &OperatingRegion<N>,
    torque_limit: &Vector<N>,
) -> Result<Vector<N>, LmiError> {
    for (name, v) in [("position_margin", region.position_margin), ("velocity_margin", region.velocity_margin)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(LmiError::from(InvalidParameter::new(name, v, "must be finite and >= 0")));
        }
    }
    if !(region.safety > 0.0 && region.safety <= 1.0) {
        return Err(LmiError::from(InvalidParameter::new("safety", region.safety, "must be in (0, 1]")));
    }
    if region.samples.is_empty() {
        return Err(LmiError::from(InvalidParameter::new("samples", 0.0, "need at least one sample")));
    }
    let blocks: Vec<&[(Vector<N>, Vector<N>, Vector<N>)]> = region.samples.chunks(BLOCK).collect();
    let mut order: Vec<(f64, usize)> =
        blocks.par_iter().enumerate().map(|(b, block)| (block_bound(model, region, torque_limit, block), b)).collect();
    order.sort_by(|x, y| x.0.total_cmp(&y.0));
    // The lowest block sample by sample, then, at once, every block whose
    // coarse bound is below what it gave: the others cannot lower the
    // minimum.
    let first = samples_bound(model, region, torque_limit, &[order[0].1], &blocks)?;
    let below: Vec<usize> = order[1..].iter().take_while(|(coarse, _)| *coarse < first).map(|&(_, b)| b).collect();
    let alpha = first.min(samples_bound(model, region, torque_limit, &below, &blocks)?);
    Ok(Vector::<N>::repeat(alpha * region.safety))
}

/// The minimum of the sample bounds of the blocks `chosen` (in parallel);
/// the first sample in block order without room is the error.
fn samples_bound<R: TorqueBounds<N> + Sync, const N: usize>(
    model: &R,
    region: &OperatingRegion<N>,
    limit: &Vector<N>,
    chosen: &[usize],
    blocks: &[&[(Vector<N>, Vector<N>, Vector<N>)]],
) -> Result<f64, LmiError> {
    let mut chosen = chosen.to_vec();
    chosen.sort_unstable();
    let samples: Vec<_> = chosen.iter().flat_map(|&b| blocks[b].iter()).collect();
    let bounds: Vec<Result<f64, LmiError>> = samples
        .par_iter()
        .map(|(q, qd, qdd)| {
            let bound = model.torque_bound(q, qd, qdd, region.position_margin, region.velocity_margin);
            room_over_gain(&bound.torque, &bound.gain, limit).map_err(|j| LmiError::NoMargin {
                joint: j,
                torque: bound.torque[j],
                limit: limit[j],
            })
        })
        .collect();
    bounds.into_iter().try_fold(f64::INFINITY, |alpha, b| Ok(alpha.min(b?)))
}

/// `min_j (limit_j - torque_j) / gain_j`, rounded down; `Err(j)` when
/// joint `j` has no room (or the numbers are not finite).
fn room_over_gain<const N: usize>(torque: &Vector<N>, gain: &Vector<N>, limit: &Vector<N>) -> Result<f64, usize> {
    let mut alpha = f64::INFINITY;
    for j in 0..N {
        let room = (limit[j] - torque[j]).next_down();
        if room <= 0.0 || room.is_nan() || gain[j].is_nan() {
            return Err(j);
        }
        alpha = alpha.min((room / gain[j]).next_down());
    }
    Ok(alpha)
}

/// A lower bound of the sample bounds of `block`: the region around its
/// middle sample grown by the largest distance of the block's positions
/// and velocities from it, and the largest acceleration difference `Δ`
/// (per joint) added as `gain_j Δ`. `-∞` when it leaves no room.
fn block_bound<R: TorqueBounds<N>, const N: usize>(
    model: &R,
    region: &OperatingRegion<N>,
    limit: &Vector<N>,
    block: &[(Vector<N>, Vector<N>, Vector<N>)],
) -> f64 {
    let (q, qd, qdd) = &block[block.len() / 2];
    let spread = |f: &dyn Fn(&(Vector<N>, Vector<N>, Vector<N>)) -> f64| block.iter().map(f).fold(0.0, f64::max);
    let grown = |margin: f64, d: f64| (margin + d * (1.0 + 1e-12)).next_up();
    let position_margin = grown(region.position_margin, spread(&|s| (s.0 - q).norm()));
    let velocity_margin = grown(region.velocity_margin, spread(&|s| (s.1 - qd).norm()));
    let acceleration = grown(0.0, spread(&|s| (s.2 - qdd).amax()));
    let bound = model.torque_bound(q, qd, qdd, position_margin, velocity_margin);
    let torque = bound.torque + bound.gain * acceleration * (1.0 + 1e-12);
    room_over_gain(&torque, &bound.gain, limit).unwrap_or(f64::NEG_INFINITY)
}
