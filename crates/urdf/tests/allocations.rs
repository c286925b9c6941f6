//! Evaluating a serial chain built from a URDF allocates nothing on the
//! heap: M, C, G, C q' + G, RNEA, forward dynamics and the tip kinematics of
//! the Panda, counted by a counting global allocator.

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
