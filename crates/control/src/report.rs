/// How the QP of a step ended, and which answer gave the torque.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpStatus {
    /// Solved to the solver's tolerance: the torque is the optimum's.
    Optimal,
    /// Out of iterations (a solve's cap or the step's budget), with no
    /// certified answer at hand: the torque is the best iterate made
    /// feasible (within the torque limits, and where the arm has position
    /// and speed limits, its one-step prediction within them as far as the
    /// torques allow).
    MaxIterations,
    /// The solver failed (numerical breakdown); the torque is the fallback.
    Failed,
    /// Out of iterations inside the terminal set: the torque is the dual
    /// mode's local law, which keeps the state in the set.
    LocalLaw,
    /// Out of iterations: the torque is the next one of the last plan that
    /// was solved to optimality within every limit (and the terminal
    /// constraint), shifted by the steps since.
    ShiftedPlan,
    /// Out of iterations outside the terminal set, with no certified plan:
    /// the torque is the dual mode's local law, its joint acceleration
    /// clamped so that the next state keeps the position and speed limits,
    /// within the torque limits (a stabilising law with a one-step limit
    /// guarantee, where the iterate has none).
    ClampedLaw,
}

impl QpStatus {
    /// Numeric code for logs: 0 optimal, 1 out of iterations (the iterate
    /// made feasible), 2 failed, 3 out of iterations (the local law), 4 out
    /// of iterations (the shifted plan), 5 out of iterations (the local law
    /// outside the terminal set, clamped to the limits).
    pub fn code(self) -> f64 {
        match self {
            QpStatus::Optimal => 0.0,
            QpStatus::MaxIterations => 1.0,
            QpStatus::Failed => 2.0,
            QpStatus::LocalLaw => 3.0,
            QpStatus::ShiftedPlan => 4.0,
            QpStatus::ClampedLaw => 5.0,
        }
    }

    /// Whether the torque is not the QP's optimum (every status but
    /// `Optimal`): a step that the metrics count as a fallback.
    pub fn is_fallback(self) -> bool {
        self != QpStatus::Optimal
    }
}

/// The QP solved in one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct QpReport {
    /// How the solve ended.
    pub status: QpStatus,
    /// Iterations: working-set changes (active-set methods) or
    /// interior-point iterations (Clarabel).
    pub iterations: usize,
    /// Torques of the whole planned sequence on a limit.
    pub active_bounds: usize,
}

/// Which law of the dual mode (paper section 3.3) produced the torque.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// The local law inside the terminal set `Ω`.
    LocalLaw,
    /// The MPC with the terminal constraint.
    Mpc,
}

/// The dual mode's state at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DualModeReport {
    /// The law that produced the torque.
    pub mode: Mode,
    /// `δᵀPδ` at the sample (`<= 1`: inside `Ω`).
    pub terminal_value: f64,
    /// Relaxation `ξ` of the terminal constraint (0 when it holds, and on a
    /// local-law step).
    pub relaxation: f64,
}

/// What a controller reports of one step besides the torque. Each part is
/// `None` when it does not apply to the step or the controller.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepReport {
    /// The QP of the step; `None` when no QP was solved (e.g. the local law).
    pub qp: Option<QpReport>,
    /// Wall time of the step's numerical work (QP build and solve, or the
    /// local law), s.
    pub solve_time: Option<f64>,
    /// Norm of the synchronisation error `ε` of eq. (11), rad.
    pub sync_error: Option<f64>,
    /// The dual mode's state.
    pub dual_mode: Option<DualModeReport>,
    /// What the guard ([`crate::Guarded`]) did at this step.
    pub faults: Option<FaultReport>,
}

/// A measured state the guard did not pass on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeasurementFault {
    /// A NaN or infinite entry.
    NonFinite,
    /// The position of the previous reading again while the arm moved.
    Stale,
    /// A position too far from the prediction.
    Jump,
}

/// Why the guard did not use the controller's torque.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fallback {
    /// The controller returned an error.
    ControllerError,
    /// The controller returned a NaN or infinite torque.
    NonFiniteTorque,
    /// No usable state yet (a non-finite first reading).
    NoState,
}

impl MeasurementFault {
    /// Numeric code for logs: 1 non-finite, 2 stale, 3 jump (0: none).
    pub fn code(self) -> f64 {
        match self {
            MeasurementFault::NonFinite => 1.0,
            MeasurementFault::Stale => 2.0,
            MeasurementFault::Jump => 3.0,
        }
    }
}

impl Fallback {
    /// Numeric code for logs: 1 controller error, 2 non-finite torque, 3 no
    /// state (0: none).
    pub fn code(self) -> f64 {
        match self {
            Fallback::ControllerError => 1.0,
            Fallback::NonFiniteTorque => 2.0,
            Fallback::NoState => 3.0,
        }
    }
}

/// Steps with each kind of guard action since the start of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FaultCounts {
    /// Readings replaced by the prediction.
    pub measurement: u32,
    /// Steps whose torque is not the controller's (backup law or held).
    pub fallback: u32,
    /// Steps whose torque was clamped to the limits.
    pub clamped: u32,
}

/// The guard's account of one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FaultReport {
    /// The fault of this step's reading, if any.
    pub measurement: Option<MeasurementFault>,
    /// Why the controller's torque was not used, if it was not.
    pub fallback: Option<Fallback>,
    /// Whether the last torque was held (no backup law, or it failed too);
    /// otherwise a fallback step's torque is the backup law's.
    pub held: bool,
    /// Whether this step's torque was clamped to the limits.
    pub clamped: bool,
    /// Counts up to and including this step.
    pub counts: FaultCounts,
}

/// Which parts of [`StepReport`] a controller fills: fixed per controller,
/// so that a log has the same columns on every row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ReportFields {
    /// `qp` and `solve_time`.
    pub qp: bool,
    /// `sync_error`.
    pub sync_error: bool,
    /// `dual_mode`.
    pub dual_mode: bool,
    /// `faults` (a guarded controller).
    pub faults: bool,
}

impl ReportFields {
    /// A controller that reports nothing but its torque.
    pub const NONE: Self = Self { qp: false, sync_error: false, dual_mode: false, faults: false };
}

impl Mode {
    /// Numeric code for logs: 0 MPC, 1 local law.
    pub fn code(self) -> f64 {
        match self {
            Mode::Mpc => 0.0,
            Mode::LocalLaw => 1.0,
        }
    }
}

/// Columns of the QP part of a step report.
const QP_COLUMNS: [&str; 4] = [QP_STATUS_COLUMN, "qp_iterations [-]", "active_bounds [-]", "qp_time [us]"];
/// The column of [`QpStatus::code`].
const QP_STATUS_COLUMN: &str = "qp_status [0 optimal, 1 out of iterations: iterate, 2 failed, 3 out of iterations: local law, 4 out of iterations: shifted plan, 5 out of iterations: clamped local law]";
/// Column of the synchronisation error.
const SYNC_COLUMN: &str = "sync_error_norm [rad]";
/// Columns of the dual-mode part of a step report.
const DUAL_COLUMNS: [&str; 3] =
    ["mode [0 mpc, 1 local law]", "terminal_value [delta'P delta]", "terminal_relaxation [-]"];
/// Columns of the guard's part of a step report.
const FAULT_COLUMNS: [&str; 4] = [
    "measurement_fault [0 none, 1 non-finite, 2 stale, 3 jump]",
    "torque_fallback [0 none, 1 controller error, 2 non-finite torque, 3 no state]",
    "torque_held [0/1]",
    "torque_clamped [0/1]",
];

impl ReportFields {
    /// The columns (name, then unit or codes in brackets) of the step
    /// reports of a controller that fills these fields, in log order: QP
    /// status, iterations, active bounds, solve time; synchronisation error;
    /// mode, `δᵀPδ`, relaxation; the guard's measurement fault, fallback,
    /// hold and clamp. The one schema of a step report, which the CSV log
    /// and the Python package use; [`StepReport::write_values`] gives the
    /// values.
    pub fn columns(self) -> Vec<&'static str> {
        let mut names = Vec::new();
        if self.qp {
            names.extend(QP_COLUMNS);
        }
        if self.sync_error {
            names.push(SYNC_COLUMN);
        }
        if self.dual_mode {
            names.extend(DUAL_COLUMNS);
        }
        if self.faults {
            names.extend(FAULT_COLUMNS);
        }
        names
    }
}

impl StepReport {
    /// Appends the values of `fields.columns()` for this step to `out`. A
    /// step without a QP (the dual mode's local law) writes status,
    /// iterations and active bounds as 0 and its local-law time as the solve
    /// time (µs); a part this step left out is NaN.
    pub fn write_values(&self, fields: ReportFields, out: &mut Vec<f64>) {
        if fields.qp {
            let (status, iterations, active) =
                self.qp.map_or((0.0, 0.0, 0.0), |qp| (qp.status.code(), qp.iterations as f64, qp.active_bounds as f64));
            out.extend([status, iterations, active, self.solve_time.map_or(f64::NAN, |t| t * 1e6)]);
        }
        if fields.sync_error {
            out.push(self.sync_error.unwrap_or(f64::NAN));
        }
        if fields.dual_mode {
            match self.dual_mode {
                Some(d) => out.extend([d.mode.code(), d.terminal_value, d.relaxation]),
                None => out.extend([f64::NAN; 3]),
            }
        }
        if fields.faults {
            match self.faults {
                Some(f) => out.extend([
                    f.measurement.map_or(0.0, |m| m.code()),
                    f.fallback.map_or(0.0, |b| b.code()),
                    f64::from(u8::from(f.held)),
                    f64::from(u8::from(f.clamped)),
                ]),
                None => out.extend([f64::NAN; 4]),
            }
        }
    }

    /// This step as `(column, value)` pairs of `fields.columns()` (what the
    /// Python package shows of a step).
    pub fn record(&self, fields: ReportFields) -> Vec<(&'static str, f64)> {
        let mut values = Vec::new();
        self.write_values(fields, &mut values);
        fields.columns().into_iter().zip(values).collect()
    }
}
