"""Paths, references and metrics from Python without a scenario: the
scenario's reference and metrics bit for bit, the exact contour error of a
circle in closed form, a streamed window equal to the sliced one, and bad
input raising ValueError."""

import pathlib
import tomllib

import numpy as np
import pytest

import cesmpc

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
KEYS = ("q", "qd", "qdd", "position", "tangent")


def tables(name):
    """The scenario file's [arm], [path], [timing] and [run] (the URDF path made absolute)."""
    with open(SCENARIOS / name, "rb") as f:
        spec = tomllib.load(f)
    if "file" in spec["arm"]:
        spec["arm"]["file"] = str(SCENARIOS / spec["arm"]["file"])
    return spec


@pytest.mark.parametrize("name", ["paper-circle.toml", "ur5-circle.toml"])
def test_a_reference_from_tables_is_the_scenarios_bit_for_bit(name):
    spec = tables(name)
    expected = cesmpc.Scenario.load(SCENARIOS / name).build().reference()
    run = spec["run"]
    steps = round(run["duration"] / run["sample_period"])
    got = cesmpc.reference(
        spec["arm"],
        spec["path"],
        spec["timing"],
        duration=run["duration"],
        sample_period=run["sample_period"],
        look_ahead=len(expected["q"]) - steps - 1,
        singularity_margin=run.get("singularity_margin", 0.1),
    )
    assert np.array_equal(got["t"], np.arange(len(expected["q"])) * run["sample_period"])
    for key in KEYS:
        assert np.array_equal(got[key], expected[key]), key


def test_a_reference_with_a_start_approaches_the_path_within_the_limits():
    """From a start posture at rest, the rows first approach the path (within half the URDF's
    speed limits with the default 5 % margin), then are the path's reference unchanged."""
    spec = tables("ur5-circle.toml")
    kw = dict(duration=1.0, look_ahead=10, singularity_margin=0.01)
    plain = cesmpc.reference(spec["arm"], spec["path"], spec["timing"], **kw)
    start = plain["q"][0] + np.array([0.5, -0.4, 0.3, 0.6, -0.5, 0.4])
    got = cesmpc.reference(spec["arm"], spec["path"], spec["timing"], start=start, **kw)
    k = got["approach_steps"]
    assert "approach_steps" not in plain and k > 100
    assert np.array_equal(got["q"][0], start) and not got["qd"][0].any()
    for key in KEYS:
        assert np.array_equal(got[key][k:], plain[key]), key
    speed_limits = np.array([3.15, 3.15, 3.15, 3.2, 3.2, 3.2])  # ur5_robot.urdf's <limit velocity>
    assert (np.abs(got["qd"][:k]) <= 0.5 * 0.95 * speed_limits * (1 + 1e-9)).all()
    slow = cesmpc.reference(spec["arm"], spec["path"], spec["timing"], start=start,
                            approach={"speed_fraction": 0.2}, **kw)
    assert slow["approach_steps"] > k
    with pytest.raises(ValueError, match="speed_fraction"):
        cesmpc.reference(spec["arm"], spec["path"], spec["timing"], start=start,
                         approach={"speed_fraction": 1.5}, **kw)
    with pytest.raises(ValueError, match="start"):
        cesmpc.reference(spec["arm"], spec["path"], spec["timing"], approach={}, **kw)


def test_the_metrics_of_a_runs_log_are_the_runs():
    """The metrics of a scenario run, from its log's arrays: the run's numbers
    (the step times to the µs column's rounding), the limit use NaN (the
    arrays give no speeds and no limits)."""
    spec = tables("paper-circle.toml")
    scenario = cesmpc.Scenario.load(SCENARIOS / "paper-circle.toml")
    reference = scenario.build().reference()
    path = cesmpc.Path.new(spec["path"])
    for name, run in scenario.run().items():
        log = run["log"]
        joints = lambda fmt: np.stack([log[fmt.format(j)] for j in (1, 2)], axis=1)
        tau = joints("tau{}_applied [N m]")
        ours = {
            "q": joints("q{}_true [rad]"),
            "position": np.stack([log["x [m]"], log["y [m]"]], axis=1),
            "tau": tau,
            "saturated": np.any(tau != joints("tau{}_command [N m]"), axis=1),
            "step_time": log["step_time [us]"] * 1e-6,
        }
        got = cesmpc.metrics(ours, reference, path, settling_window=spec["metrics"]["settling_window"])
        assert got.keys() == run["metrics"].keys()
        for key, value in run["metrics"].items():
            if "_limit_" in key:
                # No speeds and no limits come with the arrays.
                assert np.isnan(got[key]), f"{name}: {key}"
            elif key.startswith("step_time"):
                assert got[key] == pytest.approx(value, rel=1e-12), f"{name}: {key}"
            else:
                assert got[key] == value or (np.isnan(got[key]) and np.isnan(value)), f"{name}: {key}"


def test_the_contour_error_of_a_circle_is_its_closed_form():
    circle = cesmpc.Path.new({"shape": "circle", "center": [0.3, 0.1], "radius": 0.05})
    assert circle.dimension == 2 and circle.closed
    angle = np.linspace(0.0, 6.0, 40)
    radius = 0.02 + 0.002 * np.arange(40)
    points = np.stack([0.3 + radius * np.cos(angle), 0.1 + radius * np.sin(angle)], axis=1)
    np.testing.assert_allclose(circle.contour_error(points), np.abs(radius - 0.05), rtol=0, atol=1e-12)
    distance, s = circle.nearest(points)
    gap = np.abs(s - angle / (2 * np.pi))
    assert np.all(np.minimum(gap, 1.0 - gap) < 1e-7), gap  # one lap: s = 0 is s = 1
    np.testing.assert_allclose(circle.point([0.0, 0.25]), [[0.35, 0.1], [0.3, 0.15]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(circle.tangent(0.0), [[0.0, 1.0]], rtol=0, atol=1e-15)
    placed = cesmpc.Path.new(
        {"shape": "circle", "center": [0.0, 0.0], "radius": 0.1,
         "plane": {"origin": [0.5, 0.0, 0.3], "normal": [1.0, 0.0, 0.0], "x_direction": [0.0, 1.0, 0.0]}}
    )
    assert placed.dimension == 3
    np.testing.assert_allclose(placed.contour_error(np.array([[0.5, 0.0, 0.3]])), [0.1], rtol=0, atol=1e-12)


def test_a_streamed_window_steps_as_the_sliced_one():
    """A UR5 loop with no scenario: the reference from tables, the controller
    from arguments, the window streamed through a WindowBuffer: the torques of
    sliced windows bit for bit; a buffer not yet full needs hold_last."""
    spec = tables("ur5-circle.toml")
    controller_table = {"kind": "ces-mpc", "mode": "single"}
    sliced = cesmpc.Controller.new(spec["arm"], controller_table)
    streamed = cesmpc.Controller.new(spec["arm"], controller_table)
    rows = sliced.window_len
    plan = cesmpc.reference(spec["arm"], spec["path"], spec["timing"], duration=0.2, look_ahead=rows - 1,
                            singularity_margin=0.01)
    robot = cesmpc.Robot.new(spec["arm"])
    buffer = cesmpc.WindowBuffer(rows, robot.joints, robot.task_dimension)
    buffer.push(*(plan[key][0] for key in KEYS))
    q, qd = plan["q"][0] + 0.01, plan["qd"][0]
    with pytest.raises(ValueError, match=f"reads {rows} samples"):
        streamed.step(0, q, qd, buffer.window())
    buffer.extend(plan, 1, rows)
    assert buffer.full and len(buffer) == rows
    for k in range(100):
        window = {key: values[k : k + rows] for key, values in plan.items() if key != "t"}
        for key in KEYS:
            assert np.array_equal(buffer.window()[key], window[key]), (k, key)
        expected, _ = sliced.step(k, q, qd, window)
        torque, _ = streamed.step(k, q, qd, buffer.window())
        assert np.array_equal(torque, expected), k
        buffer.push_row(plan, k + rows)
        q = q + 0.002 * qd


def test_bad_paths_references_logs_and_buffers_raise_value_error():
    with pytest.raises(ValueError, match="path.radius"):
        cesmpc.Path.new({"shape": "circle", "center": [0.3, 0.1], "radius": -1.0})
    with pytest.raises(ValueError, match="square"):
        cesmpc.Path.new({"shape": "square"})
    circle = cesmpc.Path.new({"shape": "circle", "center": [0.3, 0.1], "radius": 0.05})
    with pytest.raises(ValueError, match="3 columns"):
        circle.contour_error(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="finite"):
        circle.contour_error(np.array([[np.nan, 0.0]]))
    spec = tables("paper-circle.toml")
    args = (spec["arm"], spec["path"], spec["timing"])
    with pytest.raises(ValueError, match="duration"):
        cesmpc.reference(*args, duration=-1.0)
    with pytest.raises(ValueError, match="unknown field"):
        cesmpc.reference(spec["arm"], {**spec["path"], "radiu": 0.1}, spec["timing"], duration=1.0)
    with pytest.raises(cesmpc.CesmpcError):
        cesmpc.reference(spec["arm"], {**spec["path"], "radius": 1.0}, spec["timing"], duration=1.0)
    ur5 = tables("ur5-circle.toml")
    with pytest.raises(ValueError, match="no_such_link"):
        cesmpc.reference({**ur5["arm"], "tip": "no_such_link"}, ur5["path"], ur5["timing"], duration=1.0)
    reference = cesmpc.reference(*args, duration=1.0)
    log = {"q": reference["q"], "position": reference["position"]}
    metrics = cesmpc.metrics(log, reference, circle_path := spec["path"])
    assert metrics["contour_max [m]"] < 1e-10 and np.isnan(metrics["tau1_max [N m]"])
    with pytest.raises(ValueError, match="no `position`"):
        cesmpc.metrics({"q": reference["q"]}, reference, circle_path)
    with pytest.raises(ValueError, match="rows"):
        cesmpc.metrics({"q": np.vstack([reference["q"], reference["q"]]), "position": reference["position"]},
                       reference, circle_path)
    with pytest.raises(ValueError, match="log.position"):
        cesmpc.metrics({"q": reference["q"], "position": reference["position"][1:]}, reference, circle_path)
    with pytest.raises(ValueError, match="no `tangent`"):
        cesmpc.metrics(log, {key: reference[key] for key in ("q", "qd", "qdd", "position")}, circle_path)
    buffer = cesmpc.WindowBuffer(3, 2, 2)
    with pytest.raises(ValueError, match="push one first"):
        buffer.window()
    with pytest.raises(ValueError, match=r"`qd` = 3: has the wrong number of values"):
        buffer.push([0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [1.0, 0.0])
    with pytest.raises(ValueError, match="finite"):
        buffer.push([np.nan, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [1.0, 0.0])
    assert len(buffer) == 0
    with pytest.raises(ValueError, match="at least 1"):
        cesmpc.WindowBuffer(0, 2, 2)
    with pytest.raises(ValueError, match="one value per joint"):
        buffer.push([[0.0, 0.0]], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [1.0, 0.0])


def test_the_window_buffers_example_runs():
    import doctest

    import cesmpc.window

    assert doctest.testmod(cesmpc.window).failed == 0


def test_short_keys_and_a_strided_state():
    """short_keys gives the names without units, the same values; a strided
    state array (a column of a 2-D array) steps as a contiguous one; a URDF
    scenario dict needs no `plant`."""
    built = cesmpc.Scenario.load(SCENARIOS / "paper-circle.toml").build()
    reference = built.reference()
    long, short = built.controller("ces-mpc"), built.controller("ces-mpc")
    states = np.stack([reference["q"][0] + 0.01, reference["qd"][0]], axis=1)  # one row per joint
    q, qd = states[:, 0], states[:, 1]
    assert q.strides == (16,), "a strided view"
    torque_long, report_long = long.step(0, q, qd)
    torque_short, report_short = short.step(0, np.ascontiguousarray(q), np.ascontiguousarray(qd), short_keys=True)
    assert np.array_equal(torque_long, torque_short)
    untimed = lambda report: {key: value for key, value in report.items() if key != "qp_time"}
    assert untimed(report_short) == untimed(cesmpc.short_keys(report_long))  # the wall time differs
    assert "qp_status" in report_short and "qp_status [0 optimal, 1 out of iterations: iterate, 2 failed, 3 out of iterations: local law, 4 out of iterations: shifted plan, 5 out of iterations: clamped local law]" in report_long
    spec = tables("paper-circle.toml")
    got = cesmpc.metrics({"q": reference["q"][:100], "position": reference["position"][:100]}, reference, spec["path"],
                         short_keys=True)
    assert "contour_rms" in got and "contour_rms [m]" not in got
    ur5 = tables("ur5-circle.toml")
    del ur5["plant"]
    ur5["run"]["duration"] = 0.1
    ur5["controller"] = {"ctc": {"kp": 300, "kd": 20}}
    metrics = cesmpc.Scenario.from_dict(ur5).run()["ctc"]["metrics"]
    assert metrics["completed [0/1]"] == 1.0


def test_step_time_tails_are_numpys_nearest_rank_quantiles():
    """The library's tails are numpy's inverted-CDF quantiles (nearest rank) and the max."""
    rng = np.random.default_rng(7)
    for values in (rng.lognormal(-9.0, 0.5, 12_345), np.arange(1.0, 101.0)[::-1].copy(), np.array([3.0])):
        tails = cesmpc.step_time_tails(values)
        assert tails["count"] == len(values)
        for key, p in (("p50", 0.5), ("p99", 0.99), ("p999", 0.999), ("p9999", 0.9999)):
            assert tails[key] == np.quantile(values, p, method="inverted_cdf"), key
        assert tails["max"] == values.max()
    empty = cesmpc.step_time_tails(np.array([]))
    assert empty["count"] == 0 and all(np.isnan(empty[key]) for key in ("p50", "p99", "p999", "p9999", "max"))
