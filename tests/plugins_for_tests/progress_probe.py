"""Test plugin: reports progress in fit and waits until the sweep has seen it.

fit reports a bad value (which must be ignored), then half of fit done, then waits (up to
``wait`` s) for a ``.repK.seen`` file beside its run folder: the test's ``on_tick`` writes
it once it has read the note ``fit 50%``. So the test checks the mechanism by a handshake,
never by racing a clock. What the plugin saw goes to ``artifacts/seen.txt``.
The policy is SUMO's Krauss model (on the toy simulation, its stand-in).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from benchmark.api import FitContext, Method, SumoModel


class ProgressProbe(Method):
    name = "Test-ProgressProbe"
    description = "Test plugin: reports progress and waits for the sweep to see it."
    listed = False

    @dataclass
    class Params:
        wait: float = 120.0
        """Longest wait for the sweep's acknowledgement (s)."""

    def fit(self, ctx: FitContext) -> None:
        ctx.progress("half")  # type: ignore[arg-type]  # a bad value: ignored, never fatal
        ctx.progress(0.5)
        tmp = ctx.workdir.parent  # results/<profile>/<task>/<method>/.repK.tmp-<id>
        rep = tmp.name[1:].split(".tmp-")[0]
        seen = tmp.parent / f".{rep}.seen"
        deadline = time.monotonic() + self.params.wait
        while not seen.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        (ctx.workdir / "seen.txt").write_text("yes" if seen.exists() else "no")
        ctx.progress(1.0)

    def policy(self) -> SumoModel:
        return SumoModel(model="Krauss")
