"""Shared machinery of the calibrated car-following baselines (CFM-RS, CFM-TS).

A trial is one SUMO run of the task's scenario in which SUMO's Krauss model drives every
vehicle with a candidate parameter set; its loss is the harness's position RMSE against the
demonstrations (the paper's metric). Trials are independent simulations, so a batch of them
runs in parallel worker processes (one simulation per process), and every trial uses the run's
training seed (common random numbers: parameter sets are compared on the same noise).
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import math
import multiprocessing as mp
import os
from pathlib import Path
from typing import Any

import numpy as np

from benchmark.api import FitContext, Method, PluginError, SumoModel
from benchmark.env.make import make_sim
from benchmark.learners.calibration import (
    KRAUSS_SPACE,
    CalibrationResult,
    ParamSpace,
    ParamSpec,
    Trial,
)
from benchmark.vtypes import write_vtype_variant

OSORIO_2019 = """@article{osorio2019efficient,
  title   = {Efficient calibration of microscopic car-following models for large-scale stochastic network simulators},
  author  = {Osorio, Carolina and Punzo, Vincenzo},
  journal = {Transportation Research Part B: Methodological},
  volume  = {119}, pages = {156--173}, year = {2019}
}"""

#: vType attributes always set in a trial: speedDev 0 so speedFactor applies exactly.
FIXED = {"speedDev": 0.0}


def krauss_space(step_length: float, dynamics: Any = None) -> ParamSpace:
    """The Krauss space with tau >= the step length (SUMO's Krauss is not collision-free
    with a reaction time below its action step).

    With the task's ``dynamics`` (``accel``/``decel``), ``accel`` and ``decel`` are bounded by
    them: every learned policy is held to that envelope by the environment, so a calibrated
    model must not win by accelerating or braking harder than the learners may (measured on
    the committed hz3 paper runs before this bound: CFM-RS accelerated at up to 2.51 m/s^2,
    CFM-TS braked at up to 6.0 m/s^2, against the task's 2 / 4).
    """
    caps = {} if dynamics is None else {"accel": float(dynamics.accel),
                                        "decel": float(dynamics.decel)}
    specs = []
    for s in KRAUSS_SPACE.specs:
        if s.name == "tau" and s.low < step_length:
            s = dataclasses.replace(s, low=float(step_length), default=max(s.default, step_length))
        cap = caps.get(s.name)
        if cap is not None and cap < s.high:
            # The largest grid point within the cap (the grid must still divide the box).
            n = math.floor((cap - s.low) / s.step + 1e-9)
            if n < 1:
                raise ValueError(f"the task's {s.name} bound {cap:g} leaves no room in the "
                                 f"search box [{s.low:g}, {s.high:g}] of {s.name}")
            high = s.low + n * s.step
            s = dataclasses.replace(s, high=high, default=min(s.default, high))
        specs.append(s)
    return ParamSpace(specs)


def coarse_space(space: ParamSpace, max_factor: int = 4, min_intervals: int = 3) -> ParamSpace:
    """The same box on a coarser grid: each step multiplied by the largest factor <= 4 that
    keeps both bounds on the grid and leaves at least ``min_intervals`` coarse steps (tabu
    search's first, exploring stage; a box of two coarse steps, e.g. accel bounded by the
    task at [0.5, 2] m/s^2, would leave the exploration only its ends and its middle)."""
    specs = []
    for s in space.specs:
        n = round((s.high - s.low) / s.step)
        k = next((f for f in range(max_factor, 0, -1) if n % f == 0 and n // f >= min_intervals),
                 1)
        default = s.low + round((s.default - s.low) / (s.step * k)) * s.step * k
        specs.append(dataclasses.replace(s, step=s.step * k, default=min(default, s.high)))
    return ParamSpace(specs)


def vtype_params(p: dict[str, float], max_decel: float | None = None) -> dict[str, float]:
    """SUMO vType attributes of a parameter set.

    ``emergencyDecel`` is the task's ``max_decel`` (the hardest braking a policy may use) when
    given, so the calibrated model stays inside the same envelope as the learners; without
    it, max(4.5, decel) as before (never below decel).
    """
    if max_decel is not None:
        return {**p, **FIXED, "emergencyDecel": max(float(max_decel), float(p["decel"]))}
    return {**p, **FIXED, "emergencyDecel": max(4.5, float(p["decel"]))}


def simulate(scenario: Any, step_length: float, horizon: float, seed: int,
             params: dict[str, float], folder: str, base: str | None = None,
             max_decel: float | None = None) -> tuple[dict[str, np.ndarray], int]:
    """One trial (runs in a worker process): Krauss with ``params`` drives; return the
    trajectory and the simulator steps spent."""
    rf = write_vtype_variant(scenario, "trial", "Krauss", vtype_params(params, max_decel),
                             folder=Path(folder),
                             base=Path(base) if base else None)
    sim = make_sim(scenario, seed=seed, horizon=horizon, step_length=step_length,
                     controlled=False, route_file=rf)
    try:
        sim.reset()
        while not sim.done:
            sim.step(None)
    finally:
        sim.close()
        rf.unlink(missing_ok=True)
    return sim.log.arrays(), sim.stats.steps


class TrialRunner:
    """The batched objective: parameter dicts -> position RMSE, trials in parallel."""

    def __init__(self, ctx: Any, workers: int) -> None:
        self.ctx = ctx
        self.workers = max(1, workers)
        self.folder = Path(ctx.workdir) / "trials"
        self.folder.mkdir(parents=True, exist_ok=True)
        self._pool: cf.ProcessPoolExecutor | None = None
        self.n = 0
        #: Trials the search plans; when set, each batch reports ``ctx.progress``.
        self.planned: int | None = None

    def __enter__(self) -> TrialRunner:
        if self.workers > 1:
            self._pool = cf.ProcessPoolExecutor(self.workers, mp_context=mp.get_context("spawn"))
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)

    def __call__(self, batch: list[dict[str, float]]) -> list[float]:
        ctx = self.ctx
        args = [(ctx.scenario, ctx.task.step_length, ctx.profile.horizon, ctx.seed, p,
                 str(self.folder), str(ctx.base_route_file), float(ctx.task.dynamics.decel))
                for p in batch]
        if self._pool is None:
            outs = [simulate(*a) for a in args]
        else:
            outs = list(self._pool.map(simulate, *zip(*args, strict=True)))
        losses = []
        for p, (traj, steps) in zip(batch, outs, strict=True):
            ctx.charge(steps)
            r = ctx.trajectory_rmse(traj)
            self.n += 1
            losses.append(float(r["rmse_position"]))
            ctx.log({"trial": self.n, **p, "rmse_position": r["rmse_position"],
                     "rmse_speed": r["rmse_speed"]})
        if self.planned:
            ctx.progress(min(self.n / self.planned, 1.0))
        return losses


def merge_results(first: CalibrationResult, second: CalibrationResult | None) -> CalibrationResult:
    """Join two consecutive searches on one budget into one result (trials renumbered)."""
    if second is None:
        return first
    hist = list(first.history)
    best = hist[-1].best_so_far if hist else float("inf")
    for t in second.history:
        best = min(best, t.value)
        hist.append(Trial(len(hist) + 1, t.params, t.value, best))
    winner = first if first.best_value <= second.best_value else second
    return CalibrationResult(
        method="tabu_search (coarse, then fine)", best_params=dict(winner.best_params),
        best_value=min(first.best_value, second.best_value), history=hist,
        n_evaluations=first.n_evaluations + second.n_evaluations,
        cache_hits=first.cache_hits + second.cache_hits, budget=first.budget + second.budget,
        extra={"coarse": first.extra, "fine": second.extra})


def n_trials(ctx: Any, override: int | None) -> int:
    """Trials from the profile's simulator-step budget (one trial = one horizon).

    At least two (a search compares), which a budget of one to two horizons pays for within
    the one-episode slack of :meth:`~benchmark.api.FitContext.check_budget`.

    Raises:
        PluginError: if the budget does not pay for one trial (e.g. ``sim_steps: 0``).
    """
    if override:
        return int(override)
    horizon = max(ctx.horizon_steps, 1)
    if ctx.budget < horizon:
        raise PluginError(
            f"a simulator-step budget of {ctx.budget} (the profile's sim_steps) does not pay "
            f"for one calibration trial of {horizon} steps (one horizon); give the profile "
            f"sim_steps >= {horizon}, or set the plugin's 'trials'")
    return max(2, ctx.budget // horizon)


def save_result(res: CalibrationResult, folder: Path) -> None:
    """Store the calibration result and its curve (best objective vs trials)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "calibration.json").write_text(res.to_json(indent=1) + "\n")
    trials, best = res.curve()
    np.savetxt(folder / "calibration_curve.csv", np.c_[trials, best], delimiter=",",
               header="trial,best_rmse_position", comments="")


__all__ = ["krauss_space", "vtype_params", "simulate", "TrialRunner", "n_trials", "save_result",
           "ParamSpec", "os"]


class KraussCalibration(Method):
    """Base of the calibrated Krauss rows: search Krauss parameters (inside the task's
    dynamics envelope) that minimise the position RMSE of trial runs; SUMO's Krauss then
    drives with the best. A subclass implements :meth:`search`; ``Params`` must have
    ``trials`` (0: from the budget) and ``workers`` (0: the harness's ``--workers``).
    """

    cite = OSORIO_2019
    protocols = ("trajectory",)
    smoke = {"trials": 3}

    def search(self, space: ParamSpace, objective: TrialRunner, budget: int,
               ctx: FitContext, workers: int) -> CalibrationResult:
        """Spend ``budget`` trials of ``objective`` on ``space``; return the result."""
        raise NotImplementedError

    def fit(self, ctx: FitContext) -> None:
        """Run the search on the task's Krauss space with its trial budget."""
        space = krauss_space(ctx.task.step_length, ctx.task.dynamics)
        self._max_decel = float(ctx.task.dynamics.decel)
        budget = n_trials(ctx, self.params.trials)
        workers = self.params.workers or ctx.n_workers
        with TrialRunner(ctx, workers) as objective:
            objective.planned = budget
            self.result = self.search(space, objective, budget, ctx, workers)
            ctx.progress(1.0)
        self.best = dict(self.result.best_params)

    def save(self, folder: Path) -> None:
        """Every trial and the best parameters."""
        save_result(self.result, folder)

    def policy(self) -> SumoModel:
        """SUMO's Krauss with the best parameters found."""
        return SumoModel("Krauss", vtype_params(self.best, self._max_decel))
