"""The hand-crafted reward of the paper's appendix (ground truth of the reward protocols).

    r = -[ ((v - v_des) / v_max)^2 + lambda * ((g - g_des) / g_min)^2 ]  -  P * ran_red

with lambda = 1, v_max = 11 m/s, g_min = 25 m (paper, Sec. 5.3), where ``g`` is the gap to
the preceding vehicle or to a red signal. The paper's figure that defines ``v_des`` and
``g_des`` is missing from its source; this is our reconstruction, from the text ("the vehicle
desires to keep a speed as high as the max speed when possible, and to decelerate to a safe
speed if it is too close to a preceding vehicle or a red traffic signal. In addition, the
vehicle aims to maintain a gap from the preceding vehicle larger or equal to the minimum
gap") and from the figure's caption, whose inputs are the vehicle's own speed ``v``, the
leader's ``v_l``, ``v_max``, ``g_min`` and ``g``:

* **The safe gap grows with speed** (a time headway, as in every car-following model):
  ``g_safe(v) = S0 + tau_h * v`` with ``tau_h = 2 s`` and the standstill gap ``S0 = g_min -
  tau_h * v_max = 3 m``, so that ``g_safe(v_max) = g_min``: the paper's "given minimum gap" is
  the safe gap at the speed limit.
* **Behind a leader** (speed ``v_l``, gap ``g``): ``g_des = max(g, g_safe(v))``, no gap penalty
  at or beyond the safe gap for the vehicle's own speed and a quadratic one inside it;
  ``v_des = clip(v_l + (g - g_safe(v_l)) / tau_h, 0, v_max)``, the speed that closes (or opens)
  the gap to the leader's safe gap in ``tau_h`` (it simplifies to Newell's ``(g - S0) /
  tau_h``). Steady following at the safe headway, at any speed and standing in a queue
  included, is reward 0.
* **Before a red or yellow signal** nearer than the leader: the obstacle is the stop line
  minus a stopping margin of ``STOP_MARGIN`` = 2 m, at gap ``g_s``. ``v_des = clip(g_s / tau_h,
  0, v_max)`` (slow down to stop at the line) and **no gap term**: the text asks for the
  minimum gap from the *preceding vehicle* only.
* **Running a red light** (crossing a stop line whose link is red during the step, as the
  environment counts it: ``StepBatch.ran_red``) costs a one-off ``RED_LIGHT_PENALTY`` = 10.
  A state-only reward cannot see a crossing (right after it the vehicle is on the junction
  with nothing ahead), so without this term driving through saves the stop-and-go cost,
  which is at most ~3 (braking from 11 m/s and accelerating back at 2 m/s^2 costs
  sum_k ((11 - 2k) / 11)^2 ~ 2.4). The penalty is a few times that; it is part of the
  ground truth, not something methods are told.
* **Overlapping the leader** (a negative bumper-to-bumper gap: a collision, which the
  environment lets stand, SUMO's ``collision.action`` being ``warn``) costs
  ``COLLISION_PENALTY`` = 10 per step. The gap term alone prices it at most ~1 per step, and
  a vehicle can drive through a stopped queue in one or two steps: 20 episodes of PS-TRPO on
  HZ-3 at ``paper`` without this term learned to do so (1,868 collisions in an hour).

With nothing within reach, ``v_des = v_max`` and the reward is 0 at ``v = v_max``.

Why not the constant ``g_des = max(g, g_min)`` and ``v_des = clip(v_l + (g - g_min) / tau_h,
0, v_max)`` (our first reconstruction): it asks for 25 m even standing still, so every vehicle
waiting in a queue at SUMO's jam gap (2.5 m) paid ((2.5 - 25) / 25)^2 = 0.81 per second and
following at 5 m/s at a 2 s headway cost 0.43 per second. Waiting behind a red became the
most expensive thing a vehicle could do: the reward-optimal policy learned to drive through
reds (about 600 violations per hour on HZ-3 at ``paper``, as many as the imitation learners),
and a red-light penalty large enough to stop that (100) made it brake into rear-end
collisions instead (31 in 300 s). Under the safe-gap form a vehicle stopped in a queue pays
nothing, so a red light costs only the stop. Measured on HZ-3 at ``ci`` (300 s): SUMO's IDM
scores -0.007 under it (-0.127 under the first form) and the reward's one-step lookahead
driver -0.006 with 0 violations (``benchmark/learners/reward_rl.py``, ``ResidualWindow``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from benchmark.env.core import feature_index
from benchmark.env.make import make_sim
from benchmark.evaluate import n_scheduled, rollout
from benchmark.metrics import run_summary

LAMBDA = 1.0
V_MAX = 11.0
G_MIN = 25.0
TAU_H = 2.0
#: Standstill gap (m): the safe gap at speed 0, chosen so that the safe gap at v_max is g_min.
S0 = G_MIN - TAU_H * V_MAX
#: Metres before the stop line a vehicle should stop at a red or yellow signal.
STOP_MARGIN = 2.0
#: One-off reward for crossing a stop line on red (see the module docstring for the size).
RED_LIGHT_PENALTY = 10.0
#: Reward per step of overlapping the leader (a negative gap: a collision).
COLLISION_PENALTY = 10.0


def safe_gap(v: np.ndarray | float) -> np.ndarray:
    """The safe gap at speed ``v``: ``S0 + tau_h * v`` (``g_min`` at ``v_max``)."""
    return S0 + TAU_H * np.asarray(v, dtype=np.float64)


def desired(v: np.ndarray, v_l: np.ndarray, g: np.ndarray, signal: np.ndarray | None = None
            ) -> tuple[np.ndarray, np.ndarray]:
    """Desired speed and gap of a vehicle at speed ``v`` behind an obstacle of speed ``v_l`` at
    gap ``g`` (vectorised).

    Args:
        v: Own speed (sets the safe gap of the gap term).
        v_l: Obstacle speed (the leader's; 0 for a stop line).
        g: Gap to the obstacle (m).
        signal: True where the obstacle is a red/yellow stop line (no minimum gap applies);
            None means a leader everywhere.
    """
    v_des = np.clip(v_l + (g - safe_gap(v_l)) / TAU_H, 0.0, V_MAX)
    g_des = np.maximum(g, safe_gap(v))
    if signal is not None:
        v_des = np.where(signal, np.clip(g / TAU_H, 0.0, V_MAX), v_des)
        g_des = np.where(signal, g, g_des)
    return v_des, g_des


def reward_from(v: np.ndarray, v_l: np.ndarray, g: np.ndarray,
                signal: np.ndarray | None = None) -> np.ndarray:
    """The reward of speed ``v`` behind an obstacle of speed ``v_l`` at gap ``g`` (no red-light
    crossing; a negative gap to a leader is a collision); ``signal`` as in :func:`desired`."""
    v_des, g_des = desired(v, v_l, g, signal)
    r = -(((v - v_des) / V_MAX) ** 2 + LAMBDA * ((g - g_des) / G_MIN) ** 2)
    overlap = g < 0.0 if signal is None else (g < 0.0) & ~np.asarray(signal, dtype=bool)
    return r - COLLISION_PENALTY * overlap


def obstacle(obs: np.ndarray, n_lanes: int
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Own speed, obstacle speed, gap, and whether the obstacle is a red/yellow stop line
    (else the leader), from observations."""
    f = lambda name: obs[:, feature_index(name, n_lanes)].astype(np.float64)  # noqa: E731
    v = f("speed")
    gap, v_lead = f("gap"), f("leader_speed")
    stop = f("signal") < 1.0
    g_sig = np.maximum(f("signal_distance") - STOP_MARGIN, 0.0)
    use_sig = stop & (g_sig < gap)
    g = np.where(use_sig, g_sig, gap)
    v_l = np.where(use_sig, 0.0, v_lead)
    return v, v_l, g, use_sig


def handcrafted_reward(obs: np.ndarray, n_lanes: int,
                       ran_red: np.ndarray | None = None) -> np.ndarray:
    """Per-vehicle reward of observations ``[N, 11 + n_lanes]``; ``ran_red`` (optional, ``[N]``)
    flags vehicles that crossed a red stop line on the step into that state."""
    if len(obs) == 0:
        return np.zeros(0)
    r = reward_from(*obstacle(obs, n_lanes))
    if ran_red is not None:
        r = r - RED_LIGHT_PENALTY * np.asarray(ran_red, dtype=np.float64)
    return r


class HandcraftedReward:
    """``reward_fn`` for :class:`~benchmark.env.core.TrafficSim`: the reward of the state a
    vehicle reached after its action (for a vehicle that left, the state it left from), minus
    the red-light penalty if it crossed a stop line on red during the step."""

    def __init__(self, n_lanes: int) -> None:
        self.n_lanes = n_lanes

    def __call__(self, obs: np.ndarray, act: np.ndarray, next_obs: np.ndarray,
                 terminated: np.ndarray, ran_red: np.ndarray | None = None) -> np.ndarray:
        return handcrafted_reward(next_obs, self.n_lanes, ran_red)


def mean_reward(vehicle: np.ndarray, reward: np.ndarray) -> float:
    """The paper's r-bar: per vehicle averaged over its time in the network, then over
    vehicles."""
    if len(vehicle) == 0:
        return float("nan")
    uniq, inv = np.unique(vehicle, return_inverse=True)
    sums = np.bincount(inv, weights=reward)
    counts = np.bincount(inv)
    return float(np.mean(sums / counts))


def evaluate_reward(task: Any, horizon: float, policy: Any, seed: int, dynamics: Any, *,
                    scenario: Any) -> dict[str, float]:
    """Roll a policy out under ``dynamics`` and score it by the hand-crafted reward."""
    sim, rewards = rollout(task, horizon, policy, seed, scenario=scenario, dynamics=dynamics,
                           reward_fn=HandcraftedReward(_n_lanes(scenario)))
    if rewards:
        veh = np.concatenate([v for v, _ in rewards])
        rew = np.concatenate([r for _, r in rewards])
    else:
        veh, rew = np.zeros(0, dtype=np.int64), np.zeros(0)
    out = {"mean_reward": mean_reward(veh, rew)}
    out.update(run_summary(sim.stats, n_scheduled=n_scheduled(scenario.route_file, horizon)))
    out["sim_steps"] = float(sim.stats.steps)
    return out


def _n_lanes(scenario: Any) -> int:
    """Lanes of the observation one-hot (read from the net; no simulation is started)."""
    return len(make_sim(scenario, seed=0, horizon=1.0).lane_ids)
