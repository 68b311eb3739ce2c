"""The one place that turns a dataset into a scenario (:func:`build`, :func:`validate`) and a
scenario into a simulation (:func:`make_sim`).

Every harness and learner call site builds its simulation here, never by naming a simulator
class, so that a scenario decides what simulates it: SUMO (:class:`~benchmark.env.core.TrafficSim`)
for converted and native networks, and the pure-numpy test double
(:class:`~benchmark.env.toy.ToySim`) for a scenario whose ``simulator`` is ``"toy"``.
Neither import touches libsumo: SUMO is only loaded when a ``TrafficSim`` is constructed.
The dispatch lives here, above both simulators, so that neither the SUMO scenario code
(:mod:`benchmark.scenario`) nor the toy needs to know the other.
"""

from __future__ import annotations

from typing import Any

from benchmark import scenario as _scenario
from benchmark.datasets import DatasetSpec, get_dataset
from benchmark.env.core import TrafficSim
from benchmark.env.toy import ToySim, build_toy, validate_toy
from benchmark.native import build_native
from benchmark.scenario import Scenario, ValidationReport, build_from_files, validate_sumo


def build(dataset: str | DatasetSpec, *, force: bool = False) -> Scenario:
    """Verify a dataset's checksums and return its (cached) build: SUMO's for a CityFlow
    dataset (converted once) or a native SUMO one (:mod:`benchmark.native`), the toy's for
    a toy dataset (no SUMO needed).

    Args:
        dataset: A registered id (shipped, or declared by a loaded task file), or a spec
            (:func:`benchmark.userdata.spec_from_path`).
        force: Rebuild even if a finished build exists.
    """
    spec: DatasetSpec = get_dataset(dataset) if isinstance(dataset, str) else dataset
    spec.verify()
    if spec.format == "sumo":
        return build_native(spec, cache=_scenario.CACHE_ROOT / "scenarios", force=force)
    if spec.simulator == "toy":
        # The cache root is read at call time: LEARNSIM_CACHE and tests may move it.
        return build_toy(spec.id, spec.roadnet_path, spec.flow_path,
                         cache=_scenario.CACHE_ROOT / "scenarios", force=force)
    return build_from_files(spec.id, spec.roadnet_path, spec.flow_path, force=force)


def validate(scenario: Scenario, *, seed: int = 0, max_time: float | None = None,
             horizons: dict[str, float] | None = None) -> ValidationReport:
    """Drive a scenario with its own model until every vehicle arrived, and check it (SUMO:
    :func:`benchmark.scenario.validate_sumo`, which also measures drain time and unfinished
    vehicles at ``horizons``; toy: :func:`benchmark.env.toy.validate_toy`)."""
    if scenario.simulator == "toy":
        return validate_toy(scenario, seed=seed, max_time=max_time)
    return validate_sumo(scenario, seed=seed, max_time=max_time, horizons=horizons)


def sim_class(scenario: Any) -> type:
    """The simulation class of ``scenario`` (dispatch on its ``simulator``, default SUMO).

    Raises:
        ValueError: for a simulator this harness does not know.
    """
    kind = getattr(scenario, "simulator", "sumo")
    if kind == "sumo":
        return TrafficSim
    if kind == "toy":
        return ToySim
    raise ValueError(f"scenario {getattr(scenario, 'id', scenario)!r}: unknown simulator "
                     f"{kind!r} (known: sumo, toy)")


def make_sim(scenario: Any, **kwargs: Any) -> TrafficSim:
    """A simulation of ``scenario`` with the batched interface of :class:`TrafficSim`.

    Args:
        scenario: A built scenario.
        **kwargs: The keyword arguments of :class:`TrafficSim` (seed, horizon, step_length,
            accel, decel, controlled, control, route_file, record, reward_fn, ...).
    """
    return sim_class(scenario)(scenario, **kwargs)
