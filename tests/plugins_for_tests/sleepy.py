"""Test plugin: sleeps in fit, far beyond a small wall_time (the run must time out).

It swallows every ``Exception`` while it waits, as a method that tolerates failing trials
would: the runner's timeout must still stop it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from benchmark.api import FitContext, Method, SumoModel


class Sleepy(Method):
    name = "Test-Sleepy"
    description = "Test plugin: sleeps in fit."
    listed = False

    @dataclass
    class Params:
        seconds: float = 120.0
        """How long fit sleeps (s)."""

    def fit(self, ctx: FitContext) -> None:
        deadline = time.monotonic() + self.params.seconds
        while time.monotonic() < deadline:
            try:
                time.sleep(0.05)
            except Exception:  # noqa: BLE001 - deliberately broad: must not stop a timeout
                pass

    def policy(self) -> SumoModel:  # pragma: no cover - never reached
        return SumoModel(model="Krauss")
