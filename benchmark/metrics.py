"""Trajectory metrics, computed by the harness for every method through one code path.

RMSE of position and speed exactly as the paper (App. C) defines them: at every step ``t`` the
RMSE over vehicles, then the mean over steps::

    RMSE = 1/T * sum_t sqrt( 1/m_t * sum_j (s_j(t) - s^_j(t))^2 )

with position = route position (distance driven since insertion).

Vehicles present in only one of the two runs (one run inserted it already, or it has already
left in one run) are *counted*, not dropped, so that a policy cannot improve its score by
blocking insertions or by racing vehicles out of the network:

* the set of vehicles at step ``t`` is the union of those present in either run;
* a vehicle not yet inserted in a run has position 0 and speed 0 there (it waits at its entry);
* a vehicle that has already left a run keeps its final route position there, with speed 0
  (it is parked at its exit);
* ``T`` counts the steps of the horizon at which the union is non-empty.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def _dense(traj: dict[str, np.ndarray], n_steps: int, n_veh: int, step_length: float,
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, speed and presence ``[T, V]``; after leaving, position is the final one."""
    pos = np.zeros((n_steps, n_veh), dtype=np.float64)
    spd = np.zeros((n_steps, n_veh), dtype=np.float64)
    present = np.zeros((n_steps, n_veh), dtype=bool)
    t_idx = np.rint(traj["t"] / step_length).astype(np.int64) - 1
    keep = (t_idx >= 0) & (t_idx < n_steps) & (traj["vehicle"] >= 0)
    ti, vi = t_idx[keep], traj["vehicle"][keep].astype(np.int64)
    pos[ti, vi] = traj["position"][keep]
    spd[ti, vi] = traj["speed"][keep]
    present[ti, vi] = True
    last = np.full(n_veh, -1, dtype=np.int64)
    if len(vi):
        order = np.lexsort((ti, vi))
        vs, ts = vi[order], ti[order]
        ends = np.r_[vs[1:] != vs[:-1], True]
        last[vs[ends]] = ts[ends]
    # After leaving: keep the final route position (parked at the exit), speed 0.
    after = np.zeros_like(present)
    has = last >= 0
    steps = np.arange(n_steps)[:, None]
    after[:, has] = steps > last[has][None, :]
    final_pos = np.where(has, pos[np.maximum(last, 0), np.arange(n_veh)], 0.0)
    pos = np.where(after, final_pos[None, :], pos)
    return pos, spd, present


def _per_step(expert: dict[str, np.ndarray], sim: dict[str, np.ndarray], *, horizon: float,
              step_length: float, n_vehicles: int) -> dict[str, np.ndarray]:
    """Per-step RMSE of position and speed over the union of vehicles (module docstring)."""
    n_steps = int(round(horizon / step_length))
    pe, se, ie = _dense(expert, n_steps, n_vehicles, step_length)
    ps, ss, is_ = _dense(sim, n_steps, n_vehicles, step_length)
    # A vehicle counts from the first step it is present in either run onwards, until it
    # has left both runs.
    seen_e = np.maximum.accumulate(ie, axis=0)
    seen_s = np.maximum.accumulate(is_, axis=0)
    union = ((seen_e | seen_s) & ~((seen_e & ~ie) & (seen_s & ~is_))) | ie | is_
    count = union.sum(axis=1)
    m = np.maximum(count, 1)
    rp = np.sqrt((np.where(union, pe - ps, 0.0) ** 2).sum(axis=1) / m)
    rs = np.sqrt((np.where(union, se - ss, 0.0) ** 2).sum(axis=1) / m)
    t = (np.arange(n_steps) + 1) * step_length
    return {"t": t, "rmse_position": rp, "rmse_speed": rs, "vehicles": count}


def trajectory_rmse(expert: dict[str, np.ndarray], sim: dict[str, np.ndarray], *,
                    horizon: float, step_length: float, n_vehicles: int) -> dict[str, float]:
    """RMSE of route position and speed between an expert and a simulated run.

    Args:
        expert: Trajectory columns ``t, vehicle, position, speed`` (see TrajectoryLog).
        sim: The same for the evaluated run; vehicle indices refer to the same flow.
        horizon: Simulated seconds compared.
        step_length: Seconds per step.
        n_vehicles: Number of vehicles in the flow.

    Returns:
        ``{"rmse_position": m, "rmse_speed": m/s, "rmse_steps": T}``.
    """
    c = _per_step(expert, sim, horizon=horizon, step_length=step_length, n_vehicles=n_vehicles)
    active = c["vehicles"] > 0
    if not active.any():
        return {"rmse_position": float("nan"), "rmse_speed": float("nan"), "rmse_steps": 0}
    return {"rmse_position": float(c["rmse_position"][active].mean()),
            "rmse_speed": float(c["rmse_speed"][active].mean()),
            "rmse_steps": int(active.sum())}


def rmse_over_time(expert: dict[str, np.ndarray], sim: dict[str, np.ndarray], *, horizon: float,
                   step_length: float, n_vehicles: int) -> dict[str, np.ndarray]:
    """Per-step RMSE curves (for the "RMSE over simulation time" figure)."""
    return _per_step(expert, sim, horizon=horizon, step_length=step_length,
                     n_vehicles=n_vehicles)


def run_summary(stats: Any, *, n_scheduled: int) -> dict[str, float]:
    """Secondary metrics of one run from its :class:`~benchmark.env.core.RunStats`.

    Args:
        stats: The run's counters.
        n_scheduled: Vehicles of the flow due to depart within the horizon.
    """
    tt = stats.travel_times
    return {
        "collisions": float(stats.collisions),
        "red_light_violations": float(stats.red_light_violations),
        "unfinished_vehicles": float(max(n_scheduled - stats.arrived, 0)),
        "mean_travel_time": float(np.mean(tt)) if tt else float("nan"),
        "teleports": float(stats.teleports),
        # Share of commanded vehicle-steps that SUMO drove slower than commanded: under
        # ceiling control, how often the safety layer overrode the policy.
        "safety_cut_share": (float(stats.safety_cut_steps / stats.commanded_steps)
                             if stats.commanded_steps else float("nan")),
    }
