"""Oracles on the observation: the expert's own formula computed from observation features.

A learned method is only read beside what a perfect learner of the observation would do.
:func:`idm_on_observation` is the ``idm`` expert's car-following law (a=2, b=2.5, T=1.2 s,
s0=2.5 m, delta=4; :data:`benchmark.experts.EXPERTS`) evaluated on the 11 physical
features alone: a red (or a yellow the vehicle can still stop for) is a stopped obstacle at
the stop line. It integrates the law in SUMO's IDM sub-steps (``stepping`` 0.25 s), so on
the states the observation describes fully it reproduces SUMO's next speed closely; where it
does not, the observation is missing something (see :func:`one_step_error`, broken down by
state class, which is where a learner's failure should show first).

It is used by the ``IDM-obs`` reference row (``methods/idm_obs.py``) and by the harness's
one-step diagnostic of every speed policy (:mod:`benchmark.evaluate`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from benchmark.env.core import FAR
from benchmark.env.core import feature_index as _col

#: SUMO's default IDM integration step (vType parameter ``stepping``), seconds.
IDM_STEPPING = 0.25
#: SUMO stops this far before a closed stop line (``DIST_TO_STOPLINE_EXPECT_PRIORITY``, m).
STOPLINE_MARGIN = 1.0


@dataclass(frozen=True)
class IdmParams:
    """The IDM law's constants (the ``idm`` expert's, by default).

    Attributes:
        accel: Maximum acceleration a (m/s^2).
        decel: Comfortable deceleration b (m/s^2).
        tau: Desired time headway T (s).
        min_gap: Standstill gap s0 (m).
        delta: Free-road exponent.
        emergency_decel: Hardest braking allowed in one step (m/s^2).
    """

    accel: float = 2.0
    decel: float = 2.5
    tau: float = 1.2
    min_gap: float = 2.5
    delta: float = 4.0
    emergency_decel: float = 4.0


def idm_on_observation(obs: np.ndarray, n_lanes: int, v_max: float, *, step_length: float = 1.0,
                       params: IdmParams = IdmParams(), use_next_limit: bool = True
                       ) -> np.ndarray:
    """Next-step speeds the IDM law gives from the observation features (vectorised).

    Args:
        obs: ``[N, n_lanes + 11]`` observations (:mod:`benchmark.env.core`).
        n_lanes: Width of the lane one-hot.
        v_max: The vehicles' maximum speed (m/s).
        step_length: Seconds per step.
        params: The law's constants.
        use_next_limit: Brake for a slower next lane (the ``next_speed_limit`` feature);
            False gives the oracle of the paper's 11 features only.

    Returns:
        ``[N]`` speeds in ``[0, v_max]``.
    """
    obs = np.asarray(obs, dtype=np.float64)
    v = obs[:, _col("speed", n_lanes)]
    v0 = np.minimum(obs[:, _col("speed_limit", n_lanes)], v_max)
    gap = obs[:, _col("gap", n_lanes)]
    v_lead = obs[:, _col("leader_speed", n_lanes)]
    signal = obs[:, _col("signal", n_lanes)]
    sig_dist = obs[:, _col("signal_distance", n_lanes)]
    in_junction = obs[:, _col("exiting", n_lanes)] > 0.5
    has_leader = gap < FAR - 1e-6
    # A red stop line is a stopped obstacle; a yellow one too if the vehicle can still stop
    # before it at the comfortable deceleration (SUMO's drivers do the same).
    can_stop = v * v / (2.0 * params.decel) <= sig_dist - STOPLINE_MARGIN
    stop_line = ~in_junction & (sig_dist < FAR - 1e-6) & (
        (signal < 0.25) | ((signal < 0.75) & can_stop))
    follow = _idm_substeps(v, v0, np.where(has_leader, gap, np.inf), v_lead, True, step_length,
                           params)
    stop_gap = np.maximum(sig_dist - STOPLINE_MARGIN, 0.0)
    stop = _idm_substeps(v, v0, np.where(stop_line, stop_gap, np.inf), np.zeros_like(v), False,
                         step_length, params)
    # As SUMO's IDM stopSpeed: at the line (gap under 1 cm) the answer is to stand.
    stop = np.where(stop_gap < 0.01, 0.0, stop)
    nxt = np.minimum(follow, np.where(stop_line, stop, np.inf))
    if use_next_limit:
        # A slower lane ahead (a turn's internal lane), as SUMO's IDM freeSpeed handles it:
        # while faster than that limit, the start of the slower lane is a standing obstacle
        # at max(distance, secure gap), the secure gap being the brake gap of the new limit
        # (v T + v^2 / 2b); closer than the secure gap, never above the new limit.
        v_next = obs[:, _col("next_speed_limit", n_lanes)]
        to_end = np.maximum(obs[:, _col("lane_length", n_lanes)]
                            - obs[:, _col("lane_position", n_lanes)], 0.0)
        slower = ~in_junction & (v_next < v0 - 1e-6) & (v > v_next)
        secure = v_next * params.tau + v_next ** 2 / (2.0 * params.decel)
        brake = _idm_substeps(v, v0, np.where(slower, np.maximum(to_end, secure), np.inf),
                              np.zeros_like(v), False, step_length, params)
        brake = np.where(to_end < secure, np.minimum(brake, v_next), brake)
        nxt = np.minimum(nxt, np.where(slower, brake, np.inf))
    lo = np.maximum(v - params.emergency_decel * step_length, 0.0)
    hi = np.minimum(v + params.accel * step_length, v0)
    return np.clip(nxt, lo, np.maximum(hi, lo)).clip(0.0, v_max)


def _idm_substeps(v: np.ndarray, v0: np.ndarray, gap: np.ndarray, v_lead: np.ndarray,
                  with_min_gap: bool, dt: float, p: IdmParams) -> np.ndarray:
    """SUMO's IDM update: ``dt / stepping`` Euler sub-steps of the IDM acceleration."""
    n = max(1, int(dt / IDM_STEPPING + 0.5))
    h = dt / n
    two_sqrt_ab = 2.0 * np.sqrt(p.accel * p.decel)
    s0 = p.min_gap if with_min_gap else 0.0
    speed = v.copy()
    g = gap.copy()
    finite = np.isfinite(g)
    for _ in range(n):
        s_star = s0 + np.maximum(0.0, speed * p.tau + speed * (speed - v_lead) / two_sqrt_ab)
        inter = np.where(finite, (s_star / np.maximum(np.where(finite, g, 1.0), 1e-6)) ** 2, 0.0)
        acc = p.accel * (1.0 - (speed / np.maximum(v0, 1e-6)) ** p.delta - inter)
        new = np.maximum(speed + acc * h, 0.0)
        # A sub-step that reached the obstacle stands (at zero speed the law's interaction
        # term vanishes without a standstill gap, and it would drive on).
        new = np.where(finite & (g <= 0.0), 0.0, new)
        g = np.where(finite, g - (0.5 * (speed + new) - v_lead) * h, g)
        speed = new
    return speed


#: State classes of the one-step diagnostic, in report order.
STATE_CLASSES: tuple[str, ...] = ("free", "following", "signal", "queued", "junction")


def state_classes(obs: np.ndarray, n_lanes: int, *, near: float = 50.0) -> np.ndarray:
    """The state class of each observation row (indices into :data:`STATE_CLASSES`).

    ``junction``: inside a junction. ``queued``: not moving (< 0.1 m/s). ``signal``: first
    vehicle of its lane, within ``near`` m of a red or yellow stop line. ``following``: a
    leader within ``near`` m. ``free``: everything else. The first that applies wins.
    """
    v = obs[:, _col("speed", n_lanes)]
    gap = obs[:, _col("gap", n_lanes)]
    signal = obs[:, _col("signal", n_lanes)]
    sig_dist = obs[:, _col("signal_distance", n_lanes)]
    leader_first = obs[:, _col("is_leader", n_lanes)] > 0.5
    junction = obs[:, _col("exiting", n_lanes)] > 0.5
    cls = np.zeros(len(obs), dtype=np.int64)
    cls[gap < near] = 1
    cls[leader_first & (signal < 0.75) & (sig_dist < near)] = 2
    cls[v < 0.1] = 3
    cls[junction] = 4
    return cls


def one_step_error(predicted: np.ndarray, target: np.ndarray, obs: np.ndarray,
                   n_lanes: int, valid: np.ndarray | None = None) -> dict[str, float]:
    """MAE and 99th percentile of ``|predicted - target|`` overall and by state class.

    Args:
        predicted: ``[N]`` next-step speeds a policy chose.
        target: ``[N]`` the expert's next-step speeds.
        obs: ``[N, D]`` the states.
        n_lanes: Width of the lane one-hot.
        valid: Rows to score (e.g. not the terminal/truncated rows, whose target is made up).

    Returns:
        ``onestep_mae``, ``onestep_p99`` and ``onestep_mae_<class>``, ``onestep_share_<class>``
        for each class of :data:`STATE_CLASSES` (NaN MAE for a class without rows).
    """
    err = np.abs(np.asarray(predicted, np.float64) - np.asarray(target, np.float64))
    keep = np.ones(len(err), dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    err, cls = err[keep], state_classes(np.asarray(obs)[keep], n_lanes)
    out = {"onestep_mae": float(err.mean()) if len(err) else float("nan"),
           "onestep_p99": float(np.percentile(err, 99)) if len(err) else float("nan")}
    for k, name in enumerate(STATE_CLASSES):
        sel = cls == k
        out[f"onestep_mae_{name}"] = float(err[sel].mean()) if sel.any() else float("nan")
        out[f"onestep_share_{name}"] = float(sel.mean()) if len(sel) else float("nan")
    return out


__all__ = ["IdmParams", "idm_on_observation", "one_step_error", "state_classes",
           "STATE_CLASSES", "IDM_STEPPING"]


class IdmObsPolicy:
    """:func:`idm_on_observation` as a speed policy (``act(obs, ids)``): the ``IDM-obs``
    reference row, and the ``idm`` expert's queryable stand-in for interactive learners
    (``Expert.query_policy``, DAgger)."""

    def __init__(self, n_lanes: int, v_max: float, step_length: float,
                 params: IdmParams = IdmParams()) -> None:
        self.n_lanes, self.v_max, self.step_length, self.params = (int(n_lanes), float(v_max),
                                                                   float(step_length), params)

    def act(self, obs: np.ndarray, ids: list[str]) -> np.ndarray:
        """Next-step speeds for ``obs [N, n_lanes + N_FEATURES]``."""
        return idm_on_observation(obs, self.n_lanes, self.v_max, step_length=self.step_length,
                                  params=self.params)
