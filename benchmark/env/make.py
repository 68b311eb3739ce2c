"""The one place that turns a built scenario into a simulation: :func:`make_sim`.

Every harness and learner call site builds its simulation here, never by naming a simulator
class, so that a scenario decides what simulates it: SUMO (:class:`~benchmark.env.core.TrafficSim`)
for converted and native networks, and any other backend a scenario kind declares.
"""

from __future__ import annotations

from typing import Any

from benchmark.env.core import TrafficSim


def make_sim(scenario: Any, **kwargs: Any) -> TrafficSim:
    """A simulation of ``scenario`` with the batched interface of :class:`TrafficSim`.

    Args:
        scenario: A built scenario.
        **kwargs: The keyword arguments of :class:`TrafficSim` (seed, horizon, step_length,
            accel, decel, controlled, control, route_file, record, reward_fn, ...).
    """
    return TrafficSim(scenario, **kwargs)
