"""The replay written from Python against report.html's: the same section for
the same runs, the same frames from a user's own arrays, and bad logs refused
by name."""

import json
import re

import numpy as np
import pytest

import cesmpc
from test_scenario import SCENARIOS, cli_run


def section(html: str) -> str:
    """The replay's section of a page."""
    match = re.search(r'<section id="replay">.*?</section>', html, re.S)
    assert match, "the page has a replay"
    return match.group(0)


def data(html: str) -> dict:
    """The replay's data of a page."""
    match = re.search(r'<script type="application/json" id="replay-data">(.*?)</script>', html, re.S)
    assert match, "the replay has its data"
    return json.loads(match.group(1))


def test_the_replay_of_a_run_is_the_reports(tmp_path):
    """The runs of `Scenario.run()` give report.html's replay, byte for byte (no step time enters it)."""
    scenario = cesmpc.Scenario.load(SCENARIOS / "ur5-circle.toml")
    written = cesmpc.write_replay(tmp_path / "replay.html", scenario, scenario.run())
    page = written.read_text(encoding="utf-8")
    assert page.startswith("<!DOCTYPE html>") and "<h1>Replay of ur5-circle</h1>" in page
    report = (cli_run(SCENARIOS / "ur5-circle.toml", tmp_path / "cli") / "report.html").read_text(encoding="utf-8")
    assert section(page) == section(report)
    assert len(data(page)["runs"]) == len(scenario.controller_names)


def test_own_arrays_give_the_same_frames():
    """A log of bare arrays (t, q, qd; no contour error) is drawn as the run's log is: the same
    poses, limits and times, and the exact contour errors measured again (within the page's 1 µm)."""
    scenario = cesmpc.Scenario.load(SCENARIOS / "panda-circle.toml")
    setup = scenario.build()
    run = scenario.run()["ctc"]
    log = run["log"]
    joints = 7
    q = np.stack([log[f"q{j}_true [rad]"] for j in range(1, joints + 1)], axis=1)
    qd = np.stack([log[f"qd{j}_true [rad/s]"] for j in range(1, joints + 1)], axis=1)
    logged = data(cesmpc.replay_html(setup, {"ctc": run}))["runs"][0]
    own = data(cesmpc.replay_html(setup, {"ctc": {"t": log["t [s]"], "q": q, "qd": qd}}))["runs"][0]
    short = data(cesmpc.replay_html(setup, {"ctc": cesmpc.short_keys(log)}))["runs"][0]
    assert short == logged
    for key in ("name", "color", "t", "points", "limits"):
        assert own[key] == logged[key], key
    assert np.max(np.abs(np.subtract(own["error_um"], logged["error_um"]))) <= 1
    # ctc keeps the Panda's limits; at a step where every joint turns at
    # 100 rad/s (beyond every speed limit), every joint is listed at its
    # speed limit (frame, joint, code 2), and nothing else.
    assert logged["limits"] == []
    fast = qd.copy()
    fast[3] = 100.0
    whip = data(cesmpc.replay_html(setup, {"ctc": {"t": log["t [s]"], "q": q, "qd": fast}}))["runs"][0]
    assert whip["limits"] == [v for j in range(joints) for v in (3, j, 2)]


def test_a_bad_log_is_refused_by_name():
    setup = cesmpc.Scenario.load(SCENARIOS / "paper-circle.toml").build()
    t = np.arange(10) * 0.002
    good = {"t": t, "q": np.zeros((10, 2)), "qd": np.zeros((10, 2))}
    assert "replay-data" in cesmpc.replay_html(setup, {"mine": good})
    with pytest.raises(ValueError, match=r"run `mine`: `q` has shape \(9, 2\)"):
        cesmpc.replay_html(setup, {"mine": {**good, "q": np.zeros((9, 2))}})
    with pytest.raises(ValueError, match=r"run `mine`: q has 30 values, for 10 steps of 2 joints"):
        cesmpc.replay_html(setup, {"mine": {**good, "q": np.zeros((10, 3))}})
    with pytest.raises(ValueError, match=r"run `mine`: the log has no `t \[s\]`"):
        cesmpc.replay_html(setup, {"mine": {"q": good["q"], "qd": good["qd"]}})
    with pytest.raises(ValueError, match=r"run `mine`: the log has neither `qd` nor `qd1_true \[rad/s\]`"):
        cesmpc.replay_html(setup, {"mine": {"t": t, "q": good["q"]}})
    with pytest.raises(ValueError, match=r"run `mine`: the time at step 3 is not finite"):
        cesmpc.replay_html(setup, {"mine": {**good, "t": np.where(np.arange(10) == 3, np.nan, t)}})
    with pytest.raises(ValueError, match=r"run `mine`: `contour_error` has shape \(4,\)"):
        cesmpc.replay_html(setup, {"mine": {**good, "contour_error": np.zeros(4)}})
    with pytest.raises(ValueError, match=r"run `mine`: the time at step 5 is before step 4's"):
        cesmpc.replay_html(setup, {"mine": {**good, "t": np.where(np.arange(10) == 5, 0.0, t)}})
    with pytest.raises(ValueError, match=r"^no runs to replay$"):
        cesmpc.replay_html(setup, {})
