"""CFM-default (reference row): SUMO's Krauss model, uncalibrated.

The flow file's vehicle parameters (length, width, minGap, maxSpeed, accel = usualPosAcc,
decel = usualNegAcc, emergencyDecel = maxNegAcc, tau = headwayTime) and SUMO's defaults for
the rest (sigma 0.5, speedDev 0.1): what a user gets from the converted scenario without any
calibration. The calibrated baselines (CFM-RS, CFM-TS) must beat it.
"""

from __future__ import annotations

from dataclasses import dataclass

from benchmark.api import FitContext, Method, SumoModel

KRAUSS_1998 = """@phdthesis{krauss1998microscopic,
  title  = {Microscopic Modeling of Traffic Flow: Investigation of Collision Free Vehicle Dynamics},
  author = {Krau{\\ss}, Stefan},
  school = {Universit{\\"a}t zu K{\\"o}ln},
  year   = {1998}
}"""


class CFMDefault(Method):
    name = "CFM-default"
    color = "#7f7f7f"
    description = "SUMO's Krauss car-following model with the flow's vehicle parameters, uncalibrated."
    cite = KRAUSS_1998
    reference = True
    protocols = ("trajectory",)

    @dataclass
    class Params:
        """No parameters."""

    def fit(self, ctx: FitContext) -> None:
        self._route_file = ctx.base_route_file

    def policy(self) -> SumoModel:
        return SumoModel(model="Krauss", route_file=self._route_file)
