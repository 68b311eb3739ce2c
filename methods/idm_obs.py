"""IDM-obs (reference row): the expert's own IDM law computed from the observation features.

It is the best a learner of this observation can do when the expert is the homogeneous IDM
driver: ``benchmark.oracles.idm_on_observation`` applies the ``idm`` expert's constants
(a=2, b=2.5, T=1.2 s, s0=2.5 m, delta=4) to the 11 physical features, treating a red (or a
yellow it can still stop for) as a stopped obstacle at the stop line. Where it misses the
expert, the observation misses something (see its one-step error by state class, which the
harness scores for every speed policy).

On the reward protocols the expert is not an IDM driver but a policy trained on the
hand-crafted reward, which in effect keeps its start, a one-step lookahead maximiser of the
reward (``benchmark.learners.reward_rl.lookahead_prior``): there this row drives by that prior, the
same oracle role. In dynamics transfer it is applied directly ("IDM-obs (D)") with the prior
of the training dynamics, as a policy that cannot retrain.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from benchmark.api import FitContext, Method
from benchmark.experts import expert_for
from benchmark.learners.reward_rl import lookahead_prior
from benchmark.oracles import IdmObsPolicy, IdmParams


class _PriorPolicy:
    def __init__(self, prior: Any) -> None:
        self.prior = prior

    def act(self, obs: np.ndarray, ids: list[str]) -> np.ndarray:
        return np.asarray(self.prior(obs), dtype=np.float64)


class IdmObs(Method):
    name = "IDM-obs"
    description = ("The expert's own law computed from the observation features (IDM; on the "
                   "reward protocols the expert's lookahead prior): the best a learner of this "
                   "observation can do (an oracle, not a method).")
    cite = ""
    reference = True
    protocols = ("trajectory", "reward-recovery", "dynamics-transfer")
    notes = "No learning and no simulation: uses none of the sim_steps budget."

    @dataclass
    class Params:
        accel: float = 2.0
        """IDM maximum acceleration a (m/s^2); the idm expert's."""
        decel: float = 2.5
        """IDM comfortable deceleration b (m/s^2)."""
        tau: float = 1.2
        """IDM desired time headway T (s)."""
        min_gap: float = 2.5
        """IDM standstill gap s0 (m)."""
        delta: float = 4.0
        """IDM free-road exponent."""

    def fit(self, ctx: FitContext) -> None:
        d = ctx.demos
        self._n_lanes = len(d.meta["lane_ids"])
        self._v_max = float(d.meta.get("v_max", 11.11))
        self._step = float(ctx.task.step_length)
        self._prior = None
        if expert_for(ctx.task).kind == "reward-optimal":
            self._prior = lookahead_prior(d.obs.shape[1], ctx.task.dynamics, self._step,
                                          self._v_max)
        p = self.params
        self._idm = IdmParams(accel=p.accel, decel=p.decel, tau=p.tau, min_gap=p.min_gap,
                              delta=p.delta, emergency_decel=float(ctx.task.dynamics.decel))
        # Its one-step error on the demonstrations is scored by the harness, as for every
        # speed policy (onestep_* metrics).
        ctx.progress(1.0)

    def policy(self) -> IdmObsPolicy | _PriorPolicy:
        if self._prior is not None:
            return _PriorPolicy(self._prior)
        return IdmObsPolicy(self._n_lanes, self._v_max, self._step, self._idm)
