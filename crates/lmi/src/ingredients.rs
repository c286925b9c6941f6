use cesmpc_model::{TorqueBounds, Vector};

use crate::LmiError;
use crate::certificate::TerminalSet;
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
/// reference ([`v_max_from_torque_limits`], safety 0.9) with margins equal
/// to Ω's own half-widths: from 0.05 rad and 1 rad/s, one fixed-point pass
/// (margins grown to the first solution's half-widths and solved again when
/// it did not fit). The design is the maximum-volume SDP with the stage
/// weights and `R = 0` on the acceleration, or the LQR of the same weights
/// ([`TerminalMethod`]); either is certified.
///
/// # Errors
/// [`LmiError::NoMargin`] when the reference torque alone reaches a limit,
/// [`LmiError::InvalidParameter`] for bad data, and the synthesis' errors
/// when the SDP cannot be solved and certified.
pub fn terminal_ingredients<R: TorqueBounds<N> + Sync, const N: usize>(
    model: &R,
    design: &TerminalDesign<'_, N>,
) -> Result<TerminalSet, LmiError> {
    let (mut position_margin, mut velocity_margin) = (START_POSITION_MARGIN, START_VELOCITY_MARGIN);
    let samples = design.reference.to_vec();
    let mut pass = 0;
    loop {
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
        let widths = &set.diagnostics.half_widths;
        let position_width = widths[..N].iter().copied().fold(0.0, f64::max);
        let velocity_width = widths[N..].iter().copied().fold(0.0, f64::max);
        pass += 1;
        if (position_width <= position_margin && velocity_width <= velocity_margin) || pass == 2 {
            return Ok(set);
        }
        position_margin = position_margin.max(position_width);
        velocity_margin = velocity_margin.max(velocity_width);
    }
}
