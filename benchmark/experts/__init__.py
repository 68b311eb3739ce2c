"""Experts: the drivers behind the demonstrations, one module per kind, found by the registry.

Every module of this folder that defines ``EXPERTS`` (a list of
:class:`~benchmark.experts.base.Expert`) adds its entries; so does every file or folder
listed in ``LEARNSIM_EXPERT_PATH`` (``os.pathsep``-separated). Adding an expert is one new
file here (or on that path) plus the tasks that name it in ``tasks.yaml``:

* :mod:`~benchmark.experts.sumo_model` -- SUMO car-following models (``idm``, ``idm-hetero``,
  ``krauss-sanity``);
* :mod:`~benchmark.experts.reward_optimal` -- the policy trained on the hand-crafted reward;
* :mod:`~benchmark.experts.ngsim_records` -- the recorded NGSIM Lankershim drivers.

The entry modules are imported on first use, not when this package is, so that importing
the task models stays free of SUMO and torch.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from benchmark.demos import Demonstrations
from benchmark.env.make import build
from benchmark.experts.base import EXPERT_KINDS, Expert
from benchmark.registry import RegistryError, entry_modules, lookup
from benchmark.scenario import Scenario

if TYPE_CHECKING:
    from benchmark.tasks import Task

#: Extra expert files or folders, ``os.pathsep``-separated.
EXPERT_PATH_ENV = "LEARNSIM_EXPERT_PATH"

_FOLDER = Path(__file__).resolve().parent
_cache: dict[str, dict[str, Expert]] = {}


def experts() -> dict[str, Expert]:
    """Every registered expert, by name (loaded once per process).

    Raises:
        RegistryError: a duplicate name, an unknown kind, or a broken extra file.
    """
    if "all" not in _cache:
        out: dict[str, Expert] = {}
        for module in entry_modules(__name__, _FOLDER, EXPERT_PATH_ENV, "EXPERTS"):
            for expert in module.EXPERTS:
                where = getattr(module, "__file__", module.__name__)
                if expert.name in out:
                    raise RegistryError(f"{where}: expert {expert.name!r} is defined twice")
                if expert.kind not in EXPERT_KINDS:
                    raise RegistryError(f"{where}: expert {expert.name!r} has unknown kind "
                                        f"{expert.kind!r}; kinds: {', '.join(EXPERT_KINDS)}")
                out[expert.name] = expert
        _cache["all"] = out
    return _cache["all"]


def expert_names() -> list[str]:
    """Names of every registered expert, sorted."""
    return sorted(experts())


def get_expert(name: str) -> Expert:
    """Look up an expert by name, with a "did you mean" hint."""
    return lookup("expert", name, experts(), expert_names())


def expert_for(task: Task) -> Expert:
    """The expert a task names."""
    return get_expert(task.expert)


def demonstrations_for(task: Task, horizon: float, seed: int, *, scenario: Scenario | None = None,
                       cache: Path | None = None) -> Demonstrations:
    """The task's demonstrations at a horizon (its expert's; recorded once, cached)."""
    scenario = scenario or build(task.dataset)
    return expert_for(task).demonstrations(task, horizon, seed, scenario=scenario, cache=cache)


def task_route_file(task: Task, scenario: Scenario) -> Path | None:
    """The route file of the task's expert run (None where a policy drives the base routes)."""
    return expert_for(task).route_file(task, scenario)


def reset_registry() -> None:
    """Forget the loaded experts (tests that change ``LEARNSIM_EXPERT_PATH``)."""
    _cache.clear()


__all__ = ["EXPERT_KINDS", "EXPERT_PATH_ENV", "Expert", "demonstrations_for", "expert_for",
           "expert_names", "experts", "get_expert", "reset_registry", "task_route_file"]
