"""Const-Vmax (reference row): every vehicle always commands its maximum speed.

A policy that has learned nothing. Under ceiling control (the paper's semantics) SUMO's
safety layer still stops it at red lights, behind leaders and for right of way, so this row
shows what the safety layer alone achieves: a learned method that does not beat it has
learned nothing the environment does not already give. Under direct control it runs every
red light and is the floor of the "learned safety" track.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from benchmark.api import FitContext, Method


class _ConstPolicy:
    """The same speed for every vehicle, every step."""

    def __init__(self, speed: float) -> None:
        self.speed = float(speed)

    def act(self, obs: np.ndarray, ids: list[str]) -> np.ndarray:
        return np.full(len(obs), self.speed)


class ConstVmax(Method):
    name = "Const-Vmax"
    description = ("Always commands the maximum speed: what the safety layer alone achieves "
                   "(under ceiling control) or the floor of learned safety (direct control).")
    cite = ""
    reference = True
    protocols = ("trajectory", "reward-recovery", "dynamics-transfer")
    notes = "No learning and no simulation: uses none of the sim_steps budget."

    @dataclass
    class Params:
        """No parameters."""

    def fit(self, ctx: FitContext) -> None:
        # The action space's upper bound: the largest vehicle max speed of the flow.
        self._v_max = float(ctx.demos.meta.get("v_max", 11.11))
        ctx.progress(1.0)

    def policy(self) -> _ConstPolicy:
        return _ConstPolicy(self._v_max)
