"""Test plugin: counts its executions, to prove that concurrent runners never run a cell twice.

Every fit appends one line ``<task> <method> <train seed> <pid>`` to the file named by the
environment variable ``LEARNSIM_TEST_COUNTER`` (under an exclusive flock, so lines of
concurrent workers never interleave), then sleeps ``seconds`` so that runs of concurrent
runners overlap in time.
The policy is SUMO's Krauss model, so the run finishes like CFM-default.
"""

from __future__ import annotations

import fcntl
import os
import time
from dataclasses import dataclass

from benchmark.api import FitContext, Method, SumoModel

COUNTER_ENV = "LEARNSIM_TEST_COUNTER"


class Counting(Method):
    name = "Test-Counting"
    description = "Test plugin: records each execution in a counter file."
    listed = False

    @dataclass
    class Params:
        seconds: float = 1.0
        """How long fit sleeps (s)."""

    def fit(self, ctx: FitContext) -> None:
        path = os.environ.get(COUNTER_ENV)
        if path:
            with open(path, "a") as fh:
                fcntl.flock(fh, fcntl.LOCK_EX)
                fh.write(f"{ctx.task.id} {self.name} {ctx.seed} {os.getpid()}\n")
                fh.flush()
                fcntl.flock(fh, fcntl.LOCK_UN)
        time.sleep(self.params.seconds)

    def policy(self) -> SumoModel:
        return SumoModel(model="Krauss")
