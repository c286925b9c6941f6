//! Evaluating a serial chain built from a URDF allocates nothing on the
//! heap (M, C, G, C q' + G, RNEA, forward dynamics and the tip kinematics of
//! the Panda), and neither does a CES-MPC step on the UR5; counted by a
//! counting global allocator.

use cesmpc_blas as _;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::hint::black_box;
use std::path::PathBuf;

use cesmpc_model::{Dynamics, Kinematics, SerialChain, Vector};

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

#[allow(unsafe_code, reason = "a global allocator is an unsafe trait; this one only counts and forwards")]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn evaluations_allocate_nothing() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/panda.urdf");
    let chain = cesmpc_urdf::read_chain(&path, "panda_link0", "panda_hand_tcp").unwrap();
    let model = SerialChain::<7>::new(&chain.description).unwrap();
    let before = ALLOCATIONS.with(Cell::get);
    for k in 0..100 {
        let q = Vector::<7>::repeat(0.01 * k as f64);
        let qd = Vector::<7>::repeat(0.3);
        black_box(model.mass_matrix(&q));
        black_box(model.coriolis_matrix(&q, &qd));
        black_box(model.gravity(&q));
        black_box(model.bias_torque(&q, &qd));
        black_box(model.rnea(&q, &qd, &qd));
        black_box(model.forward_dynamics(&q, &qd, &qd).unwrap());
        black_box((model.position(&q), model.jacobian(&q), model.jacobian_dot_qd(&q, &qd)));
    }
    assert_eq!(ALLOCATIONS.with(Cell::get) - before, 0);
}

/// A CES-MPC step on the UR5 (Z = 10, 60 torque variables) allocates
/// nothing once the controller is built.
#[test]
fn a_ur5_control_step_allocates_nothing() {
    use cesmpc_contour::{SpatialPath, Timing, Trajectory};
    use cesmpc_control::{Controller, IkSettings, JointState, Reference};
    use cesmpc_mpc::{MpcProblem, PredictiveController, SolverSettings, Weights};
    use nalgebra::Vector3;

    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/ur5_robot.urdf");
    let chain = cesmpc_urdf::read_chain(&path, "world", "tool0").unwrap();
    let model = SerialChain::<6>::new(&chain.description).unwrap();
    let guess = Vector::<6>::from([0.0, -1.2, 1.6, -0.4, 1.57, 0.0]);
    let start = model.position(&guess);
    let circle = SpatialPath::circle(start - Vector3::z() * 0.1, Vector3::x(), 0.1, Vector3::z()).unwrap();
    let trajectory = Trajectory { path: circle, timing: Timing::Cruise { ramp: 0.5, rate: 0.5 } };
    let reference = Reference::from_task_space(&trajectory, &model, &IkSettings::new(guess), 0.002, 400).unwrap();
    let weights = Weights {
        q1: Vector::repeat(10.0),
        q2: Vector::zeros(),
        r: Vector::repeat(1e-8),
        rate: Vector::zeros(),
        terminal: None,
    };
    let limits = Vector::<6>::from_column_slice(&chain.torque_limits);
    let problem = MpcProblem::new(0.002, limits, weights);
    let mut c = PredictiveController::new("ces-mpc", model, problem, SolverSettings::default()).unwrap();
    let window_len = Controller::<6, 3>::window_len(&c);
    let before = ALLOCATIONS.with(Cell::get);
    for k in 0..300 {
        let r = reference.at(k);
        let state = JointState { q: r.q + Vector::<6>::repeat(0.01), qd: r.qd };
        black_box(c.step(k, &state, &reference.window(k, window_len)).unwrap());
    }
    assert_eq!(ALLOCATIONS.with(Cell::get) - before, 0);
}
