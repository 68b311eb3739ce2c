"""What a learned policy reads: the input encodings a plugin's ``features`` parameter names.

The environment's observation (``benchmark.env.core``) is the lane one-hot followed by the
physical features, in physical units. A policy network can read it as it is (``"all"``, the
paper's input) or an encoding of it, computed row by row from the same observation (so any
policy that uses one still acts on the observation alone):

* ``"all"`` -- the observation unchanged (the paper's input; the default of the paper rows).
* ``"physical"`` -- the physical features without the lane one-hot. NOTES.md (issue #20)
  measures the one-hot as what breaks behavioural cloning's fit most: on gd it is 240 of 254
  columns, and after standardisation each rare lane's column is a large, noisy input.
* ``"kinematic"`` -- the physical features after six kinematic quantities that car-following
  laws are written in and that a 2x32 ReLU network otherwise has to build from products and
  quotients of its inputs: the closing speed ``v - v_leader``, the inverse gap
  ``1 / (gap + 1)``, the deceleration that stopping behind the leader needs
  ``(v^2 - v_leader^2)^+ / (2 (gap + 1))``, the gap to the stop line when the light ahead is
  not green (``FAR`` otherwise: a closed stop line is a stopped obstacle), its inverse, and the
  deceleration that stopping there needs, ``v^2 / (2 (d + 1))``. None of them names a
  model's constants (no desired headway, no comfortable deceleration): they are the
  quantities of Newtonian kinematics every law of the field shares (Treiber and Kesting 2013,
  ch. 11), not IDM's formula.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from benchmark.env.core import FAR, N_FEATURES, feature_index
from benchmark.learners.wrappers import ForwardingEnv

#: The encodings a ``features`` parameter may name.
FEATURE_SETS: tuple[str, ...] = ("all", "physical", "kinematic")
#: Names of the columns ``"kinematic"`` puts before the physical features.
KINEMATIC_NAMES: tuple[str, ...] = ("closing_speed", "inverse_gap", "leader_stop_decel",
                                    "stopline_gap", "inverse_stopline_gap", "stopline_decel")

#: What a policy carries about its input (``BetaPolicy.encoding``): ``(n_lanes, name)`` of
#: the encoding it reads, or None for the observation as it is (``"all"``).
Encoding = tuple[int, str] | None


def check_features(name: str) -> None:
    """Raise a ValueError that names the choices if ``name`` is not an encoding."""
    if name not in FEATURE_SETS:
        raise ValueError(f"features must be one of {FEATURE_SETS}, got {name!r} "
                         "(see benchmark/learners/features.py for what each means)")


def input_width(name: str, n_lanes: int) -> int:
    """Columns of encoding ``name`` for an observation with ``n_lanes`` one-hot columns."""
    check_features(name)
    if name == "all":
        return n_lanes + N_FEATURES
    return N_FEATURES + (len(KINEMATIC_NAMES) if name == "kinematic" else 0)


def encoding_for(name: str, n_lanes: int) -> Encoding:
    """The :data:`Encoding` a policy with input ``name`` carries (None for ``"all"``)."""
    check_features(name)
    return None if name == "all" else (int(n_lanes), name)


def apply_encoding(obs: np.ndarray, encoding: Encoding) -> np.ndarray:
    """Raw observations as a policy with ``encoding`` reads them (unchanged for None)."""
    return obs if encoding is None else encode(obs, *encoding)


def encoded_env(env: Any, encoding: Encoding) -> Any:
    """``env`` as a policy with ``encoding`` sees it: wrapped in :class:`EncodedEnv`, or
    unchanged for None."""
    return env if encoding is None else EncodedEnv(env, *encoding)


def encode(obs: np.ndarray, n_lanes: int, name: str) -> np.ndarray:
    """Encoding ``name`` of raw observations ``[N, n_lanes + N_FEATURES]`` (float32)."""
    check_features(name)
    obs = np.asarray(obs, dtype=np.float32).reshape(len(obs), n_lanes + N_FEATURES)
    if name == "all":
        return obs
    phys = obs[:, n_lanes:]
    if name == "physical":
        return np.ascontiguousarray(phys)

    def col(feature: str) -> np.ndarray:
        return obs[:, feature_index(feature, n_lanes)].astype(np.float64)

    v, v_lead, gap = col("speed"), col("leader_speed"), col("gap")
    closed = (col("signal") < 0.999) & (col("exiting") < 0.5)
    stop = np.where(closed, col("signal_distance"), FAR)
    extra = np.stack([
        v - v_lead,
        1.0 / (np.maximum(gap, 0.0) + 1.0),
        np.maximum(v * v - v_lead * v_lead, 0.0) / (2.0 * (np.maximum(gap, 0.0) + 1.0)),
        stop,
        1.0 / (np.maximum(stop, 0.0) + 1.0),
        v * v / (2.0 * (np.maximum(stop, 0.0) + 1.0)),
    ], axis=1)
    # The added columns go first: the physical features stay the row's last N_FEATURES
    # columns, where ``feature_index`` (and so an action window) finds them.
    return np.concatenate([extra.astype(np.float32), phys], axis=1)


class EncodedEnv(ForwardingEnv):
    """An agent-batch environment whose observations are an encoding of the wrapped one's
    (:func:`encode`): what a learner that trains in the simulation on an encoded input
    drives (the adversarial generators, dynamics-transfer retraining). Every other attribute
    is the wrapped env's (:class:`~benchmark.learners.wrappers.ForwardingEnv`).

    Args:
        env: The environment (``reset``, ``step`` returning a ``StepBatch``).
        n_lanes: Width of the task's lane one-hot.
        features: The encoding's name.
    """

    own = ("n_lanes", "features")

    def __init__(self, env: Any, n_lanes: int, features: str) -> None:
        check_features(features)
        super().__init__(env)
        self.n_lanes = int(n_lanes)
        self.features = features

    def _enc(self, obs: np.ndarray) -> np.ndarray:
        return encode(obs, self.n_lanes, self.features)

    def reset(self, seed: int | None = None) -> tuple[list[str], np.ndarray]:
        """Reset the wrapped env; the present agents' encoded observations."""
        ids, obs = self.env.reset(seed=seed)
        return ids, self._enc(obs)

    def step(self, actions: np.ndarray) -> Any:
        """Step the wrapped env; its step batch with both observation arrays encoded."""
        sb = self.env.step(actions)
        return dataclasses.replace(sb, obs=self._enc(sb.obs), next_obs=self._enc(sb.next_obs))
