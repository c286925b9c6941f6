use cesmpc_model::{Dynamics, InvalidParameter, Vector};

use crate::LmiError;

/// Where the local law will be used: reference states `(q_r, q_r', q_r'')`
/// along the path, and how far the arm may be from them (the extent of Ω).
#[derive(Debug, Clone, PartialEq)]
pub struct OperatingRegion<const N: usize> {
    /// Reference samples `(q, q', q'')`, rad, rad/s, rad/s².
    pub samples: Vec<(Vector<N>, Vector<N>, Vector<N>)>,
    /// Largest position deviation from the reference inside Ω, rad.
    pub position_margin: f64,
    /// Largest velocity deviation from the reference inside Ω, rad/s.
    pub velocity_margin: f64,
    /// Fraction of the computed bound that is returned (e.g. 0.9), covering
    /// what the corner sampling below may miss.
    pub safety: f64,
}

/// Box dimensions (`2N`) up to which [`v_max_from_torque_limits`] visits
/// every corner at every sample.
pub const ALL_CORNERS_UP_TO: usize = 10;
/// Corners visited per sample above [`ALL_CORNERS_UP_TO`].
pub const SAMPLED_CORNERS: usize = 1024;

/// SplitMix64: a fixed, well-mixed sequence of corner choices.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform acceleration bound `v_max` for which the local law
/// `tau = M(q)(q''_r + v) + C(q, q') q' + G(q)` respects `|tau_j| <= limit_j`
/// over the operating region:
///
/// `|tau_j| <= |(M q''_r + C q' + G)_j| + sum_k |M_jk| |v_k|`, so with
/// `|v_k| <= α` for all k the limit holds when
/// `α <= (limit_j - |(M q''_r + C q' + G)_j|) / sum_k |M_jk|`.
/// The minimum is taken over every sample, at the reference state and at the
/// corners of the box `q_r ± position_margin`, `q_r' ± velocity_margin`, and
/// multiplied by `safety`. The box has `2N` dimensions: up to
/// [`ALL_CORNERS_UP_TO`] (five joints) every corner of it is visited; above,
/// each sample visits [`SAMPLED_CORNERS`] corners of a fixed pseudo-random
/// sequence that changes from sample to sample (all 16 384 corners of a
/// 7-joint arm at each of 1500 samples would take minutes). This is a sampled
/// bound, not a proof over the continuum; the controller checks the local
/// torque online and falls back to the MPC.
///
/// # Errors
/// [`LmiError::NoMargin`] when the reference torque alone reaches a limit;
/// [`LmiError::InvalidParameter`] for bad margins or safety.
pub fn v_max_from_torque_limits<R: Dynamics<N>, const N: usize>(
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
    let mut alpha = f64::INFINITY;
    let dims = 2 * N;
    for (index, (q, qd, qdd)) in region.samples.iter().enumerate() {
        // `None` is the reference state itself; `Some(bits)` a corner, bit
        // i set for + on coordinate i (positions, then velocities).
        let all = (dims <= ALL_CORNERS_UP_TO).then(|| (0..1u64 << dims).map(Some));
        let sampled = (dims > ALL_CORNERS_UP_TO).then(|| {
            (0..SAMPLED_CORNERS as u64).map(move |k| Some(splitmix64((index as u64) << 32 | k) & ((1u64 << dims) - 1)))
        });
        let corners = std::iter::once(None).chain(all.into_iter().flatten()).chain(sampled.into_iter().flatten());
        for corner in corners {
            let sign = |bit: usize| match corner {
                None => 0.0,
                Some(bits) if bits >> bit & 1 == 1 => 1.0,
                Some(_) => -1.0,
            };
            let qc = Vector::<N>::from_fn(|i, _| q[i] + sign(i) * region.position_margin);
            let vc = Vector::<N>::from_fn(|i, _| qd[i] + sign(N + i) * region.velocity_margin);
            let m = model.mass_matrix(&qc);
            let bias = m * qdd + model.bias_torque(&qc, &vc);
            for j in 0..N {
                let room = torque_limit[j] - bias[j].abs();
                if room <= 0.0 {
                    return Err(LmiError::NoMargin { joint: j, torque: bias[j], limit: torque_limit[j] });
                }
                let gain: f64 = (0..N).map(|k| m[(j, k)].abs()).sum();
                alpha = alpha.min(room / gain);
            }
        }
    }
    if !alpha.is_finite() {
        return Err(LmiError::from(InvalidParameter::new("samples", 0.0, "need at least one sample")));
    }
    Ok(Vector::<N>::repeat(alpha * region.safety))
}
