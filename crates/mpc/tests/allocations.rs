//! A control step allocates nothing on the heap after set-up, the first
//! step included: checked with a counting global allocator over 2000
//! closed-loop steps, for the single-mode controller (every exact backend)
//! and the dual mode's local law, with the reference streamed through a
//! `ReferenceBuffer` (its pushes and windows are counted too).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use cesmpc_control::{Controller, Estimated, EstimatorSettings, JointState, Mode, ReferenceBuffer};
use cesmpc_model::{MeasurementNoise, Plant, PlantSettings, Sensors, VelocityReading};
use cesmpc_mpc::{Backend, DualMode, MpcProblem, PredictiveController, TerminalPolicy};
use nalgebra::Vector2;

mod common;
use common::{T, arm, circle_reference, paper_dual_mode, paper_problem, solver};

struct Counting;

thread_local! {
    /// Allocations made by this thread (tests run in parallel threads).
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
    /// The bytes allocated by this thread and not yet freed (wrapping: a
    /// thread may free what another allocated).
    static LIVE: Cell<usize> = const { Cell::new(0) };
}

/// Counts an allocation of `bytes`, in place of `freed` bytes.
fn count(bytes: usize, freed: usize) {
    ALLOCATIONS.with(|c| c.set(c.get() + 1));
    LIVE.with(|c| c.set(c.get().wrapping_add(bytes).wrapping_sub(freed)));
}

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

#[allow(unsafe_code, reason = "a global allocator is an unsafe trait; this one only counts and forwards")]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count(layout.size(), 0);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.with(|c| c.set(c.get().wrapping_sub(layout.size())));
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count(new_size, layout.size());
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Runs the closed loop by hand, streaming the reference through a ring
/// buffer, and returns the allocations counted during the buffer pushes,
/// windows and controller steps.
fn allocations_per_run(dual: Option<TerminalPolicy>, backend: Backend, r: f64, offset: f64) -> (usize, usize) {
    let dual_mode = dual.map(|policy| DualMode { policy, ..paper_dual_mode() });
    let problem = MpcProblem { dual_mode, ..paper_problem(1.0, r) };
    let mut c = PredictiveController::new("ces-mpc", arm(), problem, solver(backend)).unwrap();
    count_run(&mut c, offset, Sensors::default(), None)
}

/// [`allocations_per_run`] for any controller, with the plant's `sensors`
/// and `noise`.
fn count_run<C: Controller<2, 2>>(
    c: &mut C,
    offset: f64,
    sensors: Sensors<2>,
    noise: Option<MeasurementNoise>,
) -> (usize, usize) {
    let reference = circle_reference(2100);
    let plant_settings = PlantSettings { noise, sensors, ..PlantSettings::new(T, 10, Vector2::new(10.0, 1.0)) };
    let start = reference.at(0);
    let mut plant = Plant::new(arm(), plant_settings, start.q + Vector2::new(offset, -offset), start.qd).unwrap();
    let len = c.window_len();
    let mut buffer = ReferenceBuffer::new(len).unwrap();
    for k in 0..len - 1 {
        buffer.push(*reference.at(k)).unwrap();
    }
    let mut counted = 0;
    let mut local = 0;
    for k in 0..2000 {
        let (q, qd) = plant.measure();
        let before = allocations();
        buffer.push(*reference.at(k + len - 1)).unwrap();
        let step = c.step(k, &JointState { q, qd }, &buffer.window().unwrap()).unwrap();
        let after = allocations();
        counted += after - before;
        if step.report.dual_mode.is_some_and(|d| d.mode == Mode::LocalLaw) {
            local += 1;
        }
        plant.step(&step.torque).unwrap();
    }
    (counted, local)
}

#[test]
fn the_counter_sees_allocations() {
    let before = allocations();
    let v = std::hint::black_box(vec![1u8; 16]);
    assert!(allocations() > before && v.len() == 16);
}

#[test]
fn single_mode_step_allocates_nothing() {
    // R = 0 takes the dual active set's structured path (set-up-time K⁻¹).
    for (backend, r) in [(Backend::ActiveSet, 1e-8), (Backend::DualActiveSet, 1e-8), (Backend::DualActiveSet, 0.0)] {
        let (allocations, _) = allocations_per_run(None, backend, r, 0.03);
        assert_eq!(allocations, 0, "{backend:?}, R = {r}: heap allocations in 2000 steps");
    }
}

#[test]
fn dual_mode_local_law_allocates_nothing() {
    let (allocations, local) = allocations_per_run(Some(TerminalPolicy::Switching), Backend::ActiveSet, 1e-8, 0.01);
    assert_eq!(local, 2000, "the run must stay in the local law");
    assert_eq!(allocations, 0, "heap allocations in the local law");
}

/// The terminal mode runs the MPC with the terminal constraint every step
/// (the multiplier search after the single mode's solver): from 0.15 rad
/// off the reference, so that the constraint is active in the first steps,
/// nothing is allocated either, for R = 0 (the closed-form structured
/// dual) and R = 1e-8 (the dual active set and the multiplier search on the
/// Hessian's structure).
#[test]
fn terminal_mode_step_allocates_nothing() {
    for (backend, r) in [(Backend::Auto, 0.0), (Backend::Auto, 1e-8)] {
        let (allocations, local) = allocations_per_run(Some(TerminalPolicy::EveryStep), backend, r, 0.15);
        assert_eq!(local, 0, "the terminal mode never uses the local law here");
        assert_eq!(allocations, 0, "{backend:?}, R = {r}: heap allocations in the terminal mode");
    }
}

/// The deployable configuration: the terminal mode with a torque-rate
/// weight behind the estimator (positions only, one sample of measurement
/// and of actuation delay predicted forward), on quantised, noisy readings.
#[test]
fn estimated_rate_weighted_terminal_mode_allocates_nothing() {
    let dual_mode = Some(DualMode { policy: TerminalPolicy::EveryStep, ..paper_dual_mode() });
    let mut problem = MpcProblem { dual_mode, ..paper_problem(1.0, 1e-8) };
    problem.weights.rate = Vector2::repeat(2e-2);
    let inner = PredictiveController::new("ces-mpc", arm(), problem, solver(Backend::Auto)).unwrap();
    let settings = EstimatorSettings {
        measurement_delay: 1,
        actuation_delay: 1,
        ..EstimatorSettings::new(T, Vector2::new(10.0, 1.0), Vector2::repeat(1e-4))
    };
    let mut c = Estimated::new(inner, arm(), settings).unwrap();
    let sensors = Sensors {
        counts_per_revolution: Some(Vector2::repeat(32768.0)),
        velocity: VelocityReading::Differenced,
        delay: 1,
    };
    let noise = Some(MeasurementNoise { position_std: 5e-5, velocity_std: 0.0, seed: 3 });
    let (allocations, _) = count_run(&mut c, 0.05, sensors, noise);
    assert_eq!(allocations, 0, "heap allocations behind the estimator");
}

/// On the Hessian's structure (`auto` with R > 0, weights equal on every
/// joint) the terminal-mode controller keeps no dense QP: beyond what its
/// `StructuredQp` keeps, less than a quarter of an `m x m` matrix (vectors
/// of length `m`), where the dense path keeps at least six (`K`, `H`, the
/// active set's factor, the terminal QP's shifted Hessian, its `CᵀC` and
/// its factor; `m = 200`).
#[test]
fn the_structured_path_keeps_no_dense_qp() {
    let horizon = 100;
    let square = (2 * horizon) * (2 * horizon) * std::mem::size_of::<f64>();
    let problem = || {
        let dual_mode = Some(DualMode { policy: TerminalPolicy::EveryStep, ..paper_dual_mode() });
        MpcProblem { horizon, dual_mode, ..paper_problem(1.0, 1e-8) }
    };
    // The bytes `build` keeps until its result is dropped.
    fn kept<T>(build: impl FnOnce() -> T) -> usize {
        let before = LIVE.with(Cell::get);
        let value = build();
        let kept = LIVE.with(Cell::get).wrapping_sub(before);
        drop(value);
        kept
    }
    let weights = cesmpc_mpc::Weights { terminal: Some(paper_dual_mode().p), ..problem().weights };
    let parts = kept(|| cesmpc_mpc::StructuredQp::<2>::new(horizon, T, &weights, 100).unwrap());
    let controller =
        |backend| kept(|| PredictiveController::new("ces-mpc", arm(), problem(), solver(backend)).unwrap());
    let structured = controller(Backend::Auto);
    assert!(structured < parts + square / 4, "{structured} bytes, its StructuredQp {parts}, m x m = {square}");
    let dense = controller(Backend::ActiveSet);
    assert!(dense > 6 * square, "the dense path: {dense} bytes, m x m = {square}");
}
