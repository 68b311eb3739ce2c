"""The ``reward-optimal`` expert of the reward protocols (paper Sec. 5.3 and 5.4): a policy
trained on the hand-crafted reward, once per dataset, horizon and control, then cached.

This module is the expert's declaration, which the registry imports whenever tasks are
validated; its training and caching (:mod:`benchmark.learners.reward_expert`, with torch)
are imported by the methods below only when the expert is used, so that validating or
listing tasks stays a fraction of a second instead of loading torch (about 2 s).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmark.demos import Demonstrations
from benchmark.experts.base import Expert
from benchmark.scenario import Scenario
from benchmark.tasks import Task


@dataclass(frozen=True)
class RewardOptimalExpert(Expert):
    """A PS-TRPO policy trained on the hand-crafted reward."""

    def policy(self, task: Task, horizon: float, seed: int, *,
               scenario: Scenario) -> tuple[Any, dict[str, Any]]:
        """The trained policy (a ``BetaPolicy``) and its record (trained once, cached)."""
        from benchmark.learners.reward_expert import learned_expert  # torch: see the module doc

        return learned_expert(task, horizon, seed, scenario=scenario)

    def rerun_policy(self, task: Task, scenario: Scenario,
                     expert_policy: Any) -> Any:
        """The trained policy drives, by its mode."""
        return _mode_policy(task, expert_policy)

    @property
    def queryable(self) -> bool:
        """True: the trained policy can be asked."""
        return True

    def query_policy(self, task: Task, demos: Demonstrations, expert_policy: Any) -> Any:
        """The trained policy itself, by its mode (what the demonstrations recorded)."""
        return _mode_policy(task, expert_policy)

    def demonstrations(self, task: Task, horizon: float, seed: int, *, scenario: Scenario,
                       cache: Path | None = None) -> Demonstrations:
        """The policy's own run, by its mode, recorded."""
        from benchmark.learners.reward_expert import learned_expert_demos  # torch: module doc

        return learned_expert_demos(task, horizon, seed, scenario=scenario)


EXPERTS: list[Expert] = [
    RewardOptimalExpert(
        "reward-optimal", kind="reward-optimal", model="policy",
        description="PS-TRPO policy trained on the hand-crafted reward (paper Sec. 5.3).",
    ),
]


def _mode_policy(task: Task, expert_policy: Any) -> Any:
    """The trained expert policy acting by its mode."""
    from benchmark.learners.learned import BetaSpeedPolicy  # torch: see the module doc

    if expert_policy is None:
        raise ValueError(f"task {task.id}: the reward-optimal expert's policy was not built")
    return BetaSpeedPolicy(expert_policy)
