//! The C ABI called as C calls it: a controller handle stepped in the
//! project's closed loop gives the Rust controller's torques bit for bit,
//! and every error path returns its status and message without a panic.

use std::ffi::{CStr, CString, c_char};
use std::path::PathBuf;
use std::ptr::{null, null_mut};

use cesmpc::*;
use cesmpc_control::{Controller, ControllerError, JointState, ReferenceWindow, Step, StepReport};
use cesmpc_scenario::{Robot, Scenario, Setup, SetupVisitor};

fn scenario(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name)
}

fn c(text: &str) -> CString {
    CString::new(text).unwrap()
}

fn last_error() -> String {
    // SAFETY: the library's thread-local message, read before the next call.
    unsafe { CStr::from_ptr(cesmpc_last_error()) }.to_string_lossy().into_owned()
}

fn from_scenario(path: &std::path::Path, name: &str) -> Result<*mut CesmpcController, (CesmpcStatus, String)> {
    let (path, name) = (c(&path.display().to_string()), c(name));
    let mut handle = null_mut();
    // SAFETY: NUL-terminated strings and a valid out pointer.
    match unsafe { cesmpc_controller_from_scenario(path.as_ptr(), name.as_ptr(), &mut handle) } {
        CesmpcStatus::Ok => Ok(handle),
        status => Err((status, last_error())),
    }
}

/// How a [`ViaC`] hands the reference to the C step.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Feed {
    /// The simulator's window copied into C arrays.
    Copied,
    /// No window: the handle's own reference.
    Own,
    /// Streamed through a `CesmpcWindowBuffer`: the whole first window,
    /// then one sample (the newest) per step.
    Streamed,
}

/// A C handle as a Rust controller: every step goes through
/// `cesmpc_controller_step`.
struct ViaC {
    handle: *mut CesmpcController,
    feed: Feed,
    buffer: *mut CesmpcWindowBuffer,
    rows: [Vec<f64>; 5],
    report: CesmpcStepReport,
}

impl ViaC {
    fn new(handle: *mut CesmpcController, feed: Feed) -> Self {
        let report = CesmpcStepReport::from(&StepReport::default());
        let mut buffer = null_mut();
        // SAFETY: a live handle and a valid out pointer.
        unsafe {
            let (n, d, rows) = (
                cesmpc_controller_joints(handle),
                cesmpc_controller_task_dimension(handle),
                cesmpc_controller_window_len(handle),
            );
            assert_eq!(cesmpc_window_buffer_new(n, d, rows, &mut buffer), CesmpcStatus::Ok);
        }
        Self { handle, feed, buffer, rows: Default::default(), report }
    }
}

// SAFETY: the handle is owned by this value and stepped by one thread at a
// time (the library's rule for a handle).
unsafe impl Send for ViaC {}

impl Drop for ViaC {
    fn drop(&mut self) {
        // SAFETY: made by the library, freed once.
        unsafe {
            cesmpc_controller_free(self.handle);
            cesmpc_window_buffer_free(self.buffer);
        }
    }
}

impl<const N: usize, const D: usize> Controller<N, D> for ViaC {
    fn name(&self) -> &str {
        // SAFETY: a live handle; the name lives as long.
        unsafe { CStr::from_ptr(cesmpc_controller_name(self.handle)) }.to_str().unwrap()
    }
    fn window_len(&self) -> usize {
        // SAFETY: a live handle.
        unsafe { cesmpc_controller_window_len(self.handle) }
    }
    fn step(
        &mut self,
        k: usize,
        state: &JointState<N>,
        window: &ReferenceWindow<'_, N, D>,
    ) -> Result<Step<N>, ControllerError> {
        for v in &mut self.rows {
            v.clear();
        }
        for s in window.iter() {
            self.rows[0].extend(s.q.iter());
            self.rows[1].extend(s.qd.iter());
            self.rows[2].extend(s.qdd.iter());
            self.rows[3].extend(s.position.iter());
            self.rows[4].extend(s.tangent.iter());
        }
        let [q, qd, qdd, position, tangent] = &self.rows;
        let w = CesmpcWindow {
            rows: window.len(),
            q: q.as_ptr(),
            qd: qd.as_ptr(),
            qdd: qdd.as_ptr(),
            position: position.as_ptr(),
            tangent: tangent.as_ptr(),
            hold_last: window.holds_last(),
        };
        let mut torque = nalgebra::SVector::<f64, N>::zeros();
        let mut streamed = w;
        let window = match self.feed {
            Feed::Copied => &w as *const CesmpcWindow,
            Feed::Own => null(),
            Feed::Streamed => {
                let from = if k == 0 { 0 } else { window.len() - 1 };
                let (n, d) = (N, D);
                for i in from..window.len() {
                    // SAFETY: a live buffer; row i of the copied arrays.
                    let status = unsafe {
                        cesmpc_window_buffer_push(
                            self.buffer,
                            q[i * n..].as_ptr(),
                            qd[i * n..].as_ptr(),
                            qdd[i * n..].as_ptr(),
                            position[i * d..].as_ptr(),
                            tangent[i * d..].as_ptr(),
                        )
                    };
                    assert_eq!(status, CesmpcStatus::Ok);
                }
                // SAFETY: a live buffer and a valid window to write.
                assert_eq!(unsafe { cesmpc_window_buffer_window(self.buffer, &mut streamed) }, CesmpcStatus::Ok);
                &streamed as *const CesmpcWindow
            }
        };
        // SAFETY: arrays of the window's rows, N-value state and torque.
        let status = unsafe {
            cesmpc_controller_step(
                self.handle,
                k,
                state.q.as_ptr(),
                state.qd.as_ptr(),
                window,
                torque.as_mut_ptr(),
                &mut self.report,
            )
        };
        match status {
            CesmpcStatus::Ok => Ok(Step { torque, report: StepReport::default() }),
            _ => Err(ControllerError::Unsupported("the C step failed")),
        }
    }
}

/// A report's values as bits (NaN for a part it does not have), without
/// the wall time.
fn bits(r: &CesmpcStepReport) -> Vec<u64> {
    let codes = [r.qp_status, r.mode, r.measurement_fault, r.fallback, r.held, r.clamped];
    let counts = [r.qp_iterations, r.qp_active_bounds];
    let values = [r.sync_error, r.terminal_value, r.relaxation];
    codes
        .iter()
        .map(|c| *c as u64)
        .chain(counts.iter().map(|c| u64::from(*c)))
        .chain(values.iter().map(|v| v.to_bits()))
        .collect()
}

/// Runs `name` of the setup typed and through the C handle (with and
/// without the window) and compares the commanded torques bit for bit.
struct SameTorques<'a> {
    path: &'a std::path::Path,
    name: &'a str,
}

impl SetupVisitor for SameTorques<'_> {
    type Output = ();
    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) {
        let mut typed = setup.controller(self.name).unwrap().unwrap();
        let rust = setup.run(&mut typed).unwrap();
        for feed in [Feed::Copied, Feed::Own, Feed::Streamed] {
            let mut via_c = ViaC::new(from_scenario(self.path, self.name).unwrap(), feed);
            let run = setup.run(&mut via_c).unwrap();
            assert_eq!(run.log.outcome, rust.log.outcome);
            assert_eq!(run.log.rows.len(), rust.log.rows.len());
            for (a, b) in run.log.rows.iter().zip(&rust.log.rows) {
                assert!(
                    a.tau_command.iter().zip(b.tau_command.iter()).all(|(x, y)| x.to_bits() == y.to_bits()),
                    "{} ({feed:?}) at t = {}: {} != {}",
                    self.name,
                    a.t,
                    a.tau_command,
                    b.tau_command
                );
            }
            let expected = CesmpcStepReport::from(&rust.log.rows.last().unwrap().report);
            assert_eq!(bits(&via_c.report), bits(&expected), "the last step's report");
        }
    }
}

#[test]
fn a_handle_steps_the_rust_controller_bit_for_bit() {
    for (file, name) in
        [("paper-circle.toml", "ces-mpc"), ("paper-circle.toml", "ces-mpc-dual"), ("paper-urdf.toml", "ces-mpc")]
    {
        let path = scenario(file);
        let setup = Scenario::load(&path).unwrap().build().unwrap();
        setup.visit(SameTorques { path: &path, name });
    }
}

#[test]
fn bad_configurations_are_refused_with_a_message() {
    let e = from_scenario(&scenario("no-such.toml"), "ces-mpc").unwrap_err();
    assert_eq!(e.0, CesmpcStatus::InvalidConfiguration);
    assert!(e.1.contains("no-such.toml"), "{}", e.1);
    let e = from_scenario(&scenario("paper-circle.toml"), "nope").unwrap_err();
    assert_eq!(e.0, CesmpcStatus::InvalidConfiguration);
    assert!(e.1.contains("no controller `nope`") && e.1.contains("ces-mpc-dual"), "{}", e.1);

    let mut handle = null_mut();
    let bad = c("torque_limit = 10.0\n[arm]\nmodel = \"two-link\"\nm1 = -1.0\nm2 = 0.25\nl1 = 0.2\nl2 = 0.2\n\
                 g = 9.8\n[controller]\nkind = \"ctc\"\nkp = 1\nkd = 1\n");
    // SAFETY: a NUL-terminated string and a valid out pointer.
    let status = unsafe { cesmpc_controller_from_toml(bad.as_ptr(), null(), &mut handle) };
    assert_eq!(status, CesmpcStatus::InvalidConfiguration, "{}", last_error());
    assert!(last_error().contains("invalid `arm.m1` = -1"), "{}", last_error());
    assert!(handle.is_null());
    let not_toml = c("[arm");
    // SAFETY: as above.
    let status = unsafe { cesmpc_controller_from_toml(not_toml.as_ptr(), null(), &mut handle) };
    assert_eq!(status, CesmpcStatus::InvalidConfiguration);
    assert!(last_error().contains("recipe"), "{}", last_error());
    // SAFETY: null arguments are refused, not read.
    assert_eq!(unsafe { cesmpc_controller_from_toml(null(), null(), &mut handle) }, CesmpcStatus::InvalidArgument);
    assert_eq!(
        unsafe { cesmpc_controller_from_toml(not_toml.as_ptr(), null(), null_mut()) },
        CesmpcStatus::InvalidArgument
    );
    let urdf = scenario("robots/ur5_robot.urdf").display().to_string();
    let (urdf, base, tip, table) = (c(&urdf), c("world"), c("no_such_link"), c("kind = \"ctc\"\nkp = 100\nkd = 20"));
    // SAFETY: NUL-terminated strings and a valid out pointer.
    let status = unsafe {
        cesmpc_controller_from_urdf(urdf.as_ptr(), base.as_ptr(), tip.as_ptr(), table.as_ptr(), null(), &mut handle)
    };
    assert_eq!(status, CesmpcStatus::InvalidConfiguration);
    assert!(last_error().contains("no_such_link"), "{}", last_error());
}

#[test]
fn bad_step_input_is_refused_and_writes_no_torque() {
    let ur5 = scenario("robots/ur5_robot.urdf").display().to_string();
    let (urdf, base, tip, table) = (c(&ur5), c("world"), c("tool0"), c("kind = \"ctc\"\nkp = 100\nkd = 20"));
    let mut handle = null_mut();
    // SAFETY: NUL-terminated strings and a valid out pointer.
    let status = unsafe {
        cesmpc_controller_from_urdf(urdf.as_ptr(), base.as_ptr(), tip.as_ptr(), table.as_ptr(), null(), &mut handle)
    };
    assert_eq!(status, CesmpcStatus::Ok, "{}", last_error());
    // SAFETY: a live handle.
    let (n, d) = unsafe { (cesmpc_controller_joints(handle), cesmpc_controller_task_dimension(handle)) };
    assert_eq!((n, d), (6, 3));
    assert_eq!(unsafe { cesmpc_controller_samples(handle) }, 0, "no reference of its own");
    let (q, qd) = ([0.1; 6], [0.0; 6]);
    let mut torque = [7.0; 6];
    let step = |q: &[f64; 6], window: *const CesmpcWindow, torque: &mut [f64; 6]| {
        // SAFETY: 6-value arrays for a 6-joint handle; window null or valid.
        unsafe { cesmpc_controller_step(handle, 0, q.as_ptr(), qd.as_ptr(), window, torque.as_mut_ptr(), null_mut()) }
    };
    assert_eq!(step(&q, null(), &mut torque), CesmpcStatus::InvalidInput, "no window, no reference");
    assert!(last_error().contains("window"), "{}", last_error());
    let (position, tangent) = ([0.4, 0.1, 0.3], [1.0, 0.0, 0.0]);
    let window = CesmpcWindow {
        rows: 1,
        q: q.as_ptr(),
        qd: qd.as_ptr(),
        qdd: qd.as_ptr(),
        position: position.as_ptr(),
        tangent: tangent.as_ptr(),
        hold_last: false,
    };
    assert_eq!(step(&q, &window, &mut torque), CesmpcStatus::Ok, "{}", last_error());
    assert!(torque.iter().all(|t| t.is_finite() && t.to_bits() != 7.0_f64.to_bits()));
    let written = torque;
    let mut nan = q;
    nan[2] = f64::NAN;
    assert_eq!(step(&nan, &window, &mut torque), CesmpcStatus::InvalidInput);
    assert_eq!(torque.map(f64::to_bits), written.map(f64::to_bits), "a refused step writes no torque");
    let empty = CesmpcWindow { rows: 0, ..window };
    assert_eq!(step(&q, &empty, &mut torque), CesmpcStatus::InvalidInput);
    let no_tangent = CesmpcWindow { tangent: null(), ..window };
    assert_eq!(step(&q, &no_tangent, &mut torque), CesmpcStatus::InvalidArgument);
    assert!(last_error().contains("window.tangent"), "{}", last_error());
    // SAFETY: null pointers are refused, not read.
    unsafe {
        assert_eq!(
            cesmpc_controller_step(null_mut(), 0, q.as_ptr(), qd.as_ptr(), &window, torque.as_mut_ptr(), null_mut()),
            CesmpcStatus::InvalidArgument
        );
        assert_eq!(
            cesmpc_controller_step(handle, 0, null(), qd.as_ptr(), &window, torque.as_mut_ptr(), null_mut()),
            CesmpcStatus::InvalidArgument
        );
        assert_eq!(
            cesmpc_controller_step(handle, 0, q.as_ptr(), qd.as_ptr(), &window, null_mut(), null_mut()),
            CesmpcStatus::InvalidArgument
        );
        assert_eq!(cesmpc_controller_joints(null()), 0);
        let mut buffer = null_mut();
        assert_eq!(cesmpc_window_buffer_new(6, 3, 0, &mut buffer), CesmpcStatus::InvalidArgument);
        assert_eq!(cesmpc_window_buffer_new(6, 3, 2, &mut buffer), CesmpcStatus::Ok);
        let mut w = window;
        assert_eq!(cesmpc_window_buffer_window(buffer, &mut w), CesmpcStatus::InvalidInput, "empty");
        let (z, p, t) = (qd.as_ptr(), position.as_ptr(), tangent.as_ptr());
        assert_eq!(cesmpc_window_buffer_push(buffer, nan.as_ptr(), z, z, p, t), CesmpcStatus::InvalidInput);
        assert_eq!(cesmpc_window_buffer_push(buffer, q.as_ptr(), z, z, p, null()), CesmpcStatus::InvalidArgument);
        for _ in 0..3 {
            assert_eq!(cesmpc_window_buffer_push(buffer, q.as_ptr(), z, z, p, t), CesmpcStatus::Ok);
        }
        assert_eq!(cesmpc_window_buffer_len(buffer), 2, "at most its rows");
        assert_eq!(cesmpc_window_buffer_window(buffer, &mut w), CesmpcStatus::Ok);
        assert_eq!(w.rows, 2);
        cesmpc_window_buffer_free(buffer);
        cesmpc_controller_free(handle);
        cesmpc_controller_free(null_mut());
    }
}

#[test]
fn a_panic_is_caught_and_reported() {
    assert_eq!(cesmpc_test_panic(), CesmpcStatus::Panic);
    assert!(last_error().contains("cesmpc_test_panic was called"), "{}", last_error());
    // SAFETY: a static NUL-terminated string.
    let version = unsafe { CStr::from_ptr(cesmpc_version()) }.to_str().unwrap();
    assert_eq!(version, env!("CARGO_PKG_VERSION"));
    let _: *const c_char = cesmpc_last_error();
}

/// The loop a C program writes with a scenario's plant and controller
/// (measure, step without a window, apply) gives the torques of the
/// project's own run of that controller, bit for bit.
struct SameRun<'a> {
    name: &'a str,
    torques: Vec<Vec<f64>>,
}

impl SetupVisitor for SameRun<'_> {
    type Output = ();
    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) {
        let mut typed = setup.controller(self.name).unwrap().unwrap();
        let rust = setup.run(&mut typed).unwrap();
        assert_eq!(rust.log.rows.len(), self.torques.len(), "{}", self.name);
        for (row, c) in rust.log.rows.iter().zip(&self.torques) {
            let same = row.tau_command.iter().zip(c).all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "{} at t = {}: {} != {c:?}", self.name, row.t, row.tau_command);
        }
    }
}

#[test]
fn a_c_loop_on_the_scenario_plant_is_the_projects_run() {
    // The last: measurement noise and a mismatched plant. (A scenario's
    // `[[fault]]` entries are the simulator's, not the plant's: a loop on
    // the plant runs without them.)
    let cases = [
        ("paper-circle.toml", "ces-mpc-dual"),
        ("paper-urdf.toml", "ces-mpc"),
        ("lemniscate-mismatch.toml", "ces-mpc"),
    ];
    for (file, name) in cases {
        let path = scenario(file);
        let (c_path, c_name) = (c(&path.display().to_string()), c(name));
        let (mut s, mut plant, mut controller) = (null_mut(), null_mut(), null_mut());
        // SAFETY: NUL-terminated strings, valid out pointers, live handles.
        unsafe {
            assert_eq!(cesmpc_scenario_load(c_path.as_ptr(), &mut s), CesmpcStatus::Ok, "{}", last_error());
            assert_eq!(cesmpc_scenario_plant(s, &mut plant), CesmpcStatus::Ok, "{}", last_error());
            assert_eq!(cesmpc_scenario_controller(s, c_name.as_ptr(), &mut controller), CesmpcStatus::Ok);
            assert_eq!(cesmpc_plant_joints(plant), cesmpc_controller_joints(controller));
        }
        // SAFETY: a live handle.
        let (steps, n) = unsafe { (cesmpc_scenario_steps(s), cesmpc_plant_joints(plant)) };
        let (mut q, mut qd, mut torque, mut applied) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut torques = Vec::with_capacity(steps);
        for k in 0..steps {
            // SAFETY: live handles, n-value arrays.
            unsafe {
                assert_eq!(cesmpc_plant_measure(plant, q.as_mut_ptr(), qd.as_mut_ptr()), CesmpcStatus::Ok);
                let status = cesmpc_controller_step(
                    controller,
                    k,
                    q.as_ptr(),
                    qd.as_ptr(),
                    null(),
                    torque.as_mut_ptr(),
                    null_mut(),
                );
                assert_eq!(status, CesmpcStatus::Ok, "{name} step {k}: {}", last_error());
                assert_eq!(cesmpc_plant_step(plant, torque.as_ptr(), applied.as_mut_ptr()), CesmpcStatus::Ok);
            }
            torques.push(torque.clone());
        }
        let nan = vec![f64::NAN; n];
        // SAFETY: live handles, n-value arrays; then freed once.
        unsafe {
            assert_eq!(cesmpc_plant_step(plant, nan.as_ptr(), null_mut()), CesmpcStatus::InvalidInput);
            assert!(last_error().contains("finite"), "{}", last_error());
            assert_eq!(cesmpc_plant_state(plant, q.as_mut_ptr(), null_mut()), CesmpcStatus::InvalidArgument);
            cesmpc_controller_free(controller);
            cesmpc_plant_free(plant);
            cesmpc_scenario_free(s);
        }
        Scenario::load(&path).unwrap().build().unwrap().visit(SameRun { name, torques });
    }
}

/// A recipe with a `guard` table runs its controller in the guard: a NaN
/// reading is replaced (and reported) instead of refusing the step.
#[test]
fn a_guarded_recipe_replaces_a_bad_reading() {
    let arm = "torque_limit = [10.0, 1.0]\n[arm]\nmodel = \"two-link\"\nm1 = 1.0\nm2 = 0.25\nl1 = 0.2\nl2 = 0.2\n\
               g = 9.8\n[controller]\nkind = \"ctc\"\nkp = 100\nkd = 20\n";
    let (q, qd, zero) = ([0.5, 1.0], [0.0, 0.0], [0.0, 0.0]);
    let (position, tangent) = ([0.2, 0.3], [1.0, 0.0]);
    let window = CesmpcWindow {
        rows: 1,
        q: q.as_ptr(),
        qd: zero.as_ptr(),
        qdd: zero.as_ptr(),
        position: position.as_ptr(),
        tangent: tangent.as_ptr(),
        hold_last: false,
    };
    let nan = [f64::NAN, 1.0];
    for (guard, expected) in [("", CesmpcStatus::InvalidInput), ("[guard]\nbackup = \"hold\"\n", CesmpcStatus::Ok)] {
        let recipe = c(&format!("{arm}{guard}"));
        let mut handle = null_mut();
        let mut report = CesmpcStepReport::from(&StepReport::default());
        let mut torque = [0.0; 2];
        // SAFETY: a NUL-terminated recipe, a live handle, 2-value arrays.
        unsafe {
            assert_eq!(
                cesmpc_controller_from_toml(recipe.as_ptr(), null(), &mut handle),
                CesmpcStatus::Ok,
                "{}",
                last_error()
            );
            let step = |k, q: &[f64; 2], torque: &mut [f64; 2], report: &mut CesmpcStepReport| {
                cesmpc_controller_step(handle, k, q.as_ptr(), qd.as_ptr(), &window, torque.as_mut_ptr(), report)
            };
            assert_eq!(step(0, &q, &mut torque, &mut report), CesmpcStatus::Ok);
            assert_eq!(step(1, &nan, &mut torque, &mut report), expected, "guard `{guard}`: {}", last_error());
            cesmpc_controller_free(handle);
        }
        if expected == CesmpcStatus::Ok {
            assert_eq!((report.measurement_fault, report.held), (1, 0), "a non-finite reading, predicted over");
            assert!(torque.iter().all(|t| t.is_finite()));
        }
    }
}
