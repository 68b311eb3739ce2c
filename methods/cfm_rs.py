"""CFM-RS: SUMO's Krauss model calibrated by random search (paper, App. B).

Each trial draws a Krauss parameter set uniformly from the bounded space
(``benchmark.learners.calibration.KRAUSS_SPACE``, held to the task's dynamics: accel, decel,
sigma, tau, minGap, speedFactor) and runs the scenario with it; the set whose trajectories
are closest to the demonstrations (position RMSE, the paper's metric) is kept. During
evaluation the calibrated Krauss model drives (SUMO's own model, no external control). The
trials and the envelope are :class:`benchmark.learners.cfm.KraussCalibration`'s; this file
only says how to search.
"""

from __future__ import annotations

from dataclasses import dataclass

from benchmark.api import FitContext
from benchmark.learners.calibration import CalibrationResult, ParamSpace, random_search
from benchmark.learners.cfm import KraussCalibration, TrialRunner


class CFMRS(KraussCalibration):
    name = "CFM-RS"
    color = "#8c564b"
    description = "Krauss car-following model calibrated by random search on position RMSE."
    notes = ("Trials = profile sim_steps // horizon steps; all trials share the run's training "
             "seed (common random numbers). tau >= step length (Krauss is not collision-free "
             "below it); speedDev = 0 so speedFactor applies exactly.")

    @dataclass
    class Params:
        trials: int = 0
        """Number of trials; 0 derives it from the profile's simulator-step budget."""
        workers: int = 0
        """Parallel trial processes; 0 uses the harness's --workers."""

    def search(self, space: ParamSpace, objective: TrialRunner, budget: int,
               ctx: FitContext, workers: int) -> CalibrationResult:
        """Uniform random parameter sets, evaluated in batches of ``workers``."""
        return random_search(space, objective, budget, ctx.rng, batch_size=workers)
