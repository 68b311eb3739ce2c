"""Distributional realism: does the simulated traffic *look* like the expert's?

The paper scores a simulator by how closely each vehicle tracks its expert twin (RMSE, in
:mod:`benchmark.metrics`; it stays the primary metric). Traffic engineers judge a simulator by
the distributions of what it produces instead: travel times, speeds, headways, stops,
accelerations, queues and discharge at the signals. This module extracts those samples from a
trajectory log and compares the simulated run's sample with the expert's as distributions:

* **Wasserstein-1** (earth mover's distance), in the feature's own unit: how far, on average,
  the simulated values must move to become the expert's;
* **Kolmogorov-Smirnov** statistic: the largest gap between the two ECDFs (0..1);
* **energy distance** ``sqrt(2 * integral (F - G)^2 dx)``, the 1-D energy distance as
  :func:`scipy.stats.energy_distance` defines it (in the square root of the feature's unit).

All three are computed exactly from the two ECDFs (:func:`distribution_distances`).

Both runs are read in the same way, from what the evaluation log and the demonstrations both
carry (:class:`~benchmark.env.core.TrajectoryLog` columns ``t, vehicle, position, speed, lane``
and ``gap``: the observation's bumper-to-bumper gap to the leader, stored in the log by the
same code that builds the observation; the demonstrations carry it in ``obs``, so their files
are unchanged: :meth:`benchmark.demos.Demonstrations.trajectory`). Rows after the horizon are
dropped from both, as the RMSE does.

The **noise floor** of each distance is the Expert reference row of the trajectory protocol:
the expert re-run under the evaluation seed against its own demonstrations recorded under the
demonstration seed, i.e. the same metric between two expert runs that differ only in a seed.

The **composite realism score** (:func:`composite`) is the weighted mean over features of
``W1 / scale``; the scales and weights are :data:`FEATURES` (stated in the README too). Lower
is better; 0 means every distribution equals the expert's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Speed below which a vehicle counts as halted (m/s): SUMO's ``getLastStepHaltingNumber``.
HALT_SPEED = 0.1
#: Minimum own speed for a time-headway sample (m/s): below it ``gap / speed`` measures
#: standing, not following, and runs off to infinity.
HEADWAY_MIN_SPEED = 1.0
#: The observation's cap for "no leader" (m); equal to :data:`benchmark.env.core.FAR`
#: (restated so this module imports no simulator code; a unit test checks they agree).
NO_LEADER_GAP = 200.0


@dataclass(frozen=True)
class Feature:
    """One distributional feature.

    Attributes:
        name: Identifier (metric names are ``realism_w1_<name>`` and so on).
        label: Short human label.
        unit: Unit of a sample (and of its W1 and energy distance).
        scale: W1 that counts as one unit of unrealism in the composite (in ``unit``): a
            difference a traffic engineer would notice.
        weight: Weight in the composite.
        description: What one sample is.
    """

    name: str
    label: str
    unit: str
    scale: float
    weight: float
    description: str


#: The features, their composite scales and weights: the one place they are defined.
FEATURES: tuple[Feature, ...] = (
    Feature("travel_time", "Travel time", "s", 10.0, 1.0,
            "per vehicle: time in the network (steps present x step length), until it left "
            "or the horizon"),
    Feature("speed", "Speed", "m/s", 1.0, 1.0, "per vehicle and step: speed"),
    Feature("headway", "Time headway", "s", 0.5, 1.0,
            "per vehicle and step with a leader within 200 m and own speed >= 1 m/s: "
            "bumper-to-bumper gap / own speed"),
    Feature("stops", "Stops", "", 0.5, 1.0,
            "per vehicle: number of stops (maximal runs of steps at speed < 0.1 m/s)"),
    Feature("stop_time", "Stop time", "s", 10.0, 1.0,
            "per vehicle: total time at speed < 0.1 m/s"),
    Feature("accel", "Acceleration", "m/s^2", 0.25, 1.0,
            "per vehicle and pair of consecutive steps: speed change / step length"),
    Feature("jerk", "Jerk", "m/s^3", 0.5, 1.0,
            "per vehicle and three consecutive steps: acceleration change / step length"),
    Feature("queue", "Queue", "veh", 1.0, 1.0,
            "per signalised approach (incoming edge) and step: vehicles on it at speed "
            "< 0.1 m/s (one waiting inside the junction counts on the lane it came from)"),
    Feature("throughput", "Throughput", "veh/cycle", 1.0, 1.0,
            "per signalised approach and signal cycle: vehicles that left the approach"),
)

FEATURE_BY_NAME: dict[str, Feature] = {f.name: f for f in FEATURES}

#: Distances stored per feature, in metric-name order.
DISTANCES: tuple[str, ...] = ("w1", "ks", "energy")

#: Name of the composite metric.
SCORE = "realism_score"


def metric_name(distance: str, feature: str) -> str:
    """The stored metric name of one distance of one feature, e.g. ``realism_w1_speed``."""
    return f"realism_{distance}_{feature}"


# ---------------------------------------------------------------------------------------------
# Distances between two samples
# ---------------------------------------------------------------------------------------------


def _ecdf_gaps(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``|F_a - F_b|`` on each interval between consecutive points of the pooled sample, and
    the interval widths (both ECDFs are constant on each)."""
    a = np.sort(np.asarray(a, dtype=np.float64))
    b = np.sort(np.asarray(b, dtype=np.float64))
    pooled = np.sort(np.concatenate([a, b]))
    fa = np.searchsorted(a, pooled[:-1], side="right") / len(a)
    fb = np.searchsorted(b, pooled[:-1], side="right") / len(b)
    return np.abs(fa - fb), np.diff(pooled)


def wasserstein1(a: np.ndarray, b: np.ndarray) -> float:
    """Wasserstein-1 distance between two 1-D samples: ``integral |F_a - F_b| dx``.

    NaN if either sample is empty.
    """
    if len(a) == 0 or len(b) == 0:
        return float("nan")
    gap, width = _ecdf_gaps(a, b)
    return float(np.sum(gap * width))


def ks_statistic(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sample Kolmogorov-Smirnov statistic ``sup |F_a - F_b|`` (0..1); NaN if empty."""
    if len(a) == 0 or len(b) == 0:
        return float("nan")
    gap, _ = _ecdf_gaps(a, b)
    # The sup is reached on an interval between pooled points (after the last, both are 1).
    return float(gap.max()) if len(gap) else 0.0


def energy_distance(a: np.ndarray, b: np.ndarray) -> float:
    """1-D energy distance ``sqrt(2 E|X-Y| - E|X-X'| - E|Y-Y'|)``, computed exactly as
    ``sqrt(2 * integral (F_a - F_b)^2 dx)`` (Szekely's identity; as
    :func:`scipy.stats.energy_distance`). NaN if either sample is empty."""
    if len(a) == 0 or len(b) == 0:
        return float("nan")
    gap, width = _ecdf_gaps(a, b)
    return float(np.sqrt(2.0 * np.sum(gap ** 2 * width)))


def distribution_distances(a: np.ndarray, b: np.ndarray) -> dict[str, float]:
    """All of :data:`DISTANCES` between two samples."""
    return {"w1": wasserstein1(a, b), "ks": ks_statistic(a, b), "energy": energy_distance(a, b)}


# ---------------------------------------------------------------------------------------------
# Samples from a trajectory
# ---------------------------------------------------------------------------------------------


def approach_of_lanes(lane_ids: list[str], signal_cycles: dict[int, float],
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Group the signalised lanes into approaches (incoming edges).

    A SUMO lane id is ``<edge>_<index>``; the lanes of one edge form one approach, so a lane
    change on the approach is not a departure from it.

    Args:
        lane_ids: The lane index space of the trajectory's ``lane`` column.
        signal_cycles: Lane index -> cycle length (s) of the signal at that lane's end, for
            the lanes that end at a signal (the simulation's ``signal_cycles()``).

    Returns:
        ``(approach [L], cycle [A])``: each lane's approach index (-1: not signalised) and
        each approach's cycle length (the longest of its lanes').
    """
    approach = np.full(len(lane_ids), -1, dtype=np.int64)
    keys: dict[str, int] = {}
    cycles: list[float] = []
    for lane, cycle in sorted(signal_cycles.items()):
        edge = lane_ids[lane].rsplit("_", 1)[0]
        k = keys.setdefault(edge, len(keys))
        if k == len(cycles):
            cycles.append(float(cycle))
        cycles[k] = max(cycles[k], float(cycle))
        approach[lane] = k
    return approach, np.asarray(cycles, dtype=np.float64)


def _clip_horizon(traj: dict[str, np.ndarray], horizon: float, step_length: float,
                  ) -> dict[str, np.ndarray]:
    """Rows at or before the horizon, sorted by vehicle then time."""
    keep = (np.rint(np.asarray(traj["t"]) / step_length) <= round(horizon / step_length)) \
        & (np.asarray(traj["vehicle"]) >= 0)
    cols = {k: np.asarray(v)[keep] for k, v in traj.items()}
    order = np.lexsort((cols["t"], cols["vehicle"]))
    return {k: v[order] for k, v in cols.items()}


def _runs(flag: np.ndarray, same_vehicle: np.ndarray) -> np.ndarray:
    """Start rows of maximal runs of True in ``flag`` (rows sorted by vehicle, then time;
    ``same_vehicle[i]`` says row ``i`` continues row ``i-1``'s vehicle at the next step)."""
    prev = np.r_[False, flag[:-1]] & same_vehicle
    return flag & ~prev


def features(traj: dict[str, np.ndarray], *, horizon: float, step_length: float,
             approach: np.ndarray, cycles: np.ndarray) -> dict[str, np.ndarray]:
    """The samples of every :data:`FEATURES` entry from one trajectory.

    Args:
        traj: Columns ``t, vehicle, position, speed, lane, gap`` (TrajectoryLog layout; a
            log without ``gap`` gives an empty headway sample).
        horizon: Simulated seconds compared (later rows are dropped).
        step_length: Seconds per step.
        approach: Lane index -> approach index, -1 if the lane does not end at a signal
            (:func:`approach_of_lanes`).
        cycles: Approach index -> signal cycle length (s).

    Returns:
        Feature name -> 1-D float64 sample.
    """
    c = _clip_horizon(traj, horizon, step_length)
    dt = float(step_length)
    veh = c["vehicle"].astype(np.int64)
    spd = c["speed"].astype(np.float64)
    step = np.rint(c["t"] / dt).astype(np.int64)
    n = len(veh)
    # Row i continues row i-1: same vehicle, next step (a vehicle is logged every step it is
    # present, so a break only happens between vehicles).
    cont = np.r_[False, (veh[1:] == veh[:-1]) & (step[1:] == step[:-1] + 1)] if n else \
        np.zeros(0, dtype=bool)
    out: dict[str, np.ndarray] = {}

    first = np.r_[True, veh[1:] != veh[:-1]] if n else np.zeros(0, dtype=bool)
    vstart = np.flatnonzero(first)
    rows_per_vehicle = np.diff(np.r_[vstart, n])
    out["travel_time"] = rows_per_vehicle * dt
    out["speed"] = spd.copy()

    if "gap" in c:
        gap = c["gap"].astype(np.float64)
        ok = (gap < NO_LEADER_GAP - 1e-6) & (spd >= HEADWAY_MIN_SPEED)
        out["headway"] = gap[ok] / spd[ok]
    else:
        out["headway"] = np.zeros(0)

    halted = spd < HALT_SPEED
    stop_start = _runs(halted, cont)
    vrow = np.cumsum(first) - 1  # vehicle number (0..V-1) of each row
    n_veh = len(vstart)
    out["stops"] = np.bincount(vrow[stop_start], minlength=n_veh).astype(np.float64)
    out["stop_time"] = np.bincount(vrow[halted], minlength=n_veh).astype(np.float64) * dt

    acc = np.diff(spd) / dt if n else np.zeros(0)
    acc_ok = cont[1:] if n else np.zeros(0, dtype=bool)
    out["accel"] = acc[acc_ok]
    jerk = np.diff(acc) / dt if len(acc) else np.zeros(0)
    jerk_ok = (acc_ok[1:] & acc_ok[:-1]) if len(acc) else np.zeros(0, dtype=bool)
    out["jerk"] = jerk[jerk_ok]

    n_app = len(cycles)
    lane = c["lane"].astype(np.int64)
    known = (lane >= 0) & (lane < len(approach))
    app = np.full(n, -1, dtype=np.int64)
    app[known] = approach[lane[known]]
    n_steps = int(round(horizon / dt))
    if n_app and n_steps:
        # Queue: halted vehicles per approach and step, zeros included (steps 1..n_steps).
        q = np.zeros((n_steps, n_app), dtype=np.float64)
        on = halted & (app >= 0) & (step >= 1) & (step <= n_steps)
        np.add.at(q, (step[on] - 1, app[on]), 1.0)
        out["queue"] = q.reshape(-1)
        # Throughput: a vehicle leaves an approach when its next row is off that edge (a
        # vehicle inside the junction still reports the lane it came from). Counted in
        # whole cycles from t = 0; a horizon shorter than a cycle gives one short window.
        left = np.zeros(n, dtype=bool)  # row i is the vehicle's last on its approach
        left[:-1] = (app[:-1] >= 0) & cont[1:] & (app[1:] != app[:-1])
        t_left = c["t"][np.roll(left, 1)]  # the time of the row after it (left[-1] is False)
        a_left = app[left]
        samples = []
        for k in range(n_app):
            cyc = float(cycles[k]) if cycles[k] > 0 else float(horizon)
            n_win = max(int(np.floor(horizon / cyc + 1e-9)), 1)
            win = np.floor((t_left[a_left == k] - 1e-9) / cyc).astype(np.int64)
            win = win[(win >= 0) & (win < n_win)]
            samples.append(np.bincount(win, minlength=n_win).astype(np.float64))
        out["throughput"] = np.concatenate(samples)
    else:
        out["queue"] = np.zeros(0)
        out["throughput"] = np.zeros(0)
    return out


def lane_lengths(demos_obs: np.ndarray, lane: np.ndarray, n_lanes: int,
                 length_column: int) -> np.ndarray:
    """Each lane's length (m) read from observations (their ``lane_length`` feature); NaN
    for a lane no row was on."""
    out = np.full(n_lanes, np.nan)
    ok = (lane >= 0) & (lane < n_lanes)
    out[lane[ok]] = np.asarray(demos_obs, dtype=np.float64)[ok, length_column]
    return out


#: Seconds of one cell of the fundamental diagram (:func:`fundamental_diagram`).
FD_WINDOW = 60.0


def fundamental_diagram(traj: dict[str, np.ndarray], *, lengths: np.ndarray, horizon: float,
                        step_length: float, window: float = FD_WINDOW,
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Density and flow per lane and time window, by Edie's generalised definitions.

    For a lane of length ``L`` and a window of ``T`` seconds, with the time ``TTS`` and the
    distance ``TTD`` that vehicles spent and drove on it: density ``k = TTS / (L T)`` and flow
    ``q = TTD / (L T)``. A vehicle inside a junction counts on the lane it came from (the
    log's lane column), in both runs alike.

    Args:
        traj: Columns ``t, vehicle, speed, lane``.
        lengths: Lane index -> length (m); lanes with NaN are left out.
        horizon: Simulated seconds (later rows are dropped).
        step_length: Seconds per step.
        window: Seconds per cell (the horizon if shorter).

    Returns:
        ``(k veh/km, q veh/h)`` of every (lane, window) cell that had a vehicle.
    """
    c = _clip_horizon(traj, horizon, step_length)
    win = min(float(window), float(horizon))
    n_win = max(int(np.floor(horizon / win + 1e-9)), 1)
    lane = c["lane"].astype(np.int64)
    w = np.minimum(np.floor((c["t"] - 1e-9) / win).astype(np.int64), n_win - 1)
    ok = (lane >= 0) & (lane < len(lengths)) & (w >= 0)
    ok[ok] &= np.isfinite(lengths[lane[ok]]) & (lengths[lane[ok]] > 0)
    tts = np.zeros((len(lengths), n_win))
    ttd = np.zeros((len(lengths), n_win))
    np.add.at(tts, (lane[ok], w[ok]), step_length)
    np.add.at(ttd, (lane[ok], w[ok]), c["speed"][ok] * step_length)
    cell = tts > 0
    area = np.broadcast_to(lengths[:, None], tts.shape)[cell] * win
    return tts[cell] / area * 1000.0, ttd[cell] / area * 3600.0


# ---------------------------------------------------------------------------------------------
# Metrics of a run
# ---------------------------------------------------------------------------------------------


def composite(w1: dict[str, float], expert_has: dict[str, bool] | None = None) -> float:
    """The composite realism score: ``sum_f weight_f * W1_f / scale_f / sum_f weight_f``.

    Features the expert has no sample of (e.g. queues on a network without signals) are left
    out for every method alike. A feature the expert has but the simulated run has not (its
    W1 is NaN, e.g. no vehicle ever moved, so no headway) makes the score NaN: the run cannot
    be judged on it, and leaving it out would reward the failure.

    Args:
        w1: Feature name -> W1 distance.
        expert_has: Feature name -> whether the expert's sample is non-empty (all if None).
    """
    num = den = 0.0
    for f in FEATURES:
        if expert_has is not None and not expert_has.get(f.name, False):
            continue
        v = w1.get(f.name, float("nan"))
        if not np.isfinite(v):
            return float("nan")
        num += f.weight * v / f.scale
        den += f.weight
    return num / den if den > 0 else float("nan")


def realism_metrics(expert: dict[str, np.ndarray], sim: dict[str, np.ndarray], *,
                    horizon: float, step_length: float, lane_ids: list[str],
                    signal_cycles: dict[int, float]) -> dict[str, float]:
    """Every realism metric of a simulated run against the expert's trajectory.

    Args:
        expert: The demonstrations' trajectory (``Demonstrations.trajectory()``).
        sim: The evaluated run's log (``TrajectoryLog.arrays()``).
        horizon: Simulated seconds compared.
        step_length: Seconds per step.
        lane_ids: The lane index space of both trajectories' ``lane`` column.
        signal_cycles: Lane index -> cycle (s) of the signal at its end (the simulation's).

    Returns:
        ``realism_<distance>_<feature>`` for each of :data:`DISTANCES` and :data:`FEATURES`,
        and ``realism_score`` (:func:`composite`).
    """
    approach, cycles = approach_of_lanes(lane_ids, signal_cycles)
    fe, fs = (features(traj, horizon=horizon, step_length=step_length, approach=approach,
                       cycles=cycles) for traj in (expert, sim))
    out: dict[str, float] = {}
    w1: dict[str, float] = {}
    for f in FEATURES:
        d = distribution_distances(fe[f.name], fs[f.name])
        w1[f.name] = d["w1"]
        for name in DISTANCES:
            out[metric_name(name, f.name)] = d[name]
    out[SCORE] = composite(w1, {f.name: len(fe[f.name]) > 0 for f in FEATURES})
    return out
