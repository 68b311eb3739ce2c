"""CFM-RS: SUMO's Krauss model calibrated by random search (paper, App. B).

Each trial draws a Krauss parameter set uniformly from the bounded space
(``methods._calibration.KRAUSS_SPACE``: accel, decel, sigma, tau, minGap, speedFactor) and
runs the scenario with it; the set whose trajectories are closest to the demonstrations
(position RMSE, the paper's metric) is kept. During evaluation the calibrated Krauss model
drives (SUMO's own model, no external control).
"""

from __future__ import annotations

from dataclasses import dataclass

from benchmark.plugins import FitContext, Method, SumoModel
from methods._calibration import random_search
from methods._cfm import TrialRunner, krauss_space, n_trials, save_result, vtype_params

OSORIO_2019 = """@article{osorio2019efficient,
  title   = {Efficient calibration of microscopic car-following models for large-scale stochastic network simulators},
  author  = {Osorio, Carolina and Punzo, Vincenzo},
  journal = {Transportation Research Part B: Methodological},
  volume  = {119}, pages = {156--173}, year = {2019}
}"""


class CFMRS(Method):
    name = "CFM-RS"
    description = "Krauss car-following model calibrated by random search on position RMSE."
    cite = OSORIO_2019
    protocols = ("trajectory",)
    notes = ("Trials = profile sim_steps // horizon steps; all trials share the run's training "
             "seed (common random numbers). tau >= step length (Krauss is not collision-free "
             "below it); speedDev = 0 so speedFactor applies exactly.")

    @dataclass
    class Params:
        trials: int = 0
        """Number of trials; 0 derives it from the profile's simulator-step budget."""
        workers: int = 0
        """Parallel trial processes; 0 uses the harness's --workers."""

    smoke = {"trials": 3}

    def fit(self, ctx: FitContext) -> None:
        space = krauss_space(ctx.task.step_length, ctx.task.dynamics)
        self._max_decel = float(ctx.task.dynamics.decel)
        budget = n_trials(ctx, self.params.trials)
        workers = self.params.workers or ctx.n_workers
        with TrialRunner(ctx, workers) as objective:
            self.result = random_search(space, objective, budget, ctx.rng, batch_size=workers)
            ctx.progress(1.0)
        self.best = dict(self.result.best_params)

    def save(self, folder) -> None:
        save_result(self.result, folder)

    def policy(self) -> SumoModel:
        return SumoModel("Krauss", vtype_params(self.best, self._max_decel))
