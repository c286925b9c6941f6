"""Type stubs of the native module."""

from os import PathLike
from typing import Any

import numpy as np
import numpy.typing as npt

class CesmpcError(Exception):
    """A valid scenario that cannot be built or run (e.g. an unreachable path)."""

class Scenario:
    """A parsed and validated scenario (the TOML schema of docs/scenarios.md)."""

    @staticmethod
    def load(path: str | PathLike[str]) -> Scenario:
        """Reads, parses and validates a scenario file (ValueError if it is bad)."""
    @staticmethod
    def from_toml(text: str, source: str = "<string>") -> Scenario:
        """Parses and validates scenario text; `source` names it in errors."""
    @staticmethod
    def from_dict(scenario: dict[str, Any], source: str = "<dict>") -> Scenario:
        """A scenario given as a dict with the TOML schema."""
    @property
    def name(self) -> str:
        """The scenario's name."""
    @property
    def controller_names(self) -> list[str]:
        """The controllers' names, in run order."""
    def run(self) -> dict[str, dict[str, Any]]:
        """Runs every controller: name -> {"log": {column: array}, "metrics": {name: float}}.

        Columns and metrics are named as in `cargo xtask run`'s CSV logs and
        metrics.csv, with units in brackets. The GIL is released while it runs.
        """
