use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The work that the solves of one control step may still do, shared by
/// every solver a controller owns (clones share one count): a number of
/// iterations and, optionally, a deadline.
///
/// A control step sets it with [`Budget::reset`] (and
/// [`Budget::set_deadline`]); each solver that holds a clone
/// ([`crate::ActiveSet::set_budget`], [`crate::DualActiveSet::set_budget`],
/// [`crate::RowDualActiveSet::set_budget`]) takes one unit per iteration:
/// one working-set change, whether the solve's own, the proposal of one of
/// its warm start's bounds or rows, or the drop of one of them. A solve
/// starts only while some is left ([`Budget::exhausted`]), and checks the
/// deadline between the pieces of its set-up too (the sweeps of an
/// inversion, the columns of a supplied inverse, the members of a
/// factor). When none is left, or the deadline has passed, the solve stops
/// with [`crate::SolveStatus::MaxIterations`] and its iterate projected
/// onto the box, as at its own cap; [`crate::MultiplierSearch`] stops at
/// the first solve that ends so. The deadline is checked at those points
/// only, so a step can overrun it by the longest piece of work between two
/// checks. [`Budget::unlimited`] (the default) costs nothing and never runs
/// out.
///
/// ```
/// use cesmpc_qp::Budget;
///
/// let budget = Budget::limited();
/// let solver_side = budget.clone();
/// budget.reset(2);
/// assert!(solver_side.take() && solver_side.take() && !solver_side.take());
/// assert_eq!(budget.left(), Some(0));
/// assert!(Budget::unlimited().take());
/// ```
#[derive(Debug, Clone, Default)]
pub struct Budget(Option<Arc<Shared>>);

#[derive(Debug)]
struct Shared {
    left: AtomicUsize,
    /// The deadline, ns after `origin` (`u64::MAX`: none).
    deadline: AtomicU64,
    origin: Instant,
}

impl Shared {
    fn past_deadline(&self) -> bool {
        let deadline = self.deadline.load(Ordering::Relaxed);
        deadline != u64::MAX && self.origin.elapsed().as_nanos() > u128::from(deadline)
    }
}

impl Budget {
    /// No bound: [`Budget::take`] always succeeds.
    pub fn unlimited() -> Self {
        Self(None)
    }

    /// A bound shared by its clones, empty until [`Budget::reset`].
    pub fn limited() -> Self {
        Self(Some(Arc::new(Shared {
            left: AtomicUsize::new(0),
            deadline: AtomicU64::new(u64::MAX),
            origin: Instant::now(),
        })))
    }

    /// Sets the iterations left to `iterations` and clears the deadline (no
    /// effect when unlimited).
    pub fn reset(&self, iterations: usize) {
        if let Some(shared) = &self.0 {
            shared.left.store(iterations, Ordering::Relaxed);
            shared.deadline.store(u64::MAX, Ordering::Relaxed);
        }
    }

    /// Ends the budget `after` from now, whatever iterations are left (no
    /// effect when unlimited).
    pub fn set_deadline(&self, after: Duration) {
        if let Some(shared) = &self.0 {
            let at = (shared.origin.elapsed() + after).as_nanos();
            shared.deadline.store(u64::try_from(at).unwrap_or(u64::MAX - 1), Ordering::Relaxed);
        }
    }

    /// Takes one iteration; `false` when none is left or the deadline has
    /// passed (which empties the budget).
    pub fn take(&self) -> bool {
        match &self.0 {
            None => true,
            Some(shared) => {
                // One owner thread at a time steps a controller: a load and
                // a store, not a read-modify-write, keep the iteration cheap.
                let n = shared.left.load(Ordering::Relaxed);
                if n == 0 {
                    return false;
                }
                if shared.past_deadline() {
                    shared.left.store(0, Ordering::Relaxed);
                    return false;
                }
                shared.left.store(n - 1, Ordering::Relaxed);
                true
            }
        }
    }

    /// The iterations left, `None` when unlimited.
    pub fn left(&self) -> Option<usize> {
        self.0.as_ref().map(|shared| shared.left.load(Ordering::Relaxed))
    }

    /// Whether the time to the deadline is more than `cost` (always without
    /// a deadline); past the deadline the budget empties. What a caller
    /// checks before work that no check interrupts (building a QP).
    pub fn affords(&self, cost: Duration) -> bool {
        let Some(shared) = &self.0 else { return true };
        let deadline = shared.deadline.load(Ordering::Relaxed);
        if deadline == u64::MAX {
            return true;
        }
        let now = shared.origin.elapsed().as_nanos();
        if now > u128::from(deadline) {
            shared.left.store(0, Ordering::Relaxed);
            return false;
        }
        u128::from(deadline) - now > cost.as_nanos()
    }

    /// Whether a deadline is set.
    pub fn has_deadline(&self) -> bool {
        self.0.as_ref().is_some_and(|shared| shared.deadline.load(Ordering::Relaxed) != u64::MAX)
    }

    /// Whether nothing is left: no iteration, or the deadline has passed
    /// (which empties the budget). What a solver checks before it starts,
    /// since a solve that needs no iteration still costs its factorisation.
    pub fn exhausted(&self) -> bool {
        self.left() == Some(0) || self.past_deadline()
    }

    /// Whether the deadline has passed (which empties the budget): what a
    /// solver checks between the pieces of work that take no iteration (the
    /// sweeps of an inversion, the proposals of a warm start).
    pub fn past_deadline(&self) -> bool {
        match &self.0 {
            Some(shared) if shared.past_deadline() => {
                shared.left.store(0, Ordering::Relaxed);
                true
            }
            _ => false,
        }
    }
}
