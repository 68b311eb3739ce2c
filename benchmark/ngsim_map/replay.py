"""Replaying the mapped NGSIM tracks in SUMO and recording them as demonstrations.

:func:`ngsim_demonstrations` replays the route file (:mod:`benchmark.ngsim_map.routes`) in a
controlled :class:`~benchmark.env.core.TrafficSim` at 0.1 s, every vehicle driven with its
recorded speeds (:class:`ReplayPolicy`), and records it with :func:`benchmark.demos.record`.
The observations are the environment's; ``position``/``speed`` are replaced by the
*recorded* route positions and speeds (the trajectory methods are compared against) and
``action`` by the recorded next-step speed. How far the replay strayed from the record is
measured and stored in the manifest (``meta["ngsim"]["replay"]``).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from benchmark.demos import Demonstrations, record
from benchmark.env.make import make_sim
from benchmark.experts import get_expert
from benchmark.ngsim import FRAME_S
from benchmark.ngsim_map.mapping import (
    MAPPING_VERSION,
    NGSIM_EXPERT,
    V_MAX,
    NgsimMappingError,
)
from benchmark.ngsim_map.routes import PreparedNgsim, _cache_root, prepare
from benchmark.tasks import NGSIM_DATASETS
from benchmark.versioning import closure_hash

# ---------------------------------------------------------------------------------------------
# Replay
# ---------------------------------------------------------------------------------------------


class ReplayPolicy:
    """Drives every vehicle with its recorded NGSIM speeds (a :class:`SpeedPolicy`).

    A vehicle's frame is the number of steps since it appeared (vehicles are inserted
    exactly on time, ``insertionChecks="none"``), so no clock is needed: the action for frame
    ``k`` is the recorded speed of frame ``k + 1``, and the last recorded speed once the
    record is over. With ``positions`` (the current route positions of the vehicles, in the
    order of ``ids``) it tracks the recorded *position* instead: the speed that reaches
    ``position[k + 1]`` in one step, which is the recorded speed whenever the replay is on
    track and catches up after a step the dynamics clipped.

    Args:
        table: Track id -> ``(entry time, speeds, positions)`` (:attr:`PreparedNgsim.table`).
        step_length: Seconds per step (0.1).
        v_max: Upper bound of the actions.
        positions: Optional callable returning the current route positions.
    """

    def __init__(self, table: Mapping[str, tuple[float, np.ndarray, np.ndarray]], *,
                 step_length: float = FRAME_S, v_max: float = V_MAX,
                 positions: Callable[[], np.ndarray] | None = None) -> None:
        self._table = table
        self._dt = float(step_length)
        self._v_max = float(v_max)
        self._positions = positions
        self._frame: dict[str, int] = {}

    def act(self, obs: np.ndarray, ids: list[str]) -> np.ndarray:
        """Next-step speeds for ``ids`` (one call per step, as the harness makes)."""
        out = np.empty(len(ids), dtype=np.float64)
        odo = self._positions() if self._positions is not None else None
        for i, vid in enumerate(ids):
            k = self._frame.get(vid, -1) + 1
            self._frame[vid] = k
            try:
                _, speed, pos = self._table[vid]
            except KeyError:
                raise KeyError(
                    f"vehicle {vid!r} is not an NGSIM track of this route file") from None
            nxt = min(k + 1, len(speed) - 1)
            if odo is not None and k + 1 < len(speed):
                target = (pos[k + 1] - float(odo[i])) / self._dt
            else:
                target = float(speed[nxt])
            out[i] = min(max(target, 0.0), self._v_max)
        return out

    def __call__(self, obs: np.ndarray, ids: list[str]) -> np.ndarray:
        return self.act(obs, ids)


def ngsim_expert_policy(scenario: Any, *, path: str | os.PathLike[str] | None = None
                        ) -> ReplayPolicy:
    """The recorded drivers as a policy for evaluation (the Expert row of an NGSIM task).

    Open loop (recorded speeds, no position feedback): evaluated like any method, it shows
    how close replaying the record in SUMO comes to the record.
    """
    return ReplayPolicy(prepare(scenario, path=path).table)


def _check_task(task: Any) -> None:
    if task.dataset not in NGSIM_DATASETS:
        raise NgsimMappingError(
            f"task {task.id}: the NGSIM expert is mapped onto the LA net only (datasets "
            f"{', '.join(NGSIM_DATASETS)}), not {task.dataset!r}")
    if not math.isclose(task.step_length, FRAME_S, rel_tol=0, abs_tol=1e-9):
        raise NgsimMappingError(
            f"task {task.id}: step_length {task.step_length:g} s, but the NGSIM records are "
            f"{FRAME_S:g} s frames; set step_length: {FRAME_S:g}")


def ngsim_demonstrations(task: Any, horizon: float, seed: int, *, scenario: Any,
                         cache: Path | None = None,
                         path: str | os.PathLike[str] | None = None) -> Any:
    """The NGSIM demonstrations of a task at a horizon: replayed once, cached, validated.

    Rows are those (vehicle, step) where the replayed vehicle is in the simulation and the
    record has a frame: ``obs`` and ``lane`` are the environment's, ``position`` and
    ``speed`` the recorded ones, ``action`` the recorded next-step speed (the current one on
    a vehicle's last frame, flagged ``terminal``). Replayed steps after a record ends and
    recorded frames the replay did not reach are counted in ``meta["ngsim"]["replay"]``,
    beside the replayed-vs-recorded position and speed errors.

    Cache key: the NGSIM file (path, size, mtime), the mapping version and code, the scenario
    key, step length, horizon, seed, dynamics and the recording code.

    Raises:
        NgsimDataMissing: no NGSIM file (the message says how to get it).
        NgsimMappingError: a task that cannot use the NGSIM expert.
    """
    _check_task(task)
    prep = prepare(scenario, path=path)
    expert = get_expert(NGSIM_EXPERT)
    blob = json.dumps({"map": prep.key, "horizon": float(horizon), "dt": task.step_length,
                       "seed": int(seed), "accel": task.dynamics.accel,
                       "decel": task.dynamics.decel, "expert": expert.spec_hash(),
                       "code": closure_hash(Path(__file__))}, sort_keys=True)
    key = hashlib.sha256(blob.encode()).hexdigest()[:16]
    folder = (cache or _cache_root() / "demos") / f"{task.dataset}-ngsim-{key}"
    if (folder / "manifest.json").is_file():
        return Demonstrations.load(folder)
    sim = make_sim(scenario, seed=seed, horizon=horizon, step_length=task.step_length,
                     accel=task.dynamics.accel, decel=task.dynamics.decel, controlled=True,
                     route_file=prep.route_file, control="direct")  # a replay must drive as recorded
    policy = ReplayPolicy(prep.table, step_length=task.step_length, v_max=V_MAX,
                          positions=lambda: sim.current_state().get("position", np.zeros(0)))
    try:
        raw = record(sim, policy, meta={"expert": expert.to_dict(), "dataset": task.dataset,
                                        "task": task.id})
    finally:
        sim.close()
    demos = _with_recorded_values(raw, prep, horizon, task.step_length)
    demos.save(folder, replace=False)
    return Demonstrations.load(folder)


def _with_recorded_values(raw: Any, prep: PreparedNgsim, horizon: float, dt: float) -> Any:
    """Replace the replay's positions, speeds and actions by the record; measure the gap."""
    ids = list(raw.meta["vehicle_ids"])
    n_veh = len(ids)
    entry = np.array([prep.table[v][0] for v in ids])
    lengths = np.array([len(prep.table[v][1]) for v in ids], dtype=np.int64)
    offsets = np.concatenate(([0], np.cumsum(lengths)))
    speed_all = np.concatenate([prep.table[v][1] for v in ids]) if ids else np.zeros(0)
    pos_all = np.concatenate([prep.table[v][2] for v in ids]) if ids else np.zeros(0)
    veh = raw.vehicle.astype(np.int64)
    # Frame 0 of a track sits at entry + dt on the simulation clock (SUMO shows a vehicle one
    # step after its depart time).
    k = np.rint((raw.t - entry[veh]) / dt).astype(np.int64) - 1
    keep = (k >= 0) & (k < lengths[veh])
    kk, vv = k[keep], veh[keep]
    idx = offsets[vv] + kk
    last = kk == lengths[vv] - 1
    rec_pos, rec_spd = pos_all[idx], speed_all[idx]
    action = np.where(last, rec_spd, speed_all[np.minimum(idx + 1, offsets[vv + 1] - 1)])
    terminal = raw.terminal[keep] | last
    # A vehicle whose record ends here is terminal (no next step), not truncated.
    truncated = raw.truncated[keep] & ~terminal
    # The kept rows of a vehicle may end before its replay rows do: its last kept row closes
    # its episode.
    if len(vv):
        order = np.lexsort((raw.t[keep], vv))
        is_last = np.r_[vv[order][1:] != vv[order][:-1], True]
        ends = order[is_last]
        open_end = ~(terminal[ends] | truncated[ends])
        terminal[ends[open_end]] = True
    dpos = raw.position[keep] - rec_pos
    dspd = raw.speed[keep] - rec_spd
    # Recorded frames due within the horizon, and those the replay has a row for.
    due = np.maximum(np.minimum(np.floor((horizon - entry) / dt + 1e-9), lengths), 0)
    kept_per_vehicle = np.bincount(vv, minlength=n_veh)
    replay = {
        "rows": int(keep.sum()),
        "recorded_frames_due": int(due.sum()),
        "recorded_frames_not_replayed": int(np.maximum(due - kept_per_vehicle, 0).sum()),
        "replayed_rows_after_record": int((k >= lengths[veh]).sum()),
        "replayed_rows_before_record": int((k < 0).sum()),
        "position_error_rmse": float(np.sqrt(np.mean(dpos**2))) if len(dpos) else 0.0,
        "position_error_max": float(np.max(np.abs(dpos))) if len(dpos) else 0.0,
        "position_error_p95": float(np.percentile(np.abs(dpos), 95)) if len(dpos) else 0.0,
        "speed_error_rmse": float(np.sqrt(np.mean(dspd**2))) if len(dspd) else 0.0,
        "speed_error_max": float(np.max(np.abs(dspd))) if len(dspd) else 0.0,
        "vehicles_replayed": int((kept_per_vehicle > 0).sum()),
        "stats": raw.meta.get("stats", {}),
        "note": ("position/speed/action columns are the record; the replay's own positions "
                 "differ by position_error_* (dynamics clipping, insertion, leaving the route "
                 "early)"),
    }
    meta = dict(raw.meta)
    meta["ngsim"] = {
        "source": prep.source, "mapping_key": prep.key, "mapping_version": MAPPING_VERSION,
        "mapping_report": str(prep.folder / "report.json"),
        "mapping_summary": prep.report.get("summary", ""),
        "unmapped_reasons": prep.report.get("reasons", {}),
        "route_position_source": "speeds (pos[k] = pos[k-1] + v[k] * dt)",
        "replay": replay,
    }
    cols = {c: getattr(raw, c)[keep] for c in ("t", "vehicle", "lane", "obs")}
    return Demonstrations(
        t=cols["t"], vehicle=cols["vehicle"].astype(np.int32), lane=cols["lane"],
        position=rec_pos.astype(np.float64), speed=rec_spd.astype(np.float64), obs=cols["obs"],
        action=action.astype(np.float32), terminal=terminal.astype(bool),
        truncated=truncated.astype(bool), meta=meta)
