"""Expert-population (reference row): the noise floor of a heterogeneous expert.

The Expert row re-runs the demonstrations' driver under another SUMO seed. For the
heterogeneous IDM (``idm-hetero``) that changes nothing: its per-vehicle parameters are drawn
once from the expert's fixed ``population_seed`` and its sigma is 0, so the Expert row scores
exactly 0 and says nothing about how far two equally realistic populations lie apart. This
row draws the population again, from the same distributions under a seed derived from the
run's, and lets SUMO drive it: other drivers of the same kind. Its realism distances and RMSE
are the floor a learned simulator of that population cannot be expected to beat (issue #26:
"the same metric between two expert runs that differ only in a seed").

It runs only on tasks whose expert is a heterogeneous SUMO population; elsewhere the Expert
row is already the floor, and the planner skips this one with that reason.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

from benchmark.api import FitContext, Method, Policy, SumoModel
from benchmark.experts import expert_for
from benchmark.experts.sumo_model import SumoModelExpert, expert_route_file
from benchmark.tasks import Task


class ExpertPopulation(Method):
    name = "Expert-population"
    color = "#555555"
    description = ("The heterogeneous expert's population drawn again from its own "
                   "distributions (a seed derived from the run's) and driven by SUMO: the "
                   "noise floor between two equally realistic populations.")
    cite = ""
    notes = "No learning and no simulation during fit: uses none of the sim_steps budget."
    reference = True
    role = "reference"
    noise_floor = True
    protocols = ("trajectory",)
    order = 1

    @dataclass
    class Params:
        """No parameters."""

    @classmethod
    def unsupported(cls, task: Task) -> str | None:
        expert = expert_for(task)
        if isinstance(expert, SumoModelExpert) and expert.hetero:
            return None
        return (f"the expert {expert.name!r} is not a heterogeneous population: its noise "
                "floor is the Expert row")

    def fit(self, ctx: FitContext) -> None:
        expert = expert_for(ctx.task)
        if not isinstance(expert, SumoModelExpert) or not expert.hetero:
            raise ValueError(self.unsupported(ctx.task))
        # A population seed of the run's own (never the expert's: that is the Expert row).
        pop = int(ctx.rng.integers(1, 2**31 - 1))
        if pop == expert.population_seed:
            pop += 1
        self.population_seed = pop
        variant = dataclasses.replace(expert, name=f"{expert.name}-pop{pop}", population_seed=pop)
        self._policy = SumoModel(model="expert",
                                 route_file=expert_route_file(ctx.scenario, variant))
        ctx.progress(1.0)

    def policy(self) -> Policy:
        return self._policy

    def save(self, folder: Path) -> None:
        """The population seed this run drew its drivers from."""
        (folder / "population.json").write_text(
            json.dumps({"population_seed": self.population_seed}) + "\n")
