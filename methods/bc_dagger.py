"""BC-DAgger: behavioural cloning that also learns on the states its own policy visits
(DAgger, Ross et al. 2011), querying the expert's stand-in on them.

A tuned method, not a paper row: it needs an expert it can *ask* what it would do in any
state, which the paper's setting (recorded trajectories) does not have. Here the homogeneous
IDM expert can be asked through its own law on the observation (``IDM-obs``) and the
reward-optimal expert through its policy (``Expert.query_policy``); tasks whose expert cannot
be queried (recorded NGSIM drivers, the heterogeneous IDM population, stochastic Krauss) fail
with that reason. Each round drives the training simulation for one episode with the current
policy (charged to ``sim_steps``), labels every visited state and refits on the aggregate
(benchmark/learners/dagger.py). The policy and its fit are BC's (the same ``features``,
``action``, network and epochs); the number of expert queries is the cost it pays, logged
per round and stored in ``dagger.json``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import torch

from benchmark.api import FitContext, Method, PluginError
from benchmark.experts import expert_for
from benchmark.learners.dagger import ROSS_2011, DaggerResult, fit_dagger
from benchmark.learners.features import check_features
from benchmark.learners.learned import BetaSpeedPolicy, clone, policy_record
from benchmark.tasks import Task


class BCDagger(Method):
    name = "BC-DAgger"
    color = "#98df8a"
    order = 110
    tuned = True
    description = ("BC plus DAgger rounds: the policy drives, the expert's queryable stand-in "
                   "labels the visited states, BC refits on the aggregate (a tuned method).")
    cite = ROSS_2011
    protocols = ("trajectory", "reward-recovery", "dynamics-transfer")
    notes = ("Needs a queryable expert (Expert.query_policy: IDM-obs for the idm expert); "
             "expert queries are its reported cost.")

    @dataclass
    class Params:
        iterations: int = 5
        """DAgger rounds after the first fit (each drives one episode; fewer if the
        sim_steps budget ends first)."""
        epochs: int = 100
        """Passes of the first fit over the demonstrations; each refit takes as many
        gradient steps over the aggregate (fewer passes as it grows)."""
        batch_size: int = 64
        """Minibatch size (BC's)."""
        lr: float = 1e-3
        """Adam learning rate (BC's)."""
        hidden: tuple[int, ...] = (32, 32)
        """Hidden widths of the actor (BC's)."""
        action: str = "accel"
        """Action parameterisation (benchmark/learners/action.py)."""
        eval_mode: str = "mode"
        """How the policy acts in evaluation: "mode", "mean" or "sample"."""
        features: str = "kinematic"
        """Policy input (benchmark/learners/features.py)."""

    smoke = {"iterations": 1, "epochs": 2}
    # Each round refits BC once more: at ci two rounds keep a run inside the profile's
    # wall-time cap (a 300 s hz3 fit with 5 rounds took 70 s of CPU).
    profile_params = {"ci": {"iterations": 2}}

    @classmethod
    def unsupported(cls, task: Task) -> str | None:
        """Tasks whose expert cannot be queried are skipped with the reason."""
        expert = expert_for(task)
        if expert.queryable:
            return None
        return (f"BC-DAgger needs an expert it can query; {task.id}'s expert {expert.name!r} "
                "cannot be (recorded, heterogeneous or stochastic drivers)")

    def fit(self, ctx: FitContext) -> None:
        check_features(self.params.features)
        expert = expert_for(ctx.task)
        query = expert.query_policy(ctx.task, ctx.demos, ctx.expert_policy)
        if query is None:
            raise PluginError(
                f"BC-DAgger needs an expert it can query, and task {ctx.task.id}'s expert "
                f"{expert.name!r} cannot be queried (Expert.query_policy returns None: "
                "recorded, heterogeneous or stochastic drivers). Run it on a task whose "
                "expert is 'idm' or 'reward-optimal'.")
        self._lanes = len(ctx.demos.meta["lane_ids"])
        v_max = float(ctx.demos.meta.get("v_max", 11.11))
        self._seed = ctx.seed
        self.net, self.result = fit_dagger(
            ctx, query,
            lambda obs, speeds, scale: clone(obs, speeds, n_lanes=self._lanes, v_max=v_max,
                                             params=self.params, ctx=ctx, log=False,
                                             epoch_scale=scale),
            lambda net: BetaSpeedPolicy(net, mode=self.params.eval_mode, seed=self._seed),
            iterations=self.params.iterations)
        ctx.log({"phase": "dagger", "done": True, **asdict(self.result)})

    def save(self, folder: Path) -> None:
        torch.save(policy_record(self.net), Path(folder) / "model.pt")
        result: DaggerResult = self.result
        (Path(folder) / "dagger.json").write_text(json.dumps(asdict(result), indent=2) + "\n")

    def policy(self) -> BetaSpeedPolicy:
        return BetaSpeedPolicy(self.net, mode=self.params.eval_mode, seed=self._seed)
