//! Control-step times of URDF arms (criterion). Not run in CI.
//!
//! * `ur5-step/<controller>`: one step of the UR5 (Z = 10: 60 torque
//!   variables) on the states of its own closed-loop run on a circle (the
//!   setting of `scenarios/ur5-circle.toml`), visited in order so that warm
//!   starts are as in closed loop: CES-MPC (single and terminal mode) and the
//!   MPC.
//! * `growth/N=<n>/Z=<z>`: one CES-MPC step (single mode, R = 1e-8) against
//!   the joint count and the horizon: the paper's arm from URDF (N = 2, in
//!   its plane), the UR5's first three joints (N = 3, tip at the wrist), the
//!   UR5 (6) and the Panda (7), each on its own closed-loop states.

use std::hint::black_box;
use std::path::PathBuf;

use cesmpc_blas as _;
use cesmpc_contour::{Path, PlanarPath, SpatialPath, Timing, Trajectory};
use cesmpc_control::{Controller, IkSettings, JointState, Reference};
use cesmpc_lmi::{TerminalDesign, TerminalMethod, terminal_ingredients};
use cesmpc_model::{InPlane, Kinematics, Plane, Plant, PlantSettings, SerialChain, TorqueBounds, Vector};
use cesmpc_mpc::{Backend, DualMode, MpcProblem, PredictiveController, SolverSettings, TerminalPolicy, Weights};
use cesmpc_sim::simulate;
use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, criterion_group, criterion_main};
use nalgebra::{Vector2, Vector3};

const T: f64 = 0.002;
/// Closed-loop steps whose states the benchmarks visit.
const STEPS: usize = 1000;

fn chain<const N: usize>(file: &str, base: &str, tip: &str) -> (cesmpc_model::ChainDescription, Vector<N>) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(file);
    let chain = cesmpc_urdf::read_chain(&path, base, tip).unwrap();
    (chain.description, Vector::<N>::from_column_slice(&chain.torque_limits))
}

/// An arm, its torque limits, the reference of a path and its initial state.
struct Arm<R, const N: usize, const D: usize> {
    model: R,
    limits: Vector<N>,
    reference: Reference<N, D>,
}

fn arm<R, P, const N: usize, const D: usize>(model: R, limits: Vector<N>, path: P, rest: Vector<N>) -> Arm<R, N, D>
where
    R: Kinematics<N, D>,
    P: Path<D>,
{
    let trajectory = Trajectory { path, timing: Timing::Cruise { ramp: 0.5, rate: 0.5 } };
    let reference = Reference::from_task_space(&trajectory, &model, &IkSettings::new(rest), T, STEPS + 100).unwrap();
    Arm { model, limits, reference }
}

/// A circle of `radius` through the tip at `rest`, in the plane with normal x.
fn circle_at<const N: usize>(model: &SerialChain<N>, rest: &Vector<N>, radius: f64) -> SpatialPath {
    let start = Kinematics::<N, 3>::position(model, rest);
    SpatialPath::circle(start - Vector3::z() * radius, Vector3::x(), radius, Vector3::z()).unwrap()
}

fn ur5() -> Arm<SerialChain<6>, 6, 3> {
    let (description, limits) = chain::<6>("ur5_robot.urdf", "world", "tool0");
    let model = SerialChain::<6>::new(&description).unwrap();
    let rest = Vector::<6>::from([0.0, -1.2, 1.6, -0.4, 1.57, 0.0]);
    let path = circle_at(&model, &rest, 0.1);
    arm(model, limits, path, rest)
}

/// The UR5 without its wrist: the first three joints, the tip at the
/// wrist's first joint (the wrist's mass is left out).
fn ur5_arm() -> Arm<SerialChain<3>, 3, 3> {
    let (mut description, limits) = chain::<6>("ur5_robot.urdf", "world", "tool0");
    description.tip = description.joints[3].origin;
    description.joints.truncate(3);
    let model = SerialChain::<3>::new(&description).unwrap();
    let rest = Vector::<3>::from([0.0, -1.2, 1.6]);
    let path = circle_at(&model, &rest, 0.05);
    arm(model, limits.fixed_rows::<3>(0).into_owned(), path, rest)
}

fn panda() -> Arm<SerialChain<7>, 7, 3> {
    let (description, limits) = chain::<7>("panda.urdf", "panda_link0", "panda_hand_tcp");
    let model = SerialChain::<7>::new(&description).unwrap();
    let rest = Vector::<7>::from([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8]);
    let path = circle_at(&model, &rest, 0.1);
    arm(model, limits, path, rest)
}

/// The paper's arm from URDF, followed in its x-z plane.
fn two_link() -> Arm<InPlane<SerialChain<2>>, 2, 2> {
    let (mut description, limits) = chain::<2>("two_link.urdf", "base", "tip");
    description.gravity = Vector3::new(0.0, 0.0, -9.8);
    let plane = Plane::new(Vector3::zeros(), -Vector3::y(), Vector3::x()).unwrap();
    let model = InPlane::new(SerialChain::<2>::new(&description).unwrap(), plane);
    let path = PlanarPath::Circle { center: Vector2::new(0.25, 0.05), radius: 0.1, start_angle: 0.0 };
    arm(model, limits, path, Vector::<2>::from([-0.34, 0.97]))
}

/// A controller factory: the design (with any terminal set) is made once.
fn controller<R, const N: usize, const D: usize>(
    a: &Arm<R, N, D>,
    lambda: f64,
    horizon: usize,
    terminal: bool,
) -> impl Fn() -> PredictiveController<R, N>
where
    R: TorqueBounds<N> + Sync + Kinematics<N, D> + Clone,
{
    controller_on(a, lambda, horizon, terminal, Backend::Auto)
}

/// [`controller`] with the single mode's QP on `backend`.
fn controller_on<R, const N: usize, const D: usize>(
    a: &Arm<R, N, D>,
    lambda: f64,
    horizon: usize,
    terminal: bool,
    backend: Backend,
) -> impl Fn() -> PredictiveController<R, N>
where
    R: TorqueBounds<N> + Sync + Kinematics<N, D> + Clone,
{
    let q1 = Vector::<N>::repeat(10.0);
    let weights = Weights { q1, q2: Vector::zeros(), r: Vector::repeat(1e-8), rate: Vector::zeros(), terminal: None };
    let dual_mode = terminal.then(|| {
        let samples: Vec<_> = a.reference.samples().iter().map(|s| (s.q, s.qd, s.qdd)).collect();
        let design = TerminalDesign {
            period: T,
            q1,
            q2: Vector::zeros(),
            torque_limit: a.limits,
            reference: &samples,
            method: TerminalMethod::MaxVolume,
        };
        let set = terminal_ingredients(&a.model, &design).unwrap();
        DualMode { p: set.p, h: set.h, penalty: 1e4, policy: TerminalPolicy::EveryStep }
    });
    let problem = MpcProblem { lambda, horizon, dual_mode, ..MpcProblem::new(T, a.limits, weights) };
    let settings = SolverSettings { backend, max_iterations: Some(40 * N * horizon), budget: None, deadline: None };
    let model = a.model.clone();
    move || PredictiveController::new("ces-mpc", model.clone(), problem.clone(), settings).unwrap()
}

/// The states of `ctrl`'s closed-loop run from a 0.02 rad error on every joint.
fn closed_loop_states<R, const N: usize, const D: usize>(
    a: &Arm<R, N, D>,
    ctrl: &mut PredictiveController<R, N>,
) -> Vec<JointState<N>>
where
    R: TorqueBounds<N> + Sync + Kinematics<N, D> + Clone,
{
    let settings = PlantSettings::new(T, 4, a.limits);
    let start = a.reference.at(0);
    let mut plant = Plant::new(a.model.clone(), settings, start.q + Vector::<N>::repeat(0.02), start.qd).unwrap();
    let log = simulate(&mut plant, ctrl, &a.reference, STEPS);
    assert_eq!(log.rows.len(), STEPS, "the closed loop stopped");
    log.rows.iter().map(|r| JointState { q: r.q, qd: r.qd }).collect()
}

/// Benchmarks one step per iteration, visiting the closed-loop states in order.
fn bench_sequence<R, const N: usize, const D: usize>(
    group: &mut BenchmarkGroup<'_, WallTime>,
    name: &str,
    a: &Arm<R, N, D>,
    make: impl Fn() -> PredictiveController<R, N>,
) where
    R: TorqueBounds<N> + Sync + Kinematics<N, D> + Clone,
{
    let states = closed_loop_states(a, &mut make());
    let mut ctrl = make();
    let mut k = 0;
    let len = ctrl.window_len();
    group.bench_function(name, |b| {
        b.iter(|| {
            let step = ctrl.step(k, &states[k], &a.reference.window(k, len)).unwrap();
            k = (k + 1) % states.len();
            black_box(step)
        })
    });
}

fn bench_ur5(c: &mut Criterion) {
    let u = ur5();
    let mut group = c.benchmark_group("ur5-step");
    bench_sequence(&mut group, "ces-mpc", &u, controller(&u, 1.0, 10, false));
    bench_sequence(&mut group, "ces-mpc-terminal", &u, controller(&u, 1.0, 10, true));
    bench_sequence(&mut group, "mpc", &u, controller(&u, 0.0, 10, false));
    group.finish();
}

fn growth<R, const N: usize, const D: usize>(c: &mut Criterion, a: &Arm<R, N, D>)
where
    R: TorqueBounds<N> + Sync + Kinematics<N, D> + Clone,
{
    let mut group = c.benchmark_group("growth");
    for z in [5usize, 10, 20, 40] {
        bench_sequence(&mut group, &format!("N={N}/Z={z}"), a, controller(a, 1.0, z, false));
    }
    group.finish();
}

/// The single mode's QP on the primal active set (the default) and on the
/// dual active set with `H⁻¹` written from the Hessian's structure (issue
/// 23), on the same closed-loop states.
fn bench_kronecker(c: &mut Criterion) {
    let (u, p) = (ur5(), panda());
    let mut group = c.benchmark_group("kronecker");
    for (name, backend) in [("active-set", Backend::ActiveSet), ("kronecker-dual", Backend::DualActiveSet)] {
        bench_sequence(&mut group, &format!("ur5-Z10/{name}"), &u, controller_on(&u, 1.0, 10, false, backend));
        bench_sequence(&mut group, &format!("ur5-Z10-terminal/{name}"), &u, controller_on(&u, 1.0, 10, true, backend));
        for z in [10usize, 40] {
            bench_sequence(&mut group, &format!("panda-Z{z}/{name}"), &p, controller_on(&p, 1.0, z, false, backend));
        }
    }
    group.finish();
}

fn bench_growth(c: &mut Criterion) {
    growth(c, &two_link());
    growth(c, &ur5_arm());
    growth(c, &ur5());
    growth(c, &panda());
}

criterion_group!(step, bench_ur5, bench_growth, bench_kronecker);
criterion_main!(step);
