//! The integration tests of `cesmpc-urdf`, one module per file, in one test
//! binary: one build and one link instead of one per file.

mod energy;
mod errors;
mod fuzz;
mod qp_sets;
mod reference;
mod shapes;
mod task_reference;
mod terminal_set;
mod ur5_closed_loop;
mod ur5_sets;
