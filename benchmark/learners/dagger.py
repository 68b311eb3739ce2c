"""DAgger (Ross, Gordon and Bagnell 2011) for the shared Beta policy: behavioural cloning
that also learns on the states its own policy drives into.

BC fits the expert's states only; in closed loop its small errors take the vehicles to
states the demonstrations never show (too close behind a queue, too fast near a red), where
it has not learned what to do: covariate shift, the error measured in NOTES.md (issue #20:
BC's one-step error against the analytic oracle was 0.60 m/s on the states BC visits itself
against 0.20 on the expert's). DAgger closes the loop:

1. fit the policy on the demonstrations (``bc_rows``: each row with a real next speed);
2. drive the training simulation with the current policy for one episode (every vehicle,
   ceiling or direct control as the task says; the steps are charged to the run's budget);
3. ask the *queryable expert* what it would have commanded in every state visited
   (``Expert.query_policy``: ``IDM-obs`` for the homogeneous IDM expert, the trained policy
   for the reward-optimal one), add those rows to the data set;
4. refit on the aggregate, from the same initial weights, and go to 2.

This is DAgger with ``beta_1 = 1`` (the first policy is the expert's data alone) and
``beta_i = 0`` afterwards, the variant Ross et al. analyse as the simplest that keeps their
guarantee. The number of expert queries is the cost an interactive method pays that BC does
not; it is logged per iteration (``expert_queries``) and stored with the run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from benchmark.learners.learned import bc_rows

ROSS_2011 = """@inproceedings{ross2011reduction,
  title     = {A Reduction of Imitation Learning and Structured Prediction to No-Regret Online Learning},
  author    = {Ross, St{\\'e}phane and Gordon, Geoffrey and Bagnell, Drew},
  booktitle = {Proceedings of the Fourteenth International Conference on Artificial Intelligence and Statistics (AISTATS)},
  pages     = {627--635},
  year      = {2011}
}"""


@dataclass
class DaggerResult:
    """What a DAgger fit did.

    Attributes:
        iterations: Rollout-and-refit rounds completed.
        expert_queries: States labelled by the queryable expert (the method's extra cost).
        demo_rows: Rows from the demonstrations.
        rows: Rows of the final aggregate.
    """

    iterations: int
    expert_queries: int
    demo_rows: int
    rows: int


def fit_dagger(ctx: Any, expert: Any, fit: Callable[[np.ndarray, np.ndarray, float], Any],
               policy_of: Callable[[Any], Any], *, iterations: int,
               max_rollout_steps: int = 0) -> tuple[Any, DaggerResult]:
    """Run DAgger and return the last fitted model and what the fit did.

    Args:
        ctx: The run's :class:`~benchmark.api.FitContext` (demonstrations, budget, envs).
        expert: The queryable expert: ``act(obs, ids) -> speeds`` on raw observations.
        fit: Fits a fresh model to raw ``(obs [N, D], next speeds [N], scale)``, where
            ``scale`` (<= 1) is the share of its epochs to run: every refit gets as many
            gradient steps as the first (the aggregate grows by a round's worth of rows each
            round; at a fixed epoch count a hz1 fit would cost 8x BC's by the fifth round).
        policy_of: The speed policy (``act(obs, ids)``) of a fitted model.
        iterations: Rollout-and-refit rounds after the first fit (fewer if the budget ends).
        max_rollout_steps: Cap on each rollout's steps (0: the profile's horizon).

    Returns:
        ``(model, result)``.
    """
    obs0, speed0 = bc_rows(ctx.demos)
    data_obs: list[np.ndarray] = [np.asarray(obs0, dtype=np.float32)]
    data_act: list[np.ndarray] = [np.asarray(speed0, dtype=np.float32)]
    model = fit(data_obs[0], data_act[0], 1.0)
    queries = done = 0
    rows = len(data_act[0])
    steps_cap = max_rollout_steps or ctx.horizon_steps
    for it in range(iterations):
        left = ctx.budget - ctx.sim_steps_used - 1  # a reset costs a step too
        if left <= 1:
            break
        visited = _rollout(ctx, policy_of(model), seed=int(ctx.seed) + 1 + it,
                           steps=min(steps_cap, left))
        if len(visited) == 0:
            break
        labels = np.asarray(expert.act(visited, []), dtype=np.float32).reshape(-1)
        queries += len(visited)
        data_obs.append(visited)
        data_act.append(labels)
        rows += len(labels)
        model = fit(np.concatenate(data_obs), np.concatenate(data_act), len(data_act[0]) / rows)
        done = it + 1
        ctx.log({"phase": "dagger", "iteration": done, "visited_rows": len(visited),
                 "expert_queries": queries, "rows": rows,
                 "sim_steps_used": int(ctx.sim_steps_used)})
        ctx.progress(done / max(iterations, 1))
    return model, DaggerResult(done, queries, len(data_act[0]), rows)


def _rollout(ctx: Any, policy: Any, *, seed: int, steps: int) -> np.ndarray:
    """The observations of every vehicle on every step of ``steps`` steps driven by
    ``policy`` in the run's training simulation."""
    env = ctx.make_env(seed=seed)
    seen: list[np.ndarray] = []
    try:
        ids, obs = env.reset(seed=seed)
        for _ in range(steps):
            if env.done:
                break
            act = np.zeros(0)
            if len(ids):
                seen.append(np.array(obs, dtype=np.float32, copy=True))
                act = np.asarray(policy.act(obs, list(ids)), dtype=np.float64)
            b = env.step(act)
            ids, obs = b.ids, b.obs
    finally:
        env.close()
    width = ctx.demos.obs.shape[1]
    return np.concatenate(seen) if seen else np.zeros((0, width), dtype=np.float32)
