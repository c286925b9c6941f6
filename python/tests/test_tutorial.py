"""Every ```python block of docs/python.md runs as written, in order, from
the repository's root folder (in a temporary copy of its working folder for
the files it writes)."""

import os
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_the_tutorial_runs_as_written(tmp_path, monkeypatch):
    # The tutorial plots with matplotlib and tabulates with pandas, optional
    # packages (the `test` extra): without them it is skipped, saying so.
    for module in ("matplotlib", "pandas"):
        pytest.importorskip(module, reason=f"{module} is not installed: pip install './python[test]'")
    text = (ROOT / "docs" / "python.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 3
    monkeypatch.chdir(ROOT)
    namespace: dict = {}
    for block in blocks:
        # Files the tutorial writes go to the temporary folder.
        code = block.replace('"contour_error.png"', repr(str(tmp_path / "contour_error.png")))
        code = code.replace('"paper_set.json"', repr(str(tmp_path / "paper_set.json")))
        code = code.replace('"replay.html"', repr(str(tmp_path / "replay.html")))
        exec(compile(code, "docs/python.md", "exec"), namespace)
    assert (tmp_path / "contour_error.png").stat().st_size > 10_000
    assert '<canvas id="replay-canvas"' in (tmp_path / "replay.html").read_text()
    assert 'id="replay-data">' in namespace["html"]
    # The loops with the user's own robot track (numbers the text implies).
    assert namespace["swing_error"] < 1e-3, namespace["swing_error"]
    settled = namespace["ur5_metrics"]["contour_max_settled [m]"]
    assert settled < 2e-4, settled  # the text says 0.088 mm
    assert os.path.exists(ROOT / "scenarios" / "paper-circle.toml")
