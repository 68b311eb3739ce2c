"""What an expert is: the driver behind a task's demonstrations, as one object per name.

An :class:`Expert` says what kind of expert it is (which protocols can use it), checks a
task that names it, gives the route files of its runs, and records (or loads) its
demonstrations. The registry (:mod:`benchmark.experts`) collects every module of this
folder that defines ``EXPERTS``, a list of instances.
"""

from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from benchmark.versioning import closure_hash

if TYPE_CHECKING:
    from benchmark.api import Policy
    from benchmark.demos import Demonstrations
    from benchmark.scenario import Scenario
    from benchmark.tasks import Task

#: Kinds of experts. A protocol names the kind it needs (``Protocol.expert_kind``):
#: ``imitation`` experts drive as people (or car-following models) do and are imitated;
#: a ``reward-optimal`` expert optimises a known reward, which its protocols score.
EXPERT_KINDS: tuple[str, ...] = ("imitation", "reward-optimal")


@dataclass(frozen=True)
class Expert:
    """A driver that produces a task's demonstrations.

    Attributes:
        name: Identifier used in tasks.yaml.
        kind: One of :data:`EXPERT_KINDS`.
        model: What drives: a SUMO ``carFollowModel`` ("IDM", "Krauss"), "policy" for a
            learned expert, or "data" for recorded trajectories.
        description: One line for listings and reports.
    """

    name: str
    kind: str
    model: str
    description: str = ""

    @property
    def is_sumo_model(self) -> bool:
        """True if SUMO's own car-following model drives the expert's runs."""
        return False

    @property
    def queryable(self) -> bool:
        """True if :meth:`query_policy` can label states (an interactive learner may run)."""
        return False

    @property
    def is_learned(self) -> bool:
        """True for a learned policy (``model == "policy"``): built with torch, once per task."""
        return self.model == "policy"

    def definition(self) -> dict[str, Any]:
        """Everything that defines the expert's driving (hashed into cache keys)."""
        return {"name": self.name, "model": self.model}

    def spec_hash(self) -> str:
        """Hash of the full definition (cache key of its route files and demonstrations)."""
        blob = json.dumps(self.definition(), sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:12]

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for manifests."""
        return {**self.definition(), "kind": self.kind, "description": self.description}

    def module_file(self) -> Path:
        """The file that defines this expert."""
        return Path(sys.modules[type(self).__module__].__file__ or "")

    def code_hash(self) -> str:
        """Hash of the code that makes this expert's demonstrations: its module's import
        closure (:mod:`benchmark.versioning`)."""
        return closure_hash(self.module_file())

    # -- tasks -------------------------------------------------------------------------------

    def check(self, task: Task) -> list[tuple[str, str]]:
        """Problems of a task that names this expert, as ``(message, field)`` pairs."""
        return []

    def unavailable_reason(self, task: Task) -> str:
        """Why a task with this expert cannot run here ("" if it can), e.g. missing data."""
        return ""

    # -- runs --------------------------------------------------------------------------------

    def route_file(self, task: Task, scenario: Scenario) -> Path | None:
        """The routes of the expert's own run (its vehicle types), or None when a policy
        drives on the base routes."""
        return None

    def base_route_file(self, task: Task, scenario: Scenario) -> Path:
        """The vehicles every run of the task simulates (default: the scenario's flow)."""
        return Path(scenario.route_file)

    def demonstrations(self, task: Task, horizon: float, seed: int, *, scenario: Scenario,
                       cache: Path | None = None) -> Demonstrations:
        """The task's demonstrations at a horizon: recorded once, cached, validated on load."""
        raise NotImplementedError

    def policy(self, task: Task, horizon: float, seed: int, *,
               scenario: Scenario) -> tuple[Any, dict[str, Any]] | None:
        """A learned expert's policy and its record (None for other experts): the Expert row
        drives with it, and it is built once per task before the runs (``prepare``)."""
        return None

    def query_policy(self, task: Task, demos: Demonstrations,
                     expert_policy: Any) -> Any | None:
        """A policy of the observation that labels any state as this expert would drive it:
        what an interactive learner (``BC-DAgger``) may query on the states its own policy
        visits. None (the default) means the expert cannot be queried (recorded drivers,
        a heterogeneous or stochastic model); such learners then fail with that reason.

        Args:
            task: The task.
            demos: Its demonstrations (their ``meta`` gives the lane one-hot's width and
                v_max).
            expert_policy: The learned expert's policy (``FitContext.expert_policy``), or None.
        """
        return None

    def rerun_policy(self, task: Task, scenario: Scenario, expert_policy: Any) -> Policy:
        """What drives the Expert row: the expert itself, re-run under the evaluation seed.

        Args:
            task: The task.
            scenario: Its built scenario.
            expert_policy: The learned expert's policy (``FitContext.expert_policy``), or None.
        """
        raise NotImplementedError(f"expert {self.name!r} cannot be re-run")
