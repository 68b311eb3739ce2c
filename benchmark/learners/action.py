"""How the learned speed policies (BC, MA-GAIL, PS-AIRL, the reward-optimal expert) turn a
Beta sample into a vehicle's next-step speed: the action parameterisation.

Three choices, set per plugin by its ``action`` parameter:

* ``"speed"`` (the default) -- the action *is* the next-step speed, a Beta over ``[0, v_max]`` (the paper's
  wording). The environment then clips it to what the dynamics allow,
  ``[v - decel * dt, v + accel * dt]``. Most of ``[0, v_max]`` is infeasible from any given
  speed, so many actions do the same thing; a discriminator that sees the raw action can tell
  the policy from the expert by that alone; and the expert's point masses at the boundaries
  (stopped in a queue: 28% of IDM's actions on HZ-3; cruising at v_max: 9%) get a log-density
  near -150 (measured on hz3, ``ci``).
* ``"window"`` -- the action ``u`` picks a point of the feasible interval:
  ``speed = lo + clip(u, 0, 1) * (hi - lo)`` with ``lo = max(v - decel dt, 0)`` and
  ``hi = min(v + accel dt, v_max)``, ``v`` read from the observation. Every action is feasible,
  "brake as hard as allowed" and "hold v_max" are one fixed value each, and the Beta's support
  is widened by ``margin`` on both sides, ``[-margin, 1 + margin]``, so those boundary actions
  are interior points with a finite density (actions beyond ``[0, 1]`` are clipped: the usual
  clipped-distribution treatment). The expert's speeds map to ``u`` through the same window.
* ``"accel"`` -- the action ``u`` picks an *acceleration*: ``speed = v + (-decel + u (accel +
  decel)) dt``, then clipped to ``[0, v_max]``. Unlike the window, the interval is not cut at
  0 and v_max, so every ``u`` means the same acceleration from every speed: "cruise" is
  ``u = decel / (accel + decel)`` whether the vehicle is at v_max or stopped, and a stopped
  vehicle stays at exactly 0 for every braking ``u`` (a Beta sample over speeds or over the
  window is never exactly 0, so a sampled policy cannot hold a stop: it creeps). The
  discriminator and ``log pi`` see the *effective* ``u`` (the one that reproduces the speed
  driven), so samples beyond what the speed range allows look like the boundary.

Measured (hz3, 2026-12-12; ``python -m benchmark``-equivalent fits, one run each unless stated),
the window does **not** help, so ``speed`` stays the default and ``window`` is an ablation:

* BC at ``ci``, 4 seeds: position RMSE 121-143 m with windows against 106-133 m with speeds,
  red-light violations 17-29 against 5-12 (better in-sample fit, 0.31 against 0.47 m/s, worse
  closed loop).
* PS-AIRL with a 30,000-step budget: 146 m / 29 violations against 144 m / 29; both race at
  v_max (mean travel time 55 s), the discriminator wins either way (accuracy 0.82 / 0.97).
* The reward-optimal expert at ``ci``: mean reward -0.142 against -0.115 (SUMO's IDM: -0.127).

Measured for ``"accel"`` (hz3, 30,000-step fits evaluated over 300 s, 2026-12-12): alone it
does not stop the adversarial learners' racing (PS-AIRL 141 m / 30 violations, BC 133 m /
25), but with the discriminator's gradient penalty (``disc_grad_penalty=1``) and a 20-epoch BC
warm start MA-GAIL reaches 69-90 m with 2-9 violations over 3 seeds (with speed actions
112 m / 16 on seed 0); see NOTES.md.

The window (and the acceleration interval) uses the dynamics the policy was *trained* under: a policy applied directly under
new dynamics (the dynamics-transfer "(D)" rows) keeps its own window, so it does not exploit
abilities it never learned about; a policy retrained under new dynamics gets the new window.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from benchmark.env.core import N_FEATURES, feature_index
from benchmark.learners.wrappers import ForwardingEnv

#: The parameterisations a plugin's ``action`` parameter may name.
ACTIONS: tuple[str, ...] = ("window", "speed", "accel")


@dataclass(frozen=True)
class SpeedWindow:
    """The feasible-speed window of one dynamics setting (see the module docstring).

    Attributes:
        speed_index: Column of the vehicle's own speed in the raw observation.
        accel: Max acceleration (m/s^2) the window allows.
        decel: Max deceleration (m/s^2).
        dt: Step length (s).
        v_max: Upper speed bound (m/s), as the ``speed`` parameterisation's.
        margin: Widening of the Beta's support beyond ``[0, 1]`` on each side.
        clip_speed: True for ``"window"`` (the interval is cut at 0 and v_max), False for
            ``"accel"`` (the interval of accelerations; the speed is clipped afterwards).
    """

    speed_index: int
    accel: float
    decel: float
    dt: float
    v_max: float
    margin: float = 0.05
    clip_speed: bool = True

    @property
    def action(self) -> str:
        """The parameterisation's name: ``"window"`` or ``"accel"``."""
        return "window" if self.clip_speed else "accel"

    @property
    def low(self) -> float:
        """Lower bound of the Beta's support (policy units)."""
        return -self.margin

    @property
    def high(self) -> float:
        """Upper bound of the Beta's support (policy units)."""
        return 1.0 + self.margin

    def bounds(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)``: the next-step speeds ``u = 0`` and ``u = 1`` drive from raw observations
        ``[N, D]`` (for ``"accel"`` before the clip to ``[0, v_max]``)."""
        v = np.asarray(obs, dtype=np.float64).reshape(len(obs), -1)[:, self.speed_index]
        if not self.clip_speed:
            return v - self.decel * self.dt, v + self.accel * self.dt
        lo = np.maximum(v - self.decel * self.dt, 0.0)
        hi = np.maximum(np.minimum(v + self.accel * self.dt, self.v_max), lo)
        return lo, hi

    def to_speed(self, obs: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Next-step speeds (m/s) for policy actions ``u [N]``."""
        lo, hi = self.bounds(obs)
        speed = lo + np.clip(np.asarray(u, dtype=np.float64).reshape(-1), 0.0, 1.0) * (hi - lo)
        return speed if self.clip_speed else np.clip(speed, 0.0, self.v_max)

    def effective(self, obs: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The action in ``[0, 1]`` that drives the same speed as ``u`` (what a discriminator
        should see: actions that act alike must look alike)."""
        if self.clip_speed:
            return np.clip(np.asarray(u, dtype=np.float32), 0.0, 1.0).astype(np.float32)
        return self.from_speed(obs, self.to_speed(obs, u))

    def from_speed(self, obs: np.ndarray, speed: np.ndarray) -> np.ndarray:
        """Policy actions in ``[0, 1]`` that reproduce ``speed`` (clipped to the window).

        An expert speed outside the window (an emergency stop harder than ``decel``) maps to the
        nearest boundary; a zero-width window (a vehicle above ``v_max``) maps to 0.
        """
        lo, hi = self.bounds(obs)
        width = hi - lo
        s = np.asarray(speed, dtype=np.float64).reshape(-1)
        u = np.where(width > 1e-9, (s - lo) / np.maximum(width, 1e-9), 0.0)
        return np.clip(u, 0.0, 1.0).astype(np.float32)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready settings (stored with a saved policy)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SpeedWindow:
        """Inverse of :meth:`to_dict`."""
        return cls(**d)


def make_window(obs_dim: int, dynamics: Any, step_length: float, v_max: float,
                margin: float = 0.05, clip_speed: bool = True) -> SpeedWindow:
    """The window of a task's dynamics (``dynamics.accel``, ``dynamics.decel``) for an observation
    of width ``obs_dim`` (the lane one-hot is the observation's first block); ``clip_speed``
    False gives the ``"accel"`` interval."""
    return SpeedWindow(speed_index=feature_index("speed", obs_dim - N_FEATURES),
                       accel=float(dynamics.accel), decel=float(dynamics.decel),
                       dt=float(step_length), v_max=float(v_max), margin=float(margin),
                       clip_speed=bool(clip_speed))


def action_space(action: str, obs_dim: int, dynamics: Any, step_length: float,
                 v_max: float) -> tuple[float, float, SpeedWindow | None]:
    """``(low, high, window)`` of a policy with parameterisation ``action``: the Beta's support
    and the window that turns its actions into speeds (None for ``"speed"``)."""
    check_action(action)
    if action == "speed":
        return 0.0, float(v_max), None
    window = make_window(obs_dim, dynamics, step_length, v_max, clip_speed=action == "window")
    return window.low, window.high, window


def check_action(name: str) -> None:
    """Raise a ValueError that names the choices if ``name`` is not a parameterisation."""
    if name not in ACTIONS:
        raise ValueError(f"action must be one of {ACTIONS}, got {name!r} "
                         "(see benchmark/learners/action.py for what each means)")


class WindowActionEnv(ForwardingEnv):
    """An agent-batch environment whose actions are window actions ``u`` instead of speeds.

    Wraps the traffic environment for PS-TRPO: ``step(u)`` turns each acting vehicle's ``u``
    into a speed with the observation it acted on, then steps the wrapped environment. Any
    other attribute (``stats``, ``reward_fn``, ``close``...) is the wrapped environment's
    (:class:`~benchmark.learners.wrappers.ForwardingEnv`).
    """

    own = ("window", "_obs")

    def __init__(self, env: Any, window: SpeedWindow) -> None:
        super().__init__(env)
        self.window = window
        self._obs = np.zeros((0, 0), dtype=np.float32)

    @property
    def action_low(self) -> float:
        """Lower bound of ``u``."""
        return self.window.low

    @property
    def action_high(self) -> float:
        """Upper bound of ``u``."""
        return self.window.high

    def reset(self, seed: int | None = None) -> tuple[list[str], np.ndarray]:
        """Reset the wrapped env; remember the observations the next actions are taken on."""
        ids, obs = self.env.reset(seed=seed)
        self._obs = np.array(obs, dtype=np.float32, copy=True)
        return ids, obs

    def step(self, actions: np.ndarray) -> Any:
        """Step with window actions for the agents of the last returned ids, in that order."""
        speeds = self.window.to_speed(self._obs, actions) if len(self._obs) else np.zeros(0)
        sb = self.env.step(speeds)
        self._obs = np.array(sb.obs, dtype=np.float32, copy=True)
        return sb
