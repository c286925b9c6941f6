//! The robot models that scenarios run.

use cesmpc_model::{Kinematics, Skeleton, TorqueBounds};

/// A robot model that scenarios can run: dynamics with guaranteed torque
/// bounds (for the terminal set), kinematics, the points a drawing of it
/// joins (for a replay), cheap to clone (each controller gets its own copy) and shareable across threads.
pub trait Robot<const N: usize, const D: usize>:
    TorqueBounds<N> + Kinematics<N, D> + Skeleton<N> + Clone + Send + Sync + 'static
{
}

impl<T, const N: usize, const D: usize> Robot<N, D> for T where
    T: TorqueBounds<N> + Kinematics<N, D> + Skeleton<N> + Clone + Send + Sync + 'static
{
}
