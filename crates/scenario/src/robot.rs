//! The robot models that scenarios run.

use cesmpc_model::{Dynamics, Kinematics};

/// A robot model that scenarios can run: dynamics and kinematics, cheap to
/// clone (each controller gets its own copy) and shareable across threads.
pub trait Robot<const N: usize, const D: usize>:
    Dynamics<N> + Kinematics<N, D> + Clone + Send + Sync + 'static
{
}

impl<T, const N: usize, const D: usize> Robot<N, D> for T where
    T: Dynamics<N> + Kinematics<N, D> + Clone + Send + Sync + 'static
{
}
