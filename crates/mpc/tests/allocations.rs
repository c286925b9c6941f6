//! A control step allocates nothing on the heap after set-up: checked with a
//! counting global allocator over 2000 closed-loop steps, for the
//! single-mode controller (every exact backend) and the dual mode's local
//! law, with the reference streamed through a `ReferenceBuffer` (its pushes
//! and windows are counted too).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use cesmpc_control::{Controller, JointState, Mode, ReferenceBuffer};
use cesmpc_model::{Plant, PlantSettings, Sensors};
use cesmpc_mpc::{Backend, DualMode, MpcProblem, PredictiveController, TerminalPolicy};
use nalgebra::Vector2;

mod common;
use common::{T, arm, circle_reference, paper_dual_mode, paper_problem, solver};

struct Counting;

thread_local! {
    /// Allocations made by this thread (tests run in parallel threads).
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    ALLOCATIONS.with(|c| c.set(c.get() + 1));
}

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

#[allow(unsafe_code, reason = "a global allocator is an unsafe trait; this one only counts and forwards")]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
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
    let reference = circle_reference(2100);
    let dual_mode = dual.map(|policy| DualMode { policy, ..paper_dual_mode() });
    let problem = MpcProblem { dual_mode, ..paper_problem(1.0, r) };
    let mut c = PredictiveController::new("ces-mpc", arm(), problem, solver(backend)).unwrap();
    let plant_settings = PlantSettings {
        period: T,
        substeps: 10,
        torque_limit: Vector2::new(10.0, 1.0),
        friction: None,
        noise: None,
        sensors: Sensors::default(),
    };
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
        let (q, qd) = plant.state();
        let before = allocations();
        buffer.push(*reference.at(k + len - 1)).unwrap();
        let step = c.step(k, &JointState { q, qd }, &buffer.window().unwrap()).unwrap();
        let after = allocations();
        if k >= 5 {
            counted += after - before;
        }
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
        assert_eq!(allocations, 0, "{backend:?}, R = {r}: heap allocations in 1995 steps");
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
/// nothing is allocated either, for R = 0 (structured dual) and R = 1e-8.
#[test]
fn terminal_mode_step_allocates_nothing() {
    for (backend, r) in [(Backend::Auto, 0.0), (Backend::Auto, 1e-8)] {
        let (allocations, local) = allocations_per_run(Some(TerminalPolicy::EveryStep), backend, r, 0.15);
        assert_eq!(local, 0, "the terminal mode never uses the local law here");
        assert_eq!(allocations, 0, "{backend:?}, R = {r}: heap allocations in the terminal mode");
    }
}
