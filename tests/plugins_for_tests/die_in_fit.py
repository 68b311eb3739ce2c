"""Test plugin: its worker process dies in fit (SIGKILL to itself, as the OOM killer would).

Nothing in the worker can record that: the backend must notice the dead worker and the sweep
must record the run as failed, with the reason, and go on.
"""

from __future__ import annotations

import os
import signal
from dataclasses import dataclass

from benchmark.api import FitContext, Method, SumoModel


class DieInFit(Method):
    name = "Test-DieInFit"
    description = "Test plugin: the worker process kills itself in fit."
    listed = False

    @dataclass
    class Params:
        """No parameters."""

    def fit(self, ctx: FitContext) -> None:
        os.kill(os.getpid(), signal.SIGKILL)

    def policy(self) -> SumoModel:  # pragma: no cover - never reached
        return SumoModel(model="Krauss")
