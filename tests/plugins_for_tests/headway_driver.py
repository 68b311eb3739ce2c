"""Test plugin: a well-behaved SpeedPolicy (keeps a time headway to the leader).

Used to show that adding a method is one new file: the tests copy it into a temporary
methods folder and discovery, the runner and evaluation pick it up with no other change.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from benchmark.api import FitContext, Method
from benchmark.env.core import feature_index


class _Policy:
    def __init__(self, headway: float, n_lanes: int, v_max: float) -> None:
        self.headway, self.v_max = headway, v_max
        self._gap = feature_index("gap", n_lanes)
        self._lim = feature_index("speed_limit", n_lanes)

    def act(self, obs: np.ndarray, ids: list[str]) -> np.ndarray:
        v = np.minimum(obs[:, self._gap] / self.headway, obs[:, self._lim])
        return np.clip(v, 0.0, self.v_max)


class HeadwayDriver(Method):
    name = "Test-Headway"
    description = "Test plugin: constant time headway to the leader."
    protocols = ("trajectory",)
    listed = False

    @dataclass
    class Params:
        headway: float = 2.0
        """Time headway to keep (s)."""

    smoke = {"headway": 2.5}

    def fit(self, ctx: FitContext) -> None:
        self._n_lanes = len(ctx.demos.meta["lane_ids"])
        self._v_max = float(ctx.demos.meta.get("v_max", 11.11))
        ctx.log({"headway": self.params.headway})

    def policy(self) -> _Policy:
        return _Policy(self.params.headway, self._n_lanes, self._v_max)
