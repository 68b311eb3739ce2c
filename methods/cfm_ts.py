"""CFM-TS: SUMO's Krauss model calibrated by tabu search (Osorio & Punzo 2019 style).

Neighbourhood moves on a discretised grid of the Krauss parameters (one parameter up or down
one step), a tabu list with tenure, aspiration when a tabu move improves on the best, moves to
the best admissible neighbour even when it is worse (what escapes local minima), the best set
kept. Same trial accounting as CFM-RS (one trial = one simulation; cached grid points cost
nothing; :class:`benchmark.learners.cfm.KraussCalibration`), so the two are comparable.
During evaluation the calibrated Krauss model drives.
"""

from __future__ import annotations

from dataclasses import dataclass

from benchmark.api import FitContext
from benchmark.learners.calibration import CalibrationResult, ParamSpace, tabu_search
from benchmark.learners.cfm import KraussCalibration, TrialRunner, coarse_space, merge_results


class CFMTS(KraussCalibration):
    name = "CFM-TS"
    color = "#e377c2"
    description = "Krauss car-following model calibrated by tabu search on position RMSE."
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

    def search(self, space: ParamSpace, objective: TrialRunner, budget: int,
               ctx: FitContext, workers: int) -> CalibrationResult:
        """Two stages on one budget: explore on a coarse grid (steps x2-4), then refine on
        the fine grid from the coarse optimum. A one-step walk on the fine grid alone needs
        ~20 moves just to cross the box from SUMO's defaults."""
        rng = ctx.rng
        first = max(1, int(budget * self.params.coarse_share)) if budget > 2 else budget
        coarse = tabu_search(coarse_space(space), objective, first, rng,
                             batch_size=workers, tenure=self.params.tenure)
        ctx.progress(first / budget)
        fine = None
        if budget - first > 0:
            fine = tabu_search(space, objective, budget - first, rng, batch_size=workers,
                               tenure=self.params.tenure, start=space.snap(coarse.best_params))
        return merge_results(coarse, fine)
