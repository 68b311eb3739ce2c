"""A protocol that lives outside the repository's protocol folder, for the registry tests:
adding a protocol is this one file plus the tasks that use it (``tests/contract/test_registries.py``).

It scores how far the mean speed of the policy's run is from the demonstrations' mean speed,
and brings its two metrics with it (``Protocol.metrics``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from benchmark.evaluate import rollout
from benchmark.metric_registry import MetricSpec
from benchmark.protocols.base import Evaluation, Protocol, ProtocolRun


@dataclass(frozen=True)
class MeanSpeedProtocol(Protocol):
    """|mean speed of the run - mean speed of the demonstrations|."""

    def evaluate(self, run: ProtocolRun) -> Evaluation:
        sim, _ = rollout(run.task, run.profile.horizon, run.policy, run.eval_seed,
                         scenario=run.scenario)
        speeds = sim.log.arrays()["speed"]
        ours = float(np.mean(speeds)) if len(speeds) else 0.0
        theirs = float(np.mean(run.ctx.demos.speed)) if run.ctx.demos.n_rows else 0.0
        return Evaluation({type(run.method).name: {"mean_speed_gap": abs(ours - theirs),
                                                   "mean_speed": ours}}, sim.stats.steps)


PROTOCOL = MeanSpeedProtocol(
    name="mean-speed",
    title="Mean speed",
    order=90,
    summary="Distance of the run's mean speed from the demonstrations' (a registry test).",
    expert_kind="imitation",
    expert_note="it compares with a driver's recorded speeds",
    same_methods_as="trajectory",  # every trajectory method can be scored by it
    metrics=(
        MetricSpec("mean_speed_gap", "|mean speed gap|", "m/s", "min",
                   "Absolute difference of the run's and the demonstrations' mean speeds.",
                   ".3f"),
        MetricSpec("mean_speed", "mean speed", "m/s", "none",
                   "Mean speed over every vehicle-step of the run.", ".2f"),
    ),
)
