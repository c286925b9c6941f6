"""The Python package against the command line: the same metrics as
`cargo xtask run`'s metrics.csv, the same logs as its CSV files to the last
printed digit, dicts equal to files, and every error a Python exception."""

import csv
import math
import pathlib
import subprocess
import tomllib

import numpy as np
import pytest

import cesmpc

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
XTASK = ROOT / "target" / "release" / "xtask"
TIMING = ("step_time",)


def cli_run(scenario: pathlib.Path, out: pathlib.Path) -> pathlib.Path:
    """Runs `cargo xtask run` (the release binary that `cargo test --release` builds)."""
    if not XTASK.exists():
        pytest.fail(f"{XTASK} is missing: build it with `cargo build --release -p xtask`")
    subprocess.run([str(XTASK), "run", str(scenario), "--out", str(out)], check=True, capture_output=True)
    return out


def same_printed(printed: str, value: float) -> bool:
    """`value` printed as the CLI prints it (10 significant digits at most) is `printed`."""
    x = float(printed)
    if math.isnan(x) or math.isnan(value):
        return math.isnan(x) and math.isnan(value)
    return abs(x - value) <= 5e-10 * max(abs(x), abs(value)) + 1e-300


@pytest.mark.parametrize("name", ["paper-circle", "lemniscate-mismatch", "ur5-circle"])
def test_metrics_and_logs_equal_the_command_line(name, tmp_path):
    runs = cesmpc.Scenario.load(SCENARIOS / f"{name}.toml").run()
    out = cli_run(SCENARIOS / f"{name}.toml", tmp_path / name)
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert [r["controller"] for r in rows] == list(runs)
    for row in rows:
        metrics = runs[row["controller"]]["metrics"]
        for key, printed in row.items():
            if key == "controller" or key.startswith(TIMING):
                continue
            assert float(printed) == metrics[key] or (math.isnan(float(printed)) and math.isnan(metrics[key])), key
    # The log of one controller, column by column, to the printed digit.
    controller = "ces-mpc"
    log = runs[controller]["log"]
    with open(out / f"{controller}.csv") as f:
        reader = csv.reader(f)
        header = next(reader)
        assert header == list(log)
        table = list(reader)
    for i, column in enumerate(header):
        if column.startswith(TIMING) or column.startswith("qp_time"):
            continue
        values = log[column]
        assert isinstance(values, np.ndarray) and values.shape == (len(table),)
        bad = [k for k, row in enumerate(table) if not same_printed(row[i], values[k])]
        assert not bad, f"{column}: row {bad[0]}: printed {table[bad[0]][i]}, Python {values[bad[0]]}"


def test_a_dict_is_the_same_scenario_as_its_file():
    path = SCENARIOS / "ellipse.toml"
    from_file = cesmpc.Scenario.load(path).run()
    from_dict = cesmpc.Scenario.from_dict(tomllib.loads(path.read_text())).run()
    for name, run in from_file.items():
        for key, value in run["metrics"].items():
            if not key.startswith(TIMING):
                assert value == from_dict[name]["metrics"][key] or (math.isnan(value) and math.isnan(from_dict[name]["metrics"][key]))
    assert cesmpc.Scenario.load(path).controller_names == list(from_file)


def test_errors_become_python_exceptions():
    with pytest.raises(ValueError, match="cannot read scenario"):
        cesmpc.Scenario.load(SCENARIOS / "missing.toml")
    with pytest.raises(ValueError, match="does not parse"):
        cesmpc.Scenario.from_toml("name = [", "bad.toml")
    text = (SCENARIOS / "paper-circle.toml").read_text()
    with pytest.raises(ValueError, match=r"plant.torque_limit"):
        cesmpc.Scenario.from_toml(text.replace("torque_limit = [10.0, 1.0]", "torque_limit = [10.0, -1.0]"), "bad.toml")
    with pytest.raises(ValueError, match="nan|NaN|finite"):
        cesmpc.Scenario.from_toml(text.replace("radius = 0.1 ", "radius = nan "), "bad.toml")
    scenario = tomllib.loads(text)
    scenario["path"]["radius"] = {1, 2}
    with pytest.raises(ValueError, match=r"path.radius"):
        cesmpc.Scenario.from_dict(scenario)
    # Valid, but the path is out of reach: a build error.
    far = cesmpc.Scenario.from_toml(text.replace("radius = 0.1 ", "radius = 0.5 "), "far.toml")
    with pytest.raises(cesmpc.CesmpcError, match="cannot be built"):
        far.run()
    assert issubclass(cesmpc.CesmpcError, Exception) and not issubclass(cesmpc.CesmpcError, ValueError)


def test_run_reports_progress_per_controller_and_a_callback_error_stops_it():
    scenario = cesmpc.Scenario.load(SCENARIOS / "paper-circle.toml")
    seen = []
    runs = scenario.run(progress=lambda done, total, name: seen.append((done, total, name)))
    names = scenario.controller_names
    assert seen == [(i + 1, len(names), name) for i, name in enumerate(names)]
    assert list(runs) == names

    def stop(done, total, name):
        raise RuntimeError(f"stopped after {name}")

    with pytest.raises(RuntimeError, match="stopped after ctc"):
        scenario.run(progress=stop)
