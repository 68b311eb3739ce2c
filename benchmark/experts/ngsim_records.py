"""The ``ngsim`` expert: the real drivers of the NGSIM Lankershim records (model ``"data"``).

Not a SUMO model: the records are mapped onto the LA net and replayed at their 0.1 s frames
by :mod:`benchmark.ngsim_map`, which this expert delegates to. Its tasks run only where the
NGSIM file is (``LEARNSIM_NGSIM_CSV``); elsewhere their reason says how to get it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmark.demos import Demonstrations
from benchmark.experts.base import Expert
from benchmark.ngsim_map import (
    ngsim_demonstrations,
    ngsim_expert_policy,
    ngsim_route_file,
    ngsim_task_unavailable_reason,
    task_base_route_file,
)
from benchmark.scenario import Scenario
from benchmark.tasks import NGSIM_DATASETS, NGSIM_STEP_LENGTH, Task


def _alternatives(names: tuple[str, ...]) -> str:
    quoted = [repr(n) for n in names]
    return quoted[0] if len(quoted) == 1 else ", ".join(quoted[:-1]) + " or " + quoted[-1]


@dataclass(frozen=True)
class NgsimExpert(Expert):
    """Recorded drivers, replayed."""

    def check(self, task: Task) -> list[tuple[str, str]]:
        """The records are real trajectories on one net at one frame rate: they are replayed
        only at their 0.1 s frames, on the LA net."""
        out = []
        if task.dataset not in NGSIM_DATASETS:
            out.append((f"expert 'ngsim' needs dataset {_alternatives(NGSIM_DATASETS)} (the "
                        f"NGSIM Lankershim records are mapped onto that net only), not "
                        f"{task.dataset!r}", "expert"))
        if not math.isclose(task.step_length, NGSIM_STEP_LENGTH, rel_tol=0.0, abs_tol=1e-9):
            out.append((f"expert 'ngsim' replays NGSIM frames of {NGSIM_STEP_LENGTH:g} s: "
                        f"step_length must be {NGSIM_STEP_LENGTH:g}, not {task.step_length:g}",
                        "step_length"))
        return out

    def unavailable_reason(self, task: Task) -> str:
        """The download help where the NGSIM file is missing."""
        return ngsim_task_unavailable_reason(task)

    def route_file(self, task: Task, scenario: Scenario) -> Path:
        """The routes of the mapped NGSIM tracks (one vehicle per track)."""
        return ngsim_route_file(scenario)

    def base_route_file(self, task: Task, scenario: Scenario) -> Path:
        """The recorded vehicles replace the scenario's flow for every run of the task."""
        return task_base_route_file(task, scenario)

    def demonstrations(self, task: Task, horizon: float, seed: int, *, scenario: Scenario,
                       cache: Path | None = None) -> Demonstrations:
        """The records replayed in SUMO and recorded (cached by :mod:`benchmark.ngsim_map`)."""
        return ngsim_demonstrations(task, horizon, seed, scenario=scenario, cache=cache)

    def rerun_policy(self, task: Task, scenario: Scenario, expert_policy: Any) -> Any:
        """The replay of every vehicle's recorded speeds."""
        return ngsim_expert_policy(scenario)


EXPERTS: list[Expert] = [
    NgsimExpert(
        "ngsim", kind="imitation", model="data",
        description=("The recorded drivers of NGSIM Lankershim (16 June 2005, 0.1 s), "
                     "mapped onto the LA net and replayed (benchmark/ngsim_map/)."),
    ),
]
