"""Test plugin: a SpeedPolicy that returns a speed far above v_max for one vehicle.

The first vehicle it sees is poisoned; its id is written to ``artifacts/poisoned.txt`` so the
test can check that the failure message names that vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from benchmark.api import FitContext, Method

BAD_VALUE = 1000.0  # m/s, far above any v_max


class _Policy:
    def __init__(self, workdir: Path) -> None:
        self.workdir = workdir
        self.target: str | None = None

    def act(self, obs: np.ndarray, ids: list[str]) -> np.ndarray:
        a = np.full(len(ids), 1.0)
        if self.target is None and ids:
            self.target = ids[0]
            (self.workdir / "poisoned.txt").write_text(self.target)
        if self.target in ids:
            a[ids.index(self.target)] = BAD_VALUE
        return a


class OutOfRangeActions(Method):
    name = "Test-OutOfRange"
    description = "Test plugin: out-of-range action for one vehicle."
    listed = False

    @dataclass
    class Params:
        """No parameters."""

    def fit(self, ctx: FitContext) -> None:
        self._workdir = Path(ctx.workdir)

    def policy(self) -> _Policy:
        return _Policy(self._workdir)
