"""CFM-TS: SUMO's Krauss model calibrated by tabu search (Osorio & Punzo 2019 style).

Neighbourhood moves on a discretised grid of the Krauss parameters (one parameter up or down
one step), a tabu list with tenure, aspiration when a tabu move improves on the best, moves to
the best admissible neighbour even when it is worse (what escapes local minima), the best set
kept. Same trial accounting as CFM-RS (one trial = one simulation; cached grid points cost
nothing), so the two are comparable. During evaluation the calibrated Krauss model drives.
"""

from __future__ import annotations

from dataclasses import dataclass

from benchmark.plugins import FitContext, Method, SumoModel
from methods._calibration import tabu_search
from methods._cfm import (
    TrialRunner,
    coarse_space,
    krauss_space,
    merge_results,
    n_trials,
    save_result,
    vtype_params,
)
from methods.cfm_rs import OSORIO_2019


class CFMTS(Method):
    name = "CFM-TS"
    description = "Krauss car-following model calibrated by tabu search on position RMSE."
    cite = OSORIO_2019
    protocols = ("trajectory",)
    notes = ("Starts at SUMO's Krauss defaults snapped to the grid; half the trials on a "
             "coarse grid (steps x2-4), then the fine grid from the coarse optimum; evaluates "
             "the whole neighbourhood (12 moves) per iteration unless the budget is smaller.")

    @dataclass
    class Params:
        trials: int = 0
        """Number of trials; 0 derives it from the profile's simulator-step budget."""
        tenure: int = 7
        """Iterations a reversed move stays tabu."""
        coarse_share: float = 0.5
        """Share of the trials spent on the coarse grid before refining."""
        workers: int = 0
        """Parallel trial processes; 0 uses the harness's --workers."""

    smoke = {"trials": 3}

    def fit(self, ctx: FitContext) -> None:
        space = krauss_space(ctx.task.step_length, ctx.task.dynamics)
        self._max_decel = float(ctx.task.dynamics.decel)
        budget = n_trials(ctx, self.params.trials)
        workers = self.params.workers or ctx.n_workers
        rng = ctx.rng
        with TrialRunner(ctx, workers) as objective:
            # Two stages on one budget: explore on a coarse grid (steps x2-4), then refine on
            # the fine grid from the coarse optimum. A one-step walk on the fine grid alone
            # needs ~20 moves just to cross the box from SUMO's defaults.
            first = max(1, int(budget * self.params.coarse_share)) if budget > 2 else budget
            coarse = tabu_search(coarse_space(space), objective, first, rng,
                                 batch_size=workers, tenure=self.params.tenure)
            ctx.progress(first / budget)
            fine = None
            if budget - first > 0:
                fine = tabu_search(space, objective, budget - first, rng, batch_size=workers,
                                   tenure=self.params.tenure,
                                   start=space.snap(coarse.best_params))
            ctx.progress(1.0)
        self.result = merge_results(coarse, fine)
        self.best = dict(self.result.best_params)

    def save(self, folder) -> None:
        save_result(self.result, folder)

    def policy(self) -> SumoModel:
        return SumoModel("Krauss", vtype_params(self.best, self._max_decel))
