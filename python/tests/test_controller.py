"""A controller stepped from Python: the same torques as the Rust run bit for
bit, bad input raises, no memory growth over 100 000 steps, and the Python
overhead of a step measured."""

import pathlib
import resource
import time
import tomllib

import numpy as np
import pytest

import cesmpc

ROOT = pathlib.Path(__file__).resolve().parents[2]


def joint_columns(log, fmt, n):
    return np.stack([log[fmt.format(j + 1)] for j in range(n)], axis=1)


@pytest.mark.parametrize("name", ["ces-mpc", "ces-mpc-dual", "mpc-r1e-8", "ctc"])
def test_the_python_step_is_the_rust_step_bit_for_bit(name):
    scenario = cesmpc.Scenario.load(ROOT / "scenarios" / "paper-circle.toml")
    log = scenario.run()[name]["log"]
    q = joint_columns(log, "q{}_true [rad]", 2)
    qd = joint_columns(log, "qd{}_true [rad/s]", 2)
    tau = joint_columns(log, "tau{}_command [N m]", 2)
    controller = scenario.build().controller(name)
    assert controller.name == name and controller.joints == 2
    for k in range(len(q)):
        torque, report = controller.step(k, q[k], qd[k])
        assert np.array_equal(torque, tau[k]), f"step {k}: {torque} != {tau[k]}"
    if name != "ctc":
        assert "qp_status [0 optimal, 1 out of iterations: iterate, 2 failed, 3 out of iterations: local law, 4 out of iterations: shifted plan, 5 out of iterations: clamped local law]" in report


def test_a_urdf_arm_steps_from_python():
    built = cesmpc.Scenario.load(ROOT / "scenarios" / "ur5-circle.toml").build()
    assert isinstance(built, cesmpc.Setup)
    reference = built.reference()
    assert reference["q"].shape[1] == 6 and reference["position"].shape[1] == 3
    controller = built.controller("ces-mpc")
    torque, report = controller.step(0, reference["q"][0], reference["qd"][0])
    assert torque.shape == (6,) and np.all(np.isfinite(torque))


def test_bad_input_raises():
    built = cesmpc.Scenario.load(ROOT / "scenarios" / "paper-circle.toml").build()
    with pytest.raises(ValueError, match="no controller `nope`"):
        built.controller("nope")
    controller = built.controller("ces-mpc")
    good = np.zeros(2)
    with pytest.raises(ValueError, match="3 entries; the arm has 2 joints"):
        controller.step(0, np.zeros(3), good)
    with pytest.raises(ValueError, match="finite"):
        controller.step(0, np.array([np.nan, 0.0]), good)
    with pytest.raises(ValueError, match="past the reference"):
        controller.step(controller.samples, good, good)
    with pytest.raises(TypeError):
        controller.step(0, "q", good)


def test_no_memory_growth_over_100000_steps_and_the_overhead():
    built = cesmpc.Scenario.load(ROOT / "scenarios" / "paper-circle.toml").build()
    reference = built.reference()
    controller = built.controller("ces-mpc-r1e-8")
    q, qd = reference["q"], reference["qd"]
    n = 2000

    def lap():
        for k in range(n):
            controller.step(k, q[k], qd[k])

    lap()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    start = time.perf_counter()
    for _ in range(50):  # 100 000 steps
        lap()
    elapsed = time.perf_counter() - start
    grown_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    print(f"\n100 000 steps from Python: {elapsed / 1e5 * 1e6:.2f} µs per step; max RSS grew by {grown_kib} KiB")
    assert grown_kib < 2048, f"memory grew by {grown_kib} KiB"


def test_a_window_from_python_gives_the_rust_step_and_bad_windows_raise():
    scenario = cesmpc.Scenario.load(ROOT / "scenarios" / "paper-circle.toml")
    name = "ces-mpc-r1e-8"
    log = scenario.run()[name]["log"]
    q = joint_columns(log, "q{}_true [rad]", 2)
    qd = joint_columns(log, "qd{}_true [rad/s]", 2)
    tau = joint_columns(log, "tau{}_command [N m]", 2)
    built = scenario.build()
    reference = built.reference()
    controller = built.controller(name)
    length = controller.window_len
    assert length == 11
    for k in range(400):
        window = {key: values[k : k + length] for key, values in reference.items()}
        if k % 2:  # any memory layout
            window["q"] = np.asfortranarray(window["q"])
        torque, _ = controller.step(k, q[k], qd[k], window=window)
        assert np.array_equal(torque, tau[k]), f"step {k}"
    window = {key: values[:length] for key, values in reference.items()}
    for change, needle in [
        ({"tangent": None}, "no `tangent`"),
        ({"qd": reference["qd"][:3]}, r"window qd has shape \(3, 2\)"),
        ({"q": np.full((length, 2), np.nan)}, "window"),
        ({"position": [[0.0, 0.0]] * length}, "2-D float64 array"),
    ]:
        bad = dict(window)
        for key, value in change.items():
            if value is None:
                del bad[key]
            else:
                bad[key] = value
        with pytest.raises(ValueError, match=needle):
            controller.step(0, q[0], qd[0], window=bad)


def test_a_short_window_raises_unless_hold_last_is_asked_for():
    """Fewer rows than window_len are a ValueError naming the length; with
    hold_last=True the step equals the step with the last row repeated."""
    built = cesmpc.Scenario.load(ROOT / "scenarios" / "paper-circle.toml").build()
    reference = built.reference()
    short, padded = built.controller("ces-mpc"), built.controller("ces-mpc")
    length = short.window_len
    k = 100
    window = {key: values[k : k + 3] for key, values in reference.items()}
    q, qd = reference["q"][k] + [0.01, -0.01], reference["qd"][k]
    with pytest.raises(ValueError, match=f"reads {length} samples"):
        short.step(k, q, qd, window=window)
    held, _ = short.step(k, q, qd, window=window, hold_last=True)
    by_hand = {key: np.vstack([values, np.repeat(values[-1:], length - 3, axis=0)]) for key, values in window.items()}
    full, _ = padded.step(k, q, qd, window=by_hand)
    assert np.array_equal(held, full)


def paper_circle_table():
    with open(ROOT / "scenarios" / "paper-circle.toml", "rb") as f:
        return tomllib.load(f)


@pytest.mark.parametrize("name", ["ces-mpc", "ces-mpc-dual", "mpc", "ctc"])
def test_a_controller_from_arguments_is_the_scenarios(name):
    """Controller.new with the scenario's [arm] and controller table, the
    dual and terminal modes designed over the scenario's joint reference:
    the scenario's torques bit for bit, with windows from the user."""
    table = paper_circle_table()
    spec = dict(table["controller"][name])
    spec.setdefault("kind", name)
    scenario = cesmpc.Scenario.load(ROOT / "scenarios" / "paper-circle.toml")
    log = scenario.run()[name]["log"]
    reference = scenario.build().reference()
    controller = cesmpc.Controller.new(
        table["arm"], spec, torque_limit=[10.0, 1.0], sample_period=0.002, reference=reference, name=name
    )
    assert controller.name == name and controller.joints == 2 and controller.samples == 0
    q = joint_columns(log, "q{}_true [rad]", 2)
    qd = joint_columns(log, "qd{}_true [rad/s]", 2)
    tau = joint_columns(log, "tau{}_command [N m]", 2)
    length = controller.window_len
    for k in range(len(q)):
        window = {key: values[k : k + length] for key, values in reference.items()}
        torque, _ = controller.step(k, q[k], qd[k], window=window)
        assert np.array_equal(torque, tau[k]), f"step {k}: {torque} != {tau[k]}"


def test_a_urdf_controller_from_arguments_and_bad_arguments_raise():
    urdf = str(ROOT / "scenarios" / "robots" / "ur5_robot.urdf")
    ur5 = cesmpc.Controller.new({"model": "urdf", "file": urdf, "base": "base_link", "tip": "tool0"}, {"kind": "mpc"})
    assert ur5.joints == 6 and ur5.name == "mpc" and ur5.window_len == 11
    # A URDF file that does not give the chain is bad input, as the docs say.
    unknown = {"model": "urdf", "file": urdf, "base": "base_link", "tip": "no-such-link"}
    with pytest.raises(ValueError, match="no-such-link"):
        cesmpc.Controller.new(unknown, {"kind": "mpc"})
    missing = {"model": "urdf", "file": urdf + ".missing", "base": "a", "tip": "b"}
    with pytest.raises(ValueError, match="missing"):
        cesmpc.Controller.new(missing, {"kind": "mpc"})
    arm = paper_circle_table()["arm"]
    dual = {"kind": "ces-mpc", "mode": "dual"}
    with pytest.raises(ValueError, match="`reference`"):
        cesmpc.Controller.new(arm, dual, torque_limit=[10.0, 1.0])
    with pytest.raises(ValueError, match="`torque_limit`"):
        cesmpc.Controller.new(arm, {"kind": "ctc", "kp": 300, "kd": 20})
    with pytest.raises(ValueError, match="`controller.q1"):
        cesmpc.Controller.new(arm, {"kind": "mpc", "q1": -1.0}, torque_limit=10.0)
    with pytest.raises(ValueError, match="unknown variant `cesmpc`"):
        cesmpc.Controller.new(arm, {"kind": "cesmpc"}, torque_limit=10.0)
    with pytest.raises(ValueError, match="the shape of `q`"):
        bad = {"q": np.zeros((5, 2)), "qd": np.zeros((4, 2)), "qdd": np.zeros((5, 2))}
        cesmpc.Controller.new(arm, dual, torque_limit=10.0, reference=bad)
    with pytest.raises(ValueError, match="`reference.q`"):
        wide = {key: np.zeros((5, 3)) for key in ("q", "qd", "qdd")}
        cesmpc.Controller.new(arm, dual, torque_limit=10.0, reference=wide)
    ctc = cesmpc.Controller.new(arm, {"kind": "ctc", "kp": 300, "kd": 20}, torque_limit=10.0)
    with pytest.raises(ValueError, match="give `window`"):
        ctc.step(0, np.zeros(2), np.zeros(2))


def test_a_guarded_controller_replaces_a_bad_reading_and_a_plain_one_refuses_it():
    table = paper_circle_table()
    table["guard"] = {}
    built = cesmpc.Scenario.from_dict(table).build()
    reference = built.reference()
    guarded = built.controller("ces-mpc")
    q, qd = reference["q"], reference["qd"]
    guarded.step(0, q[0], qd[0])
    torque, report = guarded.step(1, np.array([np.nan, q[1][1]]), qd[1])
    assert np.all(np.isfinite(torque))
    replaced = [v for k, v in report.items() if k.startswith("measurement_fault")]
    assert replaced and replaced[0] != 0, report
    plain = cesmpc.Scenario.load(ROOT / "scenarios" / "paper-circle.toml").build().controller("ces-mpc")
    with pytest.raises(ValueError, match=r"state.q\[0\].*must be finite"):
        plain.step(0, np.array([np.nan, 0.0]), qd[0])


def test_a_controller_from_arguments_runs_in_the_guard_it_is_given():
    arm = {"model": "two-link", "m1": 1.0, "m2": 0.25, "l1": 0.2, "l2": 0.2, "g": 9.8}
    law = {"kind": "ctc", "kp": 100.0, "kd": 20.0}
    window = {
        "q": np.array([[0.5, 1.0]]),
        "qd": np.zeros((1, 2)),
        "qdd": np.zeros((1, 2)),
        "position": np.array([[0.2, 0.3]]),
        "tangent": np.array([[1.0, 0.0]]),
    }
    q, qd, bad = np.array([0.5, 1.0]), np.zeros(2), np.array([np.nan, 1.0])
    guarded = cesmpc.Controller.new(arm, law, torque_limit=[10.0, 1.0], guard={"backup": "hold"})
    guarded.step(0, q, qd, window)
    torque, report = guarded.step(1, bad, qd, window)
    assert np.all(np.isfinite(torque))
    assert [v for k, v in report.items() if k.startswith("measurement_fault")] == [1.0], report
    plain = cesmpc.Controller.new(arm, law, torque_limit=[10.0, 1.0])
    with pytest.raises(ValueError, match="must be finite"):
        plain.step(0, bad, qd, window)
    with pytest.raises(ValueError, match="max_jump"):
        cesmpc.Controller.new(arm, law, torque_limit=[10.0, 1.0], guard={"max_jump": -1.0})


def test_a_controller_behind_the_estimator_from_python():
    """The estimator and the torque-rate weight from Python: a
    controller table with `rate` and `estimator` builds and tracks a reading
    that sits at the reference; bad noise levels and rates raise naming the
    field."""
    arm = paper_circle_table()["arm"]
    spec = {"kind": "mpc", "r": 1e-8, "rate": 2e-2, "estimator": {"position_std": 1e-4, "velocity": "none", "actuation_delay": 1}}
    controller = cesmpc.Controller.new(arm, spec, torque_limit=[10.0, 1.0])
    assert controller.window_len == 12  # Z + 1, and one sample of actuation delay
    q = np.array([0.3, 1.2])
    rest = {"q": np.tile(q, (12, 1)), "qd": np.zeros((12, 2)), "qdd": np.zeros((12, 2)),
            "position": np.tile([0.25, 0.15], (12, 1)), "tangent": np.tile([0.0, 1.0], (12, 1))}
    for k in range(50):
        torque, _ = controller.step(k, q, np.zeros(2), window=rest)
        assert np.all(np.isfinite(torque)) and abs(torque[0]) <= 10.0 and abs(torque[1]) <= 1.0
    with pytest.raises(ValueError, match=r"controller.estimator.position_std\[0\]"):
        cesmpc.Controller.new(arm, {"kind": "mpc", "estimator": {"position_std": 0.0, "velocity": "none"}}, torque_limit=10.0)
    with pytest.raises(ValueError, match=r"controller.estimator.position_std"):
        cesmpc.Controller.new(arm, {"kind": "mpc", "estimator": {}}, torque_limit=10.0)
    with pytest.raises(ValueError, match=r"controller.rate\[1\]"):
        cesmpc.Controller.new(arm, {"kind": "mpc", "rate": [1e-2, -1.0]}, torque_limit=10.0)


def test_a_controllers_limits_can_be_overridden():
    """`limits` ([limits] as a dict) replaces the limits the controller keeps: the two-link arm's
    stated 2π rad/s give the same torque as without it, 0.05 rad/s another (the rows bind);
    a bad value raises naming its key."""
    spec = paper_circle_table()
    arm, mpc = spec["arm"], {"kind": "mpc", "r": 1e-8}
    plan = cesmpc.reference(arm, spec["path"], spec["timing"], duration=0.1, look_ahead=10)
    window = {key: plan[key][:11] for key in ("q", "qd", "qdd", "position", "tangent")}
    q, qd = plan["q"][0] + np.array([0.05, -0.05]), np.zeros(2)

    def torque(**kw):
        controller = cesmpc.Controller.new(arm, mpc, torque_limit=[10.0, 1.0], **kw)
        return controller.step(0, q, qd, window)[0]

    stated = torque()
    assert np.array_equal(stated, torque(limits={"velocity": 2 * np.pi}))
    assert not np.array_equal(stated, torque(limits={"velocity": 0.05}))
    with pytest.raises(ValueError, match="limits.velocity"):
        torque(limits={"velocity": [1.0, -1.0]})


def test_a_budget_and_a_deadline_bound_the_step_from_python():
    """`budget` (QP iterations per step) and `deadline` (s) of a controller table: a budget of one
    iteration 0.3 rad off the path runs out and the step says which certified answer it took
    (qp_status 1, 3 or 4), within the torque limits, where the unbounded step is optimal; a
    generous deadline changes nothing; a deadline of 0 raises naming its key."""
    spec = paper_circle_table()
    arm = spec["arm"]
    plan = cesmpc.reference(arm, spec["path"], spec["timing"], duration=0.1, look_ahead=10)
    window = {key: plan[key][:11] for key in ("q", "qd", "qdd", "position", "tangent")}
    q, qd = plan["q"][0] + np.array([0.3, -0.3]), np.zeros(2)
    status = "qp_status [0 optimal, 1 out of iterations: iterate, 2 failed, 3 out of iterations: local law, 4 out of iterations: shifted plan, 5 out of iterations: clamped local law]"

    def step(**table):
        controller = cesmpc.Controller.new(arm, {"kind": "mpc", "r": 1e-8, **table}, torque_limit=[10.0, 1.0])
        return controller.step(0, q, qd, window)

    free, free_report = step()
    assert free_report[status] == 0
    torque, report = step(budget=1)
    assert report[status] in (1, 3, 4) and not np.array_equal(torque, free)
    assert np.all(np.abs(torque) <= [10.0, 1.0])
    relaxed, relaxed_report = step(deadline=1.0)
    assert np.array_equal(relaxed, free) and relaxed_report[status] == 0
    with pytest.raises(ValueError, match="deadline"):
        step(deadline=0.0)
