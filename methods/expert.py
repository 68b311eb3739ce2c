"""Expert (reference row): the demonstrations' own driver re-run under the evaluation seed.

It is the upper bound of every trajectory metric and shows each metric's noise floor: for a
deterministic expert (the homogeneous IDM) it scores exactly 0; for a stochastic one (Krauss
with sigma > 0) the seed-to-seed difference.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from benchmark.api import FitContext, Method, Policy
from benchmark.experts import expert_for


class Expert(Method):
    name = "Expert"
    color = "#000000"
    description = ("The expert driver model itself, re-run under the evaluation seed: the "
                   "upper bound and the noise floor of each metric.")
    cite = ""
    reference = True
    role = "expert"
    protocols = ("trajectory", "reward-recovery", "dynamics-transfer")

    @dataclass
    class Params:
        """No parameters."""

    def fit(self, ctx: FitContext) -> None:
        # Whatever the expert is (a SUMO model, a learned policy, recorded drivers), it
        # says how it is re-run (benchmark.experts).
        self._expert_policy = ctx.expert_policy
        self._policy: Policy = expert_for(ctx.task).rerun_policy(ctx.task, ctx.scenario,
                                                                  ctx.expert_policy)

    def policy(self) -> Policy:
        return self._policy

    def warm_start(self) -> Any | None:
        """A learned expert's policy network (dynamics transfer retrains it)."""
        return self._expert_policy
