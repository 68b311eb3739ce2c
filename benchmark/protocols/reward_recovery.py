"""The reward-recovery protocol (paper Sec. 5.3, Table 2): score a policy by the true reward.

The expert optimises a known reward (the ``reward-optimal`` expert,
:mod:`benchmark.experts.reward_optimal`); a method learns from its demonstrations, and its
policy is scored by the mean hand-crafted reward r-bar (per vehicle averaged over its time in
the network, then over vehicles; higher is better). For methods that learn a reward
(:meth:`benchmark.api.Method.learned_reward`), also the Spearman rank correlation between
learned and true reward over the states the expert visits, and a speed x gap grid of both
(``artifacts/reward_grid.npz``, drawn by the report).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from benchmark.env.core import feature_index
from benchmark.evaluate import with_one_step
from benchmark.protocols.base import Evaluation, PaperTable, Protocol, ProtocolRun
from benchmark.reward import evaluate_reward, handcrafted_reward


@dataclass(frozen=True)
class RewardRecoveryProtocol(Protocol):
    """Mean true reward of the method's policy under the training dynamics."""

    def evaluate(self, run: ProtocolRun) -> Evaluation:
        """One rollout scored by the hand-crafted reward; a learned reward is compared too."""
        task, method, name = run.task, run.method, type(run.method).name
        m = evaluate_reward(task, run.profile.horizon, run.policy, run.eval_seed,
                            task.dynamics, scenario=run.scenario)
        steps = int(m.pop("sim_steps", 0.0))
        if method.learns_reward():
            m["reward_rank_correlation"] = reward_rank_correlation(method.learned_reward,
                                                                   run.ctx.demos)
            grid = reward_grid(method.learned_reward, run.ctx.demos)
            # numpy's stub: mypy matches a **dict of arrays against savez_compressed's
            # `allow_pickle: bool` too; the keys here are array names.
            np.savez_compressed(Path(run.ctx.workdir) / "reward_grid.npz",
                                **grid)  # type: ignore[arg-type]
        rows = with_one_step({name: m}, {name: run.policy}, run.ctx.demos)
        return Evaluation(rows, steps)


def reward_rank_correlation(learned: Callable[[np.ndarray], np.ndarray], demos: Any) -> float:
    """Spearman rank correlation of learned and true reward over the expert's states."""
    from scipy.stats import spearmanr  # 1.3 s to import: only where a learned reward is scored

    n_lanes = len(demos.meta["lane_ids"])
    obs = np.asarray(demos.obs)
    true = handcrafted_reward(obs, n_lanes)
    got = np.asarray(learned(obs), dtype=np.float64).reshape(-1)
    if np.std(got) == 0 or np.std(true) == 0:
        return float("nan")
    return float(spearmanr(got, true).statistic)


def reward_grid(learned: Callable[[np.ndarray], np.ndarray] | None, demos: Any,
                speeds: np.ndarray | None = None, gaps: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Learned and true reward over speed x gap; other features at a typical following state.

    Defaults: the median observation of the expert's following (non-leader, green-signal)
    states; the leader's speed is that state's, the signal green. Speeds 0..11 m/s, gaps
    0..60 m.
    """
    n_lanes = len(demos.meta["lane_ids"])
    obs = np.asarray(demos.obs)
    fi = lambda name: feature_index(name, n_lanes)  # noqa: E731
    following = (obs[:, fi("is_leader")] < 0.5) & (obs[:, fi("signal")] >= 1.0)
    base_rows = obs[following] if following.any() else obs
    base = np.median(base_rows, axis=0).astype(np.float32)
    lane = int(np.argmax(base_rows[:, :n_lanes].sum(axis=0))) if n_lanes else 0
    base[:n_lanes] = 0.0
    if n_lanes:
        base[lane] = 1.0
    base[fi("is_leader")] = 0.0
    base[fi("signal")] = 1.0
    speeds = np.linspace(0.0, 11.0, 23) if speeds is None else speeds
    gaps = np.linspace(0.0, 60.0, 31) if gaps is None else gaps
    vv, gg = np.meshgrid(speeds, gaps, indexing="ij")
    grid = np.repeat(base[None, :], vv.size, axis=0)
    grid[:, fi("speed")] = vv.ravel()
    grid[:, fi("gap")] = gg.ravel()
    out = {"speeds": speeds, "gaps": gaps,
           "true": handcrafted_reward(grid, n_lanes).reshape(vv.shape),
           "leader_speed": np.array(float(base[fi("leader_speed")]))}
    if learned is not None:
        out["learned"] = np.asarray(learned(grid), dtype=np.float64).reshape(vv.shape)
    return out


PROTOCOL = RewardRecoveryProtocol(
    name="reward-recovery",
    title="Reward recovery",
    order=20,
    summary=("The expert optimises a known reward; scored by the true reward the learned "
             "policy achieves (paper Table 2)."),
    expert_kind="reward-optimal",
    expert_note="it scores the true reward that expert optimises",
    table=PaperTable(
        2, "table2_reward_recovery.tex", "tab:learnsim-reward-recovery",
        ("mean_reward",), False,
        "Reward recovery (paper Table 2): reward achieved under the hand-crafted reward "
        "function; a higher reward indicates better imitation of the expert.",
    ),
    figures=("reward_heatmaps", "expert_quality"),
)
