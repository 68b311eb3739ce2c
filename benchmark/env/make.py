"""The one place that turns a built scenario into a simulation: :func:`make_sim`.

Every harness and learner call site builds its simulation here, never by naming a simulator
class, so that a scenario decides what simulates it: SUMO (:class:`~benchmark.env.core.TrafficSim`)
for converted and native networks, and the pure-numpy test double
(:class:`~benchmark.env.toy.ToySim`) for a scenario whose ``simulator`` is ``"toy"``.
Neither import touches libsumo: SUMO is only loaded when a ``TrafficSim`` is constructed.
"""

from __future__ import annotations

from typing import Any

from benchmark.env.core import TrafficSim


def sim_class(scenario: Any) -> type:
    """The simulation class of ``scenario`` (dispatch on its ``simulator``, default SUMO).

    Raises:
        ValueError: for a simulator this harness does not know.
    """
    kind = getattr(scenario, "simulator", "sumo")
    if kind == "sumo":
        return TrafficSim
    if kind == "toy":
        from benchmark.env.toy import ToySim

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
