"""Test plugin: starts a subprocess that holds ``mb`` MiB for a while, then uses Krauss.

The run's manifest must report the subprocess's peak (``max_rss_children_mb``) apart from the
worker's own (``max_rss_mb``).
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass

from benchmark.api import FitContext, Method, SumoModel

_CHILD = """
import sys, time
block = bytearray({mb} * 1024 * 1024)
for i in range(0, len(block), 4096):
    block[i] = 1  # touch every page, so it is resident
time.sleep({hold})
"""


class MemoryChild(Method):
    name = "Test-MemoryChild"
    description = "Test plugin: a subprocess allocates memory in fit."
    listed = False

    @dataclass
    class Params:
        mb: int = 600
        """MiB the subprocess allocates and touches."""
        hold: float = 1.5
        """Seconds it holds them (long enough to be sampled)."""

    def fit(self, ctx: FitContext) -> None:
        code = _CHILD.format(mb=self.params.mb, hold=self.params.hold)
        subprocess.run([sys.executable, "-c", code], check=True)

    def policy(self) -> SumoModel:
        return SumoModel(model="Krauss")
