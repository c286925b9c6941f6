use cesmpc_model::{JointLimits, TorqueBounds, Vector};
use nalgebra::DMatrix;

use crate::LmiError;
use crate::certificate::{TerminalSet, certify_terminal_set};
use crate::lqr::lqr_terminal_set;
use crate::problem::TerminalSetProblem;
use crate::synthesis::synthesize;
use crate::vmax::{OperatingRegion, v_max_from_torque_limits};

/// First guess of the position half-width of Ω, rad.
const START_POSITION_MARGIN: f64 = 0.05;
/// First guess of the velocity half-width of Ω, rad/s.
const START_VELOCITY_MARGIN: f64 = 1.0;
/// Fraction of the proved acceleration bound that is used.
const SAFETY: f64 = 0.9;
/// Passes of the design after which a set whose extent still leaves the
/// region of its acceleration bound is an error.
const MAX_DESIGN_PASSES: usize = 4;

/// What the terminal ingredients of the dual mode are designed for: the
/// stage weights of the MPC, the torque limits and the reference the arm
/// will follow. Units: s, rad, rad/s, rad/s², N m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TerminalDesign<'a, const N: usize> {
    /// Sampling period `T`, s.
    pub period: f64,
    /// Diagonal of the position weight `Q1`, 1/rad².
    pub q1: Vector<N>,
    /// Diagonal of the velocity weight `Q2`, s²/rad².
    pub q2: Vector<N>,
    /// Symmetric torque limits, N m.
    pub torque_limit: Vector<N>,
    /// Reference samples `(q_r, q_r', q_r'')` over which the local law must
    /// respect the limits.
    pub reference: &'a [(Vector<N>, Vector<N>, Vector<N>)],
    /// How `P` and `H` are chosen.
    pub method: TerminalMethod,
}

/// The design of the terminal cost and local gain.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum TerminalMethod {
    /// The paper's choice: the SDP that maximises the volume of Ω
    /// ([`synthesize`], log det).
    #[default]
    MaxVolume,
    /// The local gain that is the unconstrained optimum of the stage
    /// weights with acceleration weight `r` ((rad/s²)⁻², > 0): the LQR,
    /// `P` its Riccati solution, Ω the largest level set meeting `v_max`
    /// ([`lqr_terminal_set`]).
    Lqr {
        /// Weight on the acceleration `v` of the local law.
        r: f64,
    },
}

/// The certified terminal ingredients `(P, H, Ω)` of the dual mode for a
/// design: the procedure that the scenarios run.
///
/// The acceleration bound `v_max` comes from the torque limits over the
/// reference ([`v_max_from_torque_limits`], safety 0.9) with margins
/// that hold Ω: from 0.05 rad and 1 rad/s, grown to the extent of Ω and
/// solved again until Ω lies within them (the second pass on every design
/// tried). The design is the maximum-volume SDP with the stage
/// weights and `R = 0` on the acceleration, or the LQR of the same weights
/// ([`TerminalMethod`]); either is certified.
///
/// # Errors
/// [`LmiError::NoMargin`] when the reference torque alone reaches a limit,
/// [`LmiError::Unsettled`] when Ω still leaves the region after four
/// passes, [`LmiError::InvalidParameter`] for bad data, and the synthesis'
/// errors when the SDP cannot be solved and certified.
pub fn terminal_ingredients<R: TorqueBounds<N> + Sync, const N: usize>(
    model: &R,
    design: &TerminalDesign<'_, N>,
) -> Result<TerminalSet, LmiError> {
    Ok(designed(model, design)?.0)
}

/// The terminal ingredients of [`terminal_ingredients`] with `Ω` shrunk to
/// lie inside the position and speed `limits` around every reference
/// sample, so that the local law, which keeps `Ω` invariant, keeps the
/// limits too (the terminal and dual modes stay recursively feasible with
/// the limit rows).
///
/// With the deviation `δ = (q - q_r, q' - q_r')` and `Ω = {δᵀPδ <= 1}`,
/// `S = P⁻¹`, the largest `|δ_i|` over `Ω` is `sqrt(S_ii)`. The room of
/// coordinate `i` is `m_i`, the smallest distance over the samples from the
/// reference to the limit (`min(q_r - lower, upper - q_r)` for a position,
/// `v - |q_r'|` for a speed). The level set `{δᵀPδ <= c}`,
/// `c = min(1, min_i m_i² / S_ii)`, is the largest inside the box, and
/// `P / c` describes it: its decrease matrix
/// `(A+BH)ᵀ(P/c)(A+BH) - P/c + Q + HᵀRH = (1/c)[(A+BH)ᵀP(A+BH) - P] + Q + HᵀRH
/// <= (1 - 1/c)(Q + HᵀRH) <= 0` and its inputs are within those of `Ω`, so
/// it is certified again ([`certify_terminal_set`]) with the same `H`.
/// Where the limits leave `Ω` inside (`c = 1`) the set is the unshrunk one,
/// bit for bit.
///
/// # Errors
/// As [`terminal_ingredients`]; [`LmiError::OutsideLimits`] when a
/// reference sample is at or beyond a limit (no room for any set);
/// [`LmiError::InvalidParameter`] for limits that do not validate.
pub fn terminal_ingredients_within<R: TorqueBounds<N> + Sync, const N: usize>(
    model: &R,
    design: &TerminalDesign<'_, N>,
    limits: &JointLimits<N>,
) -> Result<TerminalSet, LmiError> {
    limits.validate()?;
    let room = room_within(limits, design.reference)?;
    let (set, problem) = designed(model, design)?;
    let level = (0..2 * N).map(|i| room[i] * room[i] / set.s[(i, i)]).fold(1.0, f64::min);
    if level >= 1.0 {
        return Ok(set);
    }
    certify_terminal_set(&problem, set.p / level, set.h)
}

/// The room `m_i` of each coordinate of `δ` within `limits` over the
/// reference `samples`: positions first, then speeds (∞ without a limit).
fn room_within<const N: usize>(
    limits: &JointLimits<N>,
    samples: &[(Vector<N>, Vector<N>, Vector<N>)],
) -> Result<Vec<f64>, LmiError> {
    let mut room = vec![f64::INFINITY; 2 * N];
    for (k, (q, qd, _)) in samples.iter().enumerate() {
        for j in 0..N {
            let position = (q[j] - limits.lower[j]).min(limits.upper[j] - q[j]);
            let speed = limits.velocity[j] - qd[j].abs();
            for (i, value, quantity) in [(j, position, "position"), (N + j, speed, "speed")] {
                if value.is_nan() || value <= 0.0 {
                    return Err(LmiError::OutsideLimits { joint: j, sample: k, quantity });
                }
                room[i] = room[i].min(value);
            }
        }
    }
    Ok(room)
}

/// [`terminal_ingredients`] with the problem its set was certified for.
///
/// `v_max` is proved over the states within `position_margin` and
/// `velocity_margin` (Euclidean norms over the joints) of the reference,
/// so the set is accepted only when its own extent lies within them: the
/// largest Euclidean norm over Ω of its position part, `sqrt(λ_max)` of
/// `S`'s position block, and of its velocity part. The margins start at
/// 0.05 rad and 1 rad/s and grow to the extent of each pass's set; larger
/// margins give a smaller `v_max` and a smaller set, so the second pass
/// fits on every design tried (the paper's circle with weights 0.01 to
/// 1000 and torque limits 1 to 100 times the paper's).
fn designed<R: TorqueBounds<N> + Sync, const N: usize>(
    model: &R,
    design: &TerminalDesign<'_, N>,
) -> Result<(TerminalSet, TerminalSetProblem), LmiError> {
    let (mut position_margin, mut velocity_margin) = (START_POSITION_MARGIN, START_VELOCITY_MARGIN);
    let samples = design.reference.to_vec();
    let mut extent = (f64::NAN, f64::NAN);
    for _ in 0..MAX_DESIGN_PASSES {
        let region = OperatingRegion { samples: samples.clone(), position_margin, velocity_margin, safety: SAFETY };
        let v_max = v_max_from_torque_limits(model, &region, &design.torque_limit)?;
        let problem = TerminalSetProblem::double_integrator(
            design.period,
            design.q1.as_slice(),
            design.q2.as_slice(),
            &[0.0; N],
            v_max.as_slice(),
        )?;
        let set = match design.method {
            TerminalMethod::MaxVolume => synthesize(&problem)?,
            TerminalMethod::Lqr { r } => lqr_terminal_set(&problem, &[r; N])?,
        };
        extent = (block_extent(&set.s, 0, N), block_extent(&set.s, N, N));
        if extent.0 <= position_margin && extent.1 <= velocity_margin {
            return Ok((set, problem));
        }
        position_margin = position_margin.max(extent.0);
        velocity_margin = velocity_margin.max(extent.1);
    }
    Err(LmiError::Unsettled { passes: MAX_DESIGN_PASSES, position_extent: extent.0, velocity_extent: extent.1 })
}

/// The largest Euclidean norm of the coordinates `start..start + len` of
/// `δ` over `{δᵀ S⁻¹ δ <= 1}`: `sqrt(λ_max)` of that diagonal block of `S`
/// (∞ when not finite).
fn block_extent(s: &DMatrix<f64>, start: usize, len: usize) -> f64 {
    let block = s.view((start, start), (len, len)).into_owned();
    if !block.iter().all(|v| v.is_finite()) {
        return f64::INFINITY;
    }
    block.symmetric_eigenvalues().iter().fold(0.0f64, |a, &b| a.max(b)).sqrt()
}
