//! A designed terminal set as a value: `Ω = {δ : δᵀPδ <= 1}` and the local
//! gain `H` of the dual and terminal modes (eq. 21-25), with what it was
//! designed for. Designed once, it is given to several controllers (a
//! terminal- and a dual-mode CES-MPC of the same weights share it), saved to
//! a file and loaded again, so that a controller is made in microseconds.

use cesmpc_lmi::TerminalMethod;
use cesmpc_model::Vector;
use cesmpc_mpc::{DualMode, TerminalPolicy};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::FieldPath;
use crate::error::ScenarioError;
use crate::error::SyntaxError;
use crate::spec::TerminalDesignSpec;

/// What a terminal set is designed for besides the period, the limits and
/// the reference: the stage weights `Q1`, `Q2` and the design method. A
/// scenario's controllers with equal keys share one design.
pub(crate) type TerminalKey<const N: usize> = (Vector<N>, Vector<N>, TerminalMethod);

/// The version of the file format [`TerminalSet::to_json`] writes.
pub const TERMINAL_SET_FORMAT: u32 = 1;

/// A terminal set and the design it holds for: the sampling period, the
/// stage weights, the design method, the torque limits and the joint
/// reference it was certified along (its sample count and a digest of its
/// values). A controller takes it only with the same period, weights,
/// method and limits; along another reference the certificate does not
/// apply (the set was sized by that reference's torque margin).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerminalSet {
    /// The file format ([`TERMINAL_SET_FORMAT`]).
    pub format: u32,
    /// Number of joints `N`.
    pub joints: usize,
    /// Sampling period `T`, s.
    pub sample_period: f64,
    /// Stage weight `Q1` per joint.
    pub q1: Vec<f64>,
    /// Stage weight `Q2` per joint.
    pub q2: Vec<f64>,
    /// The design: the SDP of largest volume or the LQR's level set.
    pub design: TerminalDesignSpec,
    /// The LQR design's acceleration weight, (rad/s²)⁻² (none for the SDP).
    pub terminal_r: Option<f64>,
    /// Torque limits it holds within, N m.
    pub torque_limit: Vec<f64>,
    /// Samples of the joint reference it was designed over.
    pub reference_samples: usize,
    /// FNV-1a digest (hex) of that reference's `q`, `q'`, `q''` values.
    pub reference_digest: String,
    /// `P`: `2N` rows of `2N` values.
    pub p: Vec<Vec<f64>>,
    /// `H`: `N` rows of `2N` values, rad/s² per unit of `δ`.
    pub h: Vec<Vec<f64>>,
}

/// The FNV-1a digest of the bits of every value of `samples`, as hex.
pub(crate) fn digest<const N: usize>(samples: &[(Vector<N>, Vector<N>, Vector<N>)]) -> String {
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for (q, qd, qdd) in samples {
        for x in q.iter().chain(qd.iter()).chain(qdd.iter()) {
            for byte in x.to_bits().to_le_bytes() {
                hash = (hash ^ u64::from(byte)).wrapping_mul(PRIME);
            }
        }
    }
    format!("{hash:016x}")
}

/// A design method as the file writes it: the design and the LQR's weight.
fn design_of(method: &TerminalMethod) -> (TerminalDesignSpec, Option<f64>) {
    match method {
        TerminalMethod::MaxVolume => (TerminalDesignSpec::MaxVolume, None),
        TerminalMethod::Lqr { r } => (TerminalDesignSpec::Lqr, Some(*r)),
    }
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

fn matrix(rows: &[Vec<f64>], columns: usize) -> Option<DMatrix<f64>> {
    if rows.iter().any(|r| r.len() != columns) {
        return None;
    }
    Some(DMatrix::from_fn(rows.len(), columns, |i, j| rows[i][j]))
}

impl TerminalSet {
    /// The set `designed` for `key` (weights and method), the period `T`
    /// (s), the torque limits (N m) and the reference `samples`.
    pub(crate) fn new<const N: usize>(
        key: &TerminalKey<N>,
        period: f64,
        torque_limit: &Vector<N>,
        samples: &[(Vector<N>, Vector<N>, Vector<N>)],
        designed: &DualMode,
    ) -> Self {
        let (q1, q2, method) = key;
        let (design, terminal_r) = design_of(method);
        Self {
            format: TERMINAL_SET_FORMAT,
            joints: N,
            sample_period: period,
            q1: q1.as_slice().to_vec(),
            q2: q2.as_slice().to_vec(),
            design,
            terminal_r,
            torque_limit: torque_limit.as_slice().to_vec(),
            reference_samples: samples.len(),
            reference_digest: digest(samples),
            p: rows(&designed.p),
            h: rows(&designed.h),
        }
    }

    /// The dual-mode ingredients for a controller of `N` joints with the
    /// design `key`, the period (s) and the torque limits (N m), run with
    /// `policy` and the relaxation weight `penalty`.
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] at `terminal_set.<field>` for the first
    /// field designed for something else (joints, period, `q1`, `q2`,
    /// design, `terminal_r`, torque limits).
    pub(crate) fn dual_mode_for<const N: usize>(
        &self,
        key: &TerminalKey<N>,
        period: f64,
        torque_limit: &Vector<N>,
        policy: TerminalPolicy,
        penalty: f64,
    ) -> Result<DualMode, ScenarioError> {
        let (q1, q2, method) = key;
        let differs = |field: &str, designed: String, asked: String| {
            ScenarioError::invalid(
                FieldPath::parse("terminal_set").key(field),
                designed,
                format!("the set was designed for this; the controller has {asked}: design it for the controller"),
            )
        };
        let same =
            |a: &[f64], b: &[f64]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        if self.joints != N {
            return Err(differs("joints", self.joints.to_string(), N.to_string()));
        }
        let checks: [(&str, &[f64], &[f64]); 4] = [
            ("sample_period", std::slice::from_ref(&self.sample_period), std::slice::from_ref(&period)),
            ("q1", &self.q1, q1.as_slice()),
            ("q2", &self.q2, q2.as_slice()),
            ("torque_limit", &self.torque_limit, torque_limit.as_slice()),
        ];
        for (field, designed, asked) in checks {
            if !same(designed, asked) {
                return Err(differs(field, format!("{designed:?}"), format!("{asked:?}")));
            }
        }
        let (design, terminal_r) = design_of(method);
        if (self.design, self.terminal_r.map(f64::to_bits)) != (design, terminal_r.map(f64::to_bits)) {
            let show = |d: TerminalDesignSpec, r: Option<f64>| format!("{d:?} (terminal_r {r:?})");
            return Err(differs("design", show(self.design, self.terminal_r), show(design, terminal_r)));
        }
        let (p, h) = self.matrices()?;
        Ok(DualMode { p, h, penalty, policy })
    }

    /// `P` and `H` as matrices, checked: `P` a finite `2N x 2N` matrix,
    /// symmetric to rounding (the SDP's `P` is, to 5e-18 of its
    /// largest entry on the UR5; checked to 1e-12) and positive definite, `H` a finite
    /// `N x 2N` one.
    fn matrices(&self) -> Result<(DMatrix<f64>, DMatrix<f64>), ScenarioError> {
        let n2 = 2 * self.joints;
        let symmetric = |p: &DMatrix<f64>| (p - p.transpose()).amax() <= 1e-12 * p.amax();
        let p = matrix(&self.p, n2)
            .filter(|p| p.nrows() == n2 && p.iter().all(|x| x.is_finite()) && symmetric(p))
            .filter(|p| p.clone().cholesky().is_some())
            .ok_or_else(|| {
                ScenarioError::invalid(
                    "terminal_set.p",
                    format!("{} rows", self.p.len()),
                    format!("must be a symmetric positive definite {n2} x {n2} matrix"),
                )
            })?;
        let h = matrix(&self.h, n2)
            .filter(|h| h.nrows() == self.joints && h.iter().all(|x| x.is_finite()))
            .ok_or_else(|| {
                ScenarioError::invalid(
                    "terminal_set.h",
                    format!("{} rows", self.h.len()),
                    format!("must be a finite {} x {n2} matrix", self.joints),
                )
            })?;
        Ok((p, h))
    }

    /// The set as JSON text (every number written so that it reads back to
    /// the same bits).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a terminal set is plain data")
    }

    /// A set from JSON text written by [`TerminalSet::to_json`]; `source`
    /// names it in errors.
    ///
    /// # Errors
    /// [`ScenarioError::Parse`] for malformed text, unknown keys or another
    /// format; [`ScenarioError::Invalid`] for matrices of the wrong size,
    /// non-finite values or a `P` that is not symmetric positive definite.
    pub fn from_json(text: &str, source: &str) -> Result<Self, ScenarioError> {
        let parse = |cause: SyntaxError| ScenarioError::parse(FieldPath::root(), cause).in_source(source);
        let set: Self = serde_json::from_str(text).map_err(|e| parse(e.into()))?;
        if set.format != TERMINAL_SET_FORMAT {
            return Err(parse(SyntaxError::Format { found: set.format, expected: TERMINAL_SET_FORMAT }));
        }
        set.matrices().map_err(|e| e.in_source(source))?;
        Ok(set)
    }
}
