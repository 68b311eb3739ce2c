"""Template: copy this file to ``methods/<your_method>.py`` to add a method.

One file, one class. The harness discovers it by path, runs it on every task of the
protocols it lists, evaluates its policy and renders it into every table; nothing else needs
to change. This template is a working (if naive) method, a constant-time-headway driver
whose headway is fitted to the demonstrations by least squares, so the contract suite runs
it like any other plugin. ``listed = False`` keeps it out of default sweeps.

Contract (``benchmark/api.py``; import only from ``benchmark``, never from another plugin:
shared learner code lives in ``benchmark/learners/``):
    * ``fit(ctx)``: learn from ``ctx.demos`` (arrays of observations, actions, positions,
      speeds); ``ctx.make_env()`` gives a controlled simulation whose steps count against
      ``ctx.budget``; ``ctx.log({...})`` records diagnostics, ``ctx.progress(frac)`` the bar.
    * ``policy()``: a ``SpeedPolicy`` (``act(obs, ids) -> speeds``) or a ``SumoModel``.
    * ``save(folder)`` (optional): write what was learned into the run's artifacts.

Optional hooks, each with a default on ``Method`` (override only what applies):
    * ``learned_reward(obs, act=None) -> rewards``: for a method that learns a reward. The
      reward-recovery protocol scores its rank correlation with the true reward; dynamics
      transfer retrains a policy on it. ``Method.learns_reward()`` says whether you did.
    * ``warm_start() -> BetaPolicy | None``: the policy network dynamics-transfer retraining
      starts from (e.g. ``benchmark.learners.adversarial.AdversarialMethod`` returns its
      generator).
    * ``reference = True`` and ``role = "reference"`` (or ``"expert"`` for the demonstrations'
      own driver): a reference row, shown apart and never "best".
    * ``order`` (place in tables and figures, lower first) and ``color`` (figures).
    * ``smoke = {...}`` and ``profile_params = {"ci": {...}}``: parameter overrides per profile
      (names are checked against ``Params``).
    * ``listed = False``: out of default sweeps (still tested), as this template is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from benchmark.api import FitContext, Method
from benchmark.env.core import feature_index


class _HeadwayPolicy:
    def __init__(self, headway: float, n_lanes: int, v_max: float) -> None:
        self.headway, self.v_max = headway, v_max
        self._gap = feature_index("gap", n_lanes)
        self._lim = feature_index("speed_limit", n_lanes)
        self._sig = feature_index("signal", n_lanes)
        self._sd = feature_index("signal_distance", n_lanes)

    def act(self, obs: np.ndarray, ids: list[str]) -> np.ndarray:
        # ALGO LOGIC: drive at the speed that keeps `headway` seconds to the leader, and stop
        # for a red or yellow signal ahead.
        v = np.minimum(obs[:, self._gap] / self.headway, obs[:, self._lim])
        stop = (obs[:, self._sig] < 1.0) & (obs[:, self._sd] < 30.0)
        v = np.where(stop, np.minimum(v, np.maximum(obs[:, self._sd] - 2.0, 0.0) / 3.0), v)
        return np.clip(v, 0.0, self.v_max)


class TemplateHeadway(Method):
    name = "Template-Headway"
    description = "Constant-time-headway driver fitted by least squares (the copy-me template)."
    cite = ""
    notes = "Example plugin; not part of the benchmark's default method set."
    protocols = ("trajectory",)
    listed = False
    order = 100  # the default; a lower number lists the method earlier
    color = ""  # "" picks a stable colour from the name

    @dataclass
    class Params:
        min_headway: float = 0.5
        """Smallest headway considered (s)."""
        max_headway: float = 4.0
        """Largest headway considered (s)."""

    smoke = {"max_headway": 3.0}

    def fit(self, ctx: FitContext) -> None:
        d = ctx.demos
        m = len(d.meta["lane_ids"])
        gap = d.obs[:, feature_index("gap", m)]
        follower = d.obs[:, feature_index("is_leader", m)] < 0.5
        v = d.action[follower]
        g = gap[follower]
        moving = v > 1.0
        # Least squares for g = h * v over following, moving vehicles.
        h = float(np.sum(g[moving] * v[moving]) / max(np.sum(v[moving] ** 2), 1e-9)) if moving.any() else 2.0
        self.headway = float(np.clip(h, self.params.min_headway, self.params.max_headway))
        self._n_lanes, self._v_max = m, float(d.meta.get("v_max", 11.11))
        ctx.log({"headway": self.headway})
        ctx.progress(1.0)

    def policy(self) -> _HeadwayPolicy:
        return _HeadwayPolicy(self.headway, self._n_lanes, self._v_max)
