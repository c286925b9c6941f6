"""Sweeps from Python: the records equal the rows of `cargo xtask sweep`'s
results.csv, the progress callback sees every point, and its exception
stops the sweep."""

import csv
import math
import pathlib
import subprocess

import pytest

import cesmpc

ROOT = pathlib.Path(__file__).resolve().parents[2]
XTASK = ROOT / "target" / "release" / "xtask"


def small_sweep(folder: pathlib.Path) -> pathlib.Path:
    path = folder / "small.toml"
    path.write_text(
        f"""name = "small"
base = "{ROOT / 'scenarios' / 'paper-circle.toml'}"
controllers = ["ctc", "ces-mpc-r1e-8"]

[[axis]]
field = "controller.ces-mpc-r1e-8.lambda"
values = [0.0, 1.0, 3.0]
"""
    )
    return path


def test_records_equal_the_command_line_and_progress_sees_every_point(tmp_path):
    path = small_sweep(tmp_path)
    seen = []
    records = cesmpc.sweep(path, threads=2, progress=lambda done, total: seen.append((done, total)))
    assert sorted(seen) == [(1, 3), (2, 3), (3, 3)]
    if not XTASK.exists():
        pytest.fail(f"{XTASK} is missing: build it with `cargo build --release -p xtask`")
    out = tmp_path / "cli"
    subprocess.run([str(XTASK), "sweep", str(path), "--out", str(out), "--threads", "1"], check=True, capture_output=True)
    rows = sorted(csv.DictReader(open(out / "results.csv")), key=lambda r: (int(r["point"]), r["controller"]))
    records = sorted(records, key=lambda r: (r["point"], r["controller"]))
    assert len(rows) == len(records) == 6
    for row, record in zip(rows, records):
        assert list(row) == list(record)
        for key, printed in row.items():
            if key.startswith(("wall_time", "step_time")):
                continue
            value = record[key]
            if isinstance(value, str) or key == "point":
                assert str(value) == printed, key
            elif printed == "":
                assert math.isnan(value), key
            else:
                assert float(printed) == value or (math.isnan(value) and math.isnan(float(printed))), key


def test_a_progress_exception_stops_the_sweep_and_bad_files_raise(tmp_path):
    path = small_sweep(tmp_path)

    def stop(done, total):
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        cesmpc.sweep(path, threads=1, progress=stop)
    with pytest.raises(ValueError):
        cesmpc.sweep(tmp_path / "missing.toml")
    with pytest.raises(ValueError, match="threads"):
        cesmpc.sweep(path, threads=0)
