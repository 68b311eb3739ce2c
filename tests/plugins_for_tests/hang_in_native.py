"""Test plugin: hangs in fit the way a stuck C extension does (SIGALRM never handled).

It blocks SIGALRM for its thread, then sleeps far beyond any budget: the runner's in-worker
alarm cannot fire, so only the backend's hard deadline (wall_time + grace) can stop it.
"""

from __future__ import annotations

import signal
import time
from dataclasses import dataclass

from benchmark.api import FitContext, Method, SumoModel


class HangInNative(Method):
    name = "Test-HangInNative"
    description = "Test plugin: blocks SIGALRM and hangs in fit."
    listed = False

    @dataclass
    class Params:
        seconds: float = 600.0
        """How long fit hangs (s)."""

    def fit(self, ctx: FitContext) -> None:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})
        time.sleep(self.params.seconds)

    def policy(self) -> SumoModel:  # pragma: no cover - never reached
        return SumoModel(model="Krauss")
