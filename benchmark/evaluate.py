"""Evaluation: the one code path that turns a method's policy into every reported number.

Methods never score themselves. The harness rolls the returned policy out on the task's
scenario under the evaluation seed (derived from base seed, task and repetition, never from
the method) and compares the run with the task's demonstrations.

Action checking is part of evaluation: a policy that returns the wrong number of actions,
NaN/inf, or speeds outside the action space ``[0, v_max]`` fails the run with a message that
names the vehicle and the value (actions are *not* silently clipped to the space; inside it,
the environment clips them to the task's dynamics, which is the physics, not a repair).
"""

from __future__ import annotations

import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmark.api import SpeedPolicy, SumoModel
from benchmark.demos import Demonstrations
from benchmark.env.core import TrafficSim
from benchmark.env.make import build, make_sim
from benchmark.experts import expert_for
from benchmark.metrics import run_summary, trajectory_rmse
from benchmark.oracles import one_step_error
from benchmark.realism import realism_metrics
from benchmark.scenario import Scenario
from benchmark.vtypes import write_vtype_variant


class ActionError(ValueError):
    """A policy returned actions outside the action space, NaN, or the wrong count."""


def check_actions(actions: Any, ids: list[str], high: float, *, tol: float = 1e-6) -> np.ndarray:
    """Validate a policy's output for one step; return it as a float64 array.

    Raises:
        ActionError: naming the first offending vehicle and value.
    """
    if actions is None:
        raise ActionError(f"policy returned None instead of {len(ids)} speeds: act(obs, ids) "
                          "must return an array of one speed (m/s) per vehicle")
    try:
        a = np.asarray(actions, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ActionError(f"policy returned a {type(actions).__name__} that is not an array "
                          f"of numbers ({exc}): act(obs, ids) must return one speed (m/s) per "
                          "vehicle") from None
    if a.shape[0] != len(ids):
        raise ActionError(f"policy returned {a.shape[0]} actions for {len(ids)} vehicles")
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ActionError(f"policy returned a non-finite action {float(a[i])!r} for vehicle {ids[i]!r}")
    out = (a < -tol) | (a > high + tol)
    if out.any():
        i = int(np.flatnonzero(out)[0])
        raise ActionError(
            f"policy returned speed {a[i]:.4g} m/s for vehicle {ids[i]!r}, outside the action "
            f"space [0, {high:.4g}]")
    return np.clip(a, 0.0, high)


@dataclass
class EvalResult:
    """Metrics and bookkeeping of one evaluation rollout."""

    metrics: dict[str, float]
    sim_steps: int
    vehicle_steps: int
    wall_time: float
    command: list[str]
    trajectory: dict[str, np.ndarray] = field(repr=False, default_factory=dict)
    #: Lane index -> cycle (s) of the signal at the lane's end (the realism metrics' approaches).
    signal_cycles: dict[int, float] = field(default_factory=dict)


def rollout(task: Any, horizon: float, policy: Any, seed: int, *, scenario: Scenario | None = None,
            dynamics: Any = None, reward_fn: Any = None) -> tuple[TrafficSim, Any]:
    """Run one episode of a policy (SpeedPolicy or SumoModel); return the closed sim.

    Args:
        task: The task.
        horizon: Simulated seconds.
        policy: What the method returned.
        seed: SUMO seed of the run.
        scenario: The built scenario (built from ``task.dataset`` if None).
        dynamics: Override of the task dynamics (``accel``/``decel`` attributes).
        reward_fn: Optional reward function to accumulate (reward protocols).

    Returns:
        ``(sim, rewards)`` where rewards is a list of per-step reward arrays with the
        acting vehicles' indices, or None when no reward_fn is given.
    """
    scenario = scenario or build(task.dataset)
    dyn = dynamics or task.dynamics
    if isinstance(policy, SumoModel):
        if policy.route_file is not None:
            rf = policy.route_file
        else:
            rf = write_vtype_variant(scenario, "model", policy.model, policy.params,
                                     policy.per_vehicle,
                                     base=expert_for(task).base_route_file(task, scenario))
        sim = make_sim(scenario, seed=seed, horizon=horizon, step_length=task.step_length,
                         accel=dyn.accel, decel=dyn.decel, controlled=False, route_file=rf,
                         reward_fn=reward_fn)
        act = None
    elif isinstance(policy, SpeedPolicy):
        sim = make_sim(scenario, seed=seed, horizon=horizon, step_length=task.step_length,
                         accel=dyn.accel, decel=dyn.decel, controlled=True,
                         route_file=expert_for(task).route_file(task, scenario),
                         reward_fn=reward_fn,
                         control=task.control)
        act = policy.act
    else:
        raise TypeError(f"policy() must return a SpeedPolicy or a SumoModel, got {type(policy)!r}")
    rewards: list[tuple[np.ndarray, np.ndarray]] | None = [] if reward_fn is not None else None
    try:
        ids, obs = sim.reset()
        while not sim.done:
            a = check_actions(act(obs, ids), ids, sim.action_high) if act is not None else None
            vidx = sim.current_state().get("vehicle", np.zeros(0, dtype=np.int32))
            b = sim.step(a)
            if rewards is not None and len(b.prev_ids):
                rewards.append((np.asarray(vidx), b.reward.astype(np.float64)))
            ids, obs = b.ids, b.obs
    finally:
        sim.close()
    return sim, rewards


def n_scheduled(route_file: Path, horizon: float) -> int:
    """Vehicles of a route file due to depart before the horizon."""
    return sum(1 for _, el in ET.iterparse(route_file)
               if el.tag == "vehicle" and float(el.get("depart", "0")) < horizon)


def evaluate_trajectory(task: Any, horizon: float, policy: Any, seed: int,
                        demos: Demonstrations, *, scenario: Scenario | None = None) -> EvalResult:
    """The trajectory protocol: RMSE of position and speed against the demonstrations, plus
    collisions, red-light violations, unfinished vehicles, mean travel time and the
    distributional realism metrics (:mod:`benchmark.realism`)."""
    scenario = scenario or build(task.dataset)
    t0 = time.perf_counter()
    sim, _ = rollout(task, horizon, policy, seed, scenario=scenario)
    traj = sim.log.arrays()
    expert = demos.trajectory()
    metrics = trajectory_rmse(expert, traj, horizon=horizon,
                              step_length=task.step_length,
                              n_vehicles=len(demos.meta["vehicle_ids"]))
    # The signal plan is the scenario's (read from the evaluated run; both runs share it).
    cycles = sim.signal_cycles()
    metrics.update(realism_metrics(expert, traj, horizon=horizon, step_length=task.step_length,
                                   lane_ids=list(demos.meta["lane_ids"]), signal_cycles=cycles))
    metrics.update(run_summary(sim.stats, n_scheduled=n_scheduled(
        expert_for(task).base_route_file(task, scenario), horizon)))
    if expert_for(task).model != "data":  # a replay of recorded data acts only inside its rollout
        metrics.update(one_step_metrics(policy, demos))
    return EvalResult(metrics, sim.stats.steps, sim.stats.vehicle_steps,
                      time.perf_counter() - t0, sim.command, traj, cycles)


def one_step_metrics(policy: Any, demos: Demonstrations) -> dict[str, float]:
    """A speed policy's one-step error on the demonstration states, overall and by class.

    The policy's command for each recorded state, against the speed the expert drove next
    (:func:`benchmark.oracles.one_step_error`; terminal and truncated rows, whose target is
    made up, are left out). It is the command, not what the safety layer made of it: under
    ceiling control a policy can score badly here and well in closed loop (Const-Vmax), which
    is the point of showing both. Run after the closed-loop evaluation, so a stateful policy's
    evaluation is untouched; a policy that cannot act on the whole batch, or is not a speed
    policy (SUMO's own model drives a SumoModel), gets no row.
    """
    if demos.n_rows == 0 or not isinstance(policy, SpeedPolicy):
        return {}
    ids = [demos.meta["vehicle_ids"][int(i)] for i in demos.vehicle]
    try:
        pred = np.asarray(policy.act(demos.obs, ids), dtype=np.float64).reshape(-1)
    except Exception as exc:  # a diagnostic must not fail a run that evaluated fine
        print(f"one-step diagnostic skipped: {type(exc).__name__}: {exc}", file=sys.stderr)
        return {}
    if pred.shape[0] != demos.n_rows:
        return {}
    valid = ~(np.asarray(demos.terminal, bool) | np.asarray(demos.truncated, bool))
    full = one_step_error(pred, demos.action, demos.obs, len(demos.meta["lane_ids"]), valid)
    return {k: v for k, v in full.items() if not k.startswith("onestep_share_")}


def with_one_step(rows: dict[str, dict[str, float]], drove: dict[str, Any],
                  demos: Demonstrations) -> dict[str, dict[str, float]]:
    """Add each row's one-step error against the task's demonstrations (for the reward
    protocols: the reward-optimal expert under the training dynamics), as for trajectory
    runs. Called once every rollout and retraining of a run is done, so it cannot change
    them."""
    for label, pol in drove.items():
        rows[label].update(one_step_metrics(pol, demos))
    return rows
