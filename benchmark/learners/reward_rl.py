"""PS-TRPO on a reward: the reward-optimal expert's policy and training, and the retraining
that dynamics transfer does on a true or learned reward.

**The expert's policy.** As in the paper, the expert of the reward protocols is a policy
trained on the hand-crafted reward (:mod:`benchmark.reward`) with parameter-sharing TRPO under
the training dynamics (accel 2 / decel 4 m/s^2). Its actions are a correction of at most
``RESIDUAL_RADIUS`` m/s to the reward's one-step lookahead speed (:class:`ResidualWindow`:
why, there), starting at that speed with a concentrated Beta (``EXPERT_INIT_BIAS``; a
behavioural-cloning fit of SUMO's IDM inside the residual, ``EXPERT_BC_EPOCHS``, is off),
then runs ``EXPERT_EPISODES`` episodes of TRPO on the true reward, with exits bootstrapped
(``TERMINAL_VALUE``: the metric is a time average, so leaving the network early must not
pay), and keeps the best of the checkpoints scored every ``EXPERT_EVAL_EVERY`` episodes
(:func:`train_on_true_reward`). :mod:`benchmark.experts.reward_optimal` trains, checks and
caches it; :mod:`benchmark.protocols.dynamics_transfer` retrains with
:func:`train_reward_policy` and :func:`train_on_true_reward`.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import torch

from benchmark.env.core import N_FEATURES
from benchmark.env.make import make_sim
from benchmark.learners.action import SpeedWindow, action_space, make_window
from benchmark.learners.features import encoded_env
from benchmark.learners.learned import BetaSpeedPolicy, policy_env
from benchmark.learners.nets import BetaPolicy
from benchmark.learners.ps_trpo import PSTRPO, PSTRPOConfig
from benchmark.reward import (
    RED_LIGHT_PENALTY,
    STOP_MARGIN,
    HandcraftedReward,
    evaluate_reward,
    obstacle,
    reward_from,
)

#: Episodes of TRPO on the true reward when training the reward-optimal expert.
EXPERT_EPISODES = 20


#: Episodes of TRPO between two evaluations of the expert (:func:`train_on_true_reward`).
EXPERT_EVAL_EVERY = 5


#: Behavioural-cloning epochs of the expert's warm start (a fit of IDM inside the residual).
#: 0: the expert starts at the greedy speed (:class:`ResidualWindow` says why); the IDM
#: demonstrations still set the observation normaliser.
EXPERT_BC_EPOCHS = 0


#: The expert policy's action parameterisation: ``"residual"`` (:class:`ResidualWindow`) or one
#: of ``benchmark/learners/action.py``'s.
EXPERT_ACTION = "residual"


#: PS-TRPO's value after a vehicle leaves the network when training on a reward (the expert,
#: and every dynamics-transfer retraining): see :func:`train_reward_policy`.
TERMINAL_VALUE: Literal["zero", "bootstrap"] = "bootstrap"


#: Half-width (m/s) of the expert's residual interval around the reward's greedy speed.
RESIDUAL_RADIUS = 4.0


#: Candidate speeds per vehicle of the greedy prior's one-step search (a 0.1 m/s grid at
#: decel 4 + accel 2 m/s^2).
GREEDY_GRID = 61


#: Output-layer bias of the fresh expert policy: ``alpha = beta = softplus(b) + 1 ~ 50``, a
#: Beta concentrated on the greedy speed. PS-TRPO on the true reward lowers the lookahead
#: prior's score whatever the start (hz3, ``ci``, seed 12345, checkpoints after 5/10/15/20
#: episodes, start -0.0050): b = 0 -0.339 / -0.088 / -0.019 / -0.016 (its samples stray up
#: to the radius and creep over red lines); b = 9 -0.021 / -0.225 / -0.161 / -0.059; b = 49
#: -0.0081 / -0.0077 / -0.0066 / -0.0066, the least harm, which matters where the start is
#: not yet the best checkpoint (the dynamics-transfer Expert row).
EXPERT_INIT_BIAS = 49.0


@dataclass(frozen=True)
class ResidualWindow(SpeedWindow):
    """The expert's action: a correction of at most ``radius`` m/s to the reward's greedy speed.

    The greedy speed is the one-step maximiser of the hand-crafted reward: among the speeds the
    dynamics allow next step (``GREEDY_GRID`` candidates), the one whose *next* state scores
    best, predicting the gap after the step with the obstacle keeping its speed (a stop line
    stands still: ``g' = g + (v_l - v') dt``, SUMO's Euler update) and charging the red-light
    penalty if the step would cross a red stop line. It looks one step ahead because the
    reward is that of the state reached (:class:`~benchmark.reward.HandcraftedReward`): our
    first prior, the reward's ``v_des`` of the *current* state clipped to the window, arrives
    at each next state too fast (behind a queue at 20 m it asks for 8.5 m/s where the next
    state's ``v_des`` is met at 5.7) and scored below SUMO's IDM. A Beta policy that has to
    find a driver like this by itself does not: PS-TRPO on the true reward, from a fresh
    policy or from a behavioural-cloning fit of SUMO's IDM, converges to cruising at v_max
    through red lights (~30 violations in 300 s on HZ-3, flat over 300 episodes; NOTES.md),
    because a Beta sample is never exactly a stop and the crossing penalty is rare. So, as
    residual policy learning does (Silver et al. 2018, Johannink et al. 2019), the policy
    learns a correction to a controller that is already sound: ``u`` in ``[0, 1]`` picks a
    speed in ``[greedy - radius, greedy + radius]``, clipped to the feasible window; ``u =
    0.5`` (the mode of the initial policy, whose output layer starts with zero weights and
    equal biases) is the greedy speed itself. The prior reads only the observation, as the
    policy does.

    Measured on HZ-3 and HZ-1 (2026-12-17; r-bar / red-light violations / collisions of one
    rollout, 3600 s, seed 12346): the one-step lookahead prior -0.0060 / 0 / 1 on HZ-3
    (-0.0034 / 0 / 0 on HZ-1); the current-state ``v_des`` prior -0.0115 / 0 / 0 (-0.0076);
    SUMO's IDM -0.0088 / 0 / 0 (-0.0083). The one collision is inside a junction, where no
    state feature sees crossing traffic; a stopping-distance constraint on the candidates
    changed nothing. PS-TRPO's episodes are kept only where they score better than the
    start (:func:`train_on_true_reward`); at ``paper`` they degraded the earlier prior within 5
    episodes (NOTES.md).

    Attributes:
        n_lanes: Width of the observation's lane one-hot (to read its features).
        radius: Half-width of the correction (m/s).
    """

    n_lanes: int = 0
    radius: float = 4.0

    @property
    def action(self) -> str:
        """The parameterisation's name."""
        return "residual"

    def feasible(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The speeds the dynamics allow next step from each vehicle's speed."""
        v = np.asarray(obs, dtype=np.float64).reshape(len(obs), -1)[:, self.speed_index]
        lo = np.maximum(v - self.decel * self.dt, 0.0)
        return lo, np.maximum(np.minimum(v + self.accel * self.dt, self.v_max), lo)

    def greedy(self, obs: np.ndarray) -> np.ndarray:
        """The feasible next-step speed whose predicted next state the reward scores best."""
        if len(obs) == 0:
            return np.zeros(0)
        o = np.asarray(obs).reshape(len(obs), -1)
        _, v_l, g, sig = obstacle(o, self.n_lanes)
        lo, hi = self.feasible(o)
        cand = lo[:, None] + np.linspace(0.0, 1.0, GREEDY_GRID)[None, :] * (hi - lo)[:, None]
        v_l2 = np.broadcast_to(v_l[:, None], cand.shape)
        sig2 = np.broadcast_to(sig[:, None], cand.shape)
        g_next = g[:, None] + (v_l2 - cand) * self.dt
        r = reward_from(cand, v_l2, g_next, sig2)
        # The signal gap is measured to STOP_MARGIN before the line; beyond it lies a crossing.
        r = r - RED_LIGHT_PENALTY * (sig2 & (cand * self.dt > g[:, None] + STOP_MARGIN))
        # Ties (a flat reward: nothing within reach at v_max) go to the first, slowest
        # candidate; prefer the fastest instead, as v_des = v_max would.
        best = cand.shape[1] - 1 - np.argmax(r[:, ::-1], axis=1)
        return cand[np.arange(len(cand)), best]

    def bounds(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(greedy - radius, greedy + radius)``: the speeds ``u = 0`` and ``u = 1`` ask for."""
        c = self.greedy(obs)
        return c - self.radius, c + self.radius

    def to_speed(self, obs: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Next-step speeds for actions ``u``: the asked-for speed within the feasible window."""
        lo, hi = self.bounds(obs)
        s = lo + np.clip(np.asarray(u, dtype=np.float64).reshape(-1), 0.0, 1.0) * (hi - lo)
        f_lo, f_hi = self.feasible(obs)
        return np.clip(s, f_lo, f_hi)

    def effective(self, obs: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The action in ``[0, 1]`` that drives the same speed as ``u``."""
        return self.from_speed(obs, self.to_speed(obs, u))


class GreedyPolicy:
    """The residual's prior alone (``u = 0.5`` everywhere): recorded beside the expert."""

    def __init__(self, window: Any) -> None:
        self.window = window

    def act(self, obs: np.ndarray, ids: list[str]) -> np.ndarray:
        """The greedy speeds."""
        return self.window.greedy(obs)


def action_space_for(action: str, obs_dim: int, dynamics: Any, step_length: float, v_max: float
                  ) -> tuple[float, float, SpeedWindow | None]:
    """``benchmark.learners.action.action_space`` plus the expert's ``"residual"`` parameterisation."""
    if action != "residual":
        return action_space(action, obs_dim, dynamics, step_length, v_max)
    w = make_window(obs_dim, dynamics, step_length, v_max, clip_speed=False)
    window = ResidualWindow(**{**w.to_dict(), "n_lanes": obs_dim - N_FEATURES,
                               "radius": RESIDUAL_RADIUS})
    return window.low, window.high, window


def lookahead_prior(obs_dim: int, dynamics: Any, step_length: float, v_max: float
                    ) -> Callable[[np.ndarray], np.ndarray]:
    """The reward-optimal expert's prior as a policy: each vehicle's feasible next-step speed
    whose predicted next state the hand-crafted reward scores best (:class:`ResidualWindow`).

    It reads only the observation and is what the expert of every reward task is, in effect
    (PS-TRPO keeps its start: NOTES.md), so it is the reward protocols' oracle row (IDM-obs).
    """
    window = action_space_for("residual", obs_dim, dynamics, step_length, v_max)[2]
    if not isinstance(window, ResidualWindow):  # what action_space_for builds for "residual"
        raise TypeError(f"expected a ResidualWindow for residual actions, got {window!r}")
    return window.greedy


def expert_policy(obs_dim: int, v_max: float, action: str, dynamics: Any,
                   step_length: float) -> Any:
    """A fresh expert policy; with residual actions its mode starts at the greedy speed."""
    low, high, window = action_space_for(action, obs_dim, dynamics, step_length, v_max)
    pol = BetaPolicy(obs_dim, low, high)
    pol.speed_window = window
    if action == "residual":
        last = [m for m in pol.actor.modules() if isinstance(m, torch.nn.Linear)][-1]
        with torch.no_grad():  # alpha = beta everywhere: the mode is u = 0.5, the greedy speed
            last.weight.zero_()
            last.bias.fill_(EXPERT_INIT_BIAS)
    return pol


def trpo(sim: Any, dynamics: Any, step_length: float, seed: int, action: str,
         obs_dim: int | None = None) -> Any:
    """PS-TRPO for ``sim`` whose policy's actions are ``action`` under ``dynamics``
    (``obs_dim``: the policy's input width, if it reads an encoding of the observation)."""
    width = sim.obs_dim if obs_dim is None else int(obs_dim)
    low, high, window = action_space_for(action, width, dynamics, step_length, sim.action_high)
    algo = PSTRPO(width, low, high, PSTRPOConfig(seed=seed % (2**31),
                                                       terminal_value=TERMINAL_VALUE))
    algo.policy.speed_window = window
    return algo


def train_reward_policy(scenario: Any, task: Any, horizon: float, dynamics: Any, *, steps: int,
                        seed: int, init_policy: Any = None,
                        learned_reward: Callable[[np.ndarray], np.ndarray] | None = None,
                        log: Callable[[dict[str, Any]], None] | None = None,
                        charge: Callable[[int], None] | None = None) -> Any:
    """PS-TRPO on the true reward (``learned_reward`` None) or on a method's learned reward.

    The learned reward is a function of the state reached (as the true one), so both are used
    through the same ``reward_fn`` slot of the environment. The new policy keeps the action
    parameterisation of ``init_policy`` (:data:`EXPERT_ACTION` if none), with the window (or
    acceleration interval) of ``dynamics`` if it uses window or acceleration actions.
    """
    sim = make_sim(scenario, seed=seed, horizon=horizon, step_length=task.step_length,
                     accel=dynamics.accel, decel=dynamics.decel, controlled=True, record=False,
                     control=task.control)
    if learned_reward is None:
        sim.reward_fn = HandcraftedReward(len(sim.lane_ids))
    else:
        def env_reward(obs: np.ndarray, act: np.ndarray, next_obs: np.ndarray,
                       terminated: np.ndarray, ran_red: np.ndarray | None = None) -> np.ndarray:
            # A learned reward is a function of the state alone: it is not told about crossings.
            return np.asarray(learned_reward(next_obs), dtype=np.float32).reshape(-1)
        sim.reward_fn = env_reward
    window = None if init_policy is None else init_policy.speed_window
    action = EXPERT_ACTION if init_policy is None else ("speed" if window is None else window.action)
    encoding = None if init_policy is None else init_policy.encoding
    algo = trpo(sim, dynamics, task.step_length, seed, action,
                None if init_policy is None else init_policy.obs_dim)
    if init_policy is not None:
        algo.policy.load_state_dict(init_policy.state_dict())
        algo.policy.encoding = encoding
    # A policy that reads an encoding trains on encoded observations (the reward function
    # is the simulation's, on raw states).
    env = encoded_env(sim, encoding)
    try:
        algo.learn(policy_env(algo.policy, env), steps,
                   callback=(lambda info: log({"phase": "retrain", **info})) if log else None)
    finally:
        sim.close()
        if charge is not None:
            charge(sim.stats.steps)
    return algo


def clone_policy(policy: Any, dynamics: Any, task: Any) -> Any:
    """A copy of a Beta policy whose window (if any) is that of ``dynamics``."""
    out = copy.deepcopy(policy)
    w = policy.speed_window
    if w is not None:
        out.speed_window = action_space_for(w.action, policy.obs_dim, dynamics, task.step_length,
                                         w.v_max)[2]
    return out


def train_on_true_reward(scenario: Any, task: Any, horizon: float, init: Any, seed: int, *,
                  dynamics: Any = None, steps: int | None = None,
                  log: Callable[[dict[str, Any]], None] | None = None,
                  charge: Callable[[int], None] | None = None
                  ) -> tuple[Any, list[dict[str, float]]]:
    """PS-TRPO on the true reward from ``init``, keeping the best checkpoint.

    Trains the reward-optimal expert (``EXPERT_EPISODES`` episodes under the task's dynamics)
    and the dynamics-transfer Expert row (``steps`` simulator steps under ``dynamics``).

    Every ``EXPERT_EVAL_EVERY`` episodes the policy (by its mode, as it will drive) is scored
    by r-bar over one episode with its own seed (``seed + 2``; the quality check uses
    ``seed + 1``), the initial policy included, and the best one is the expert: the selection
    rule of SB3's ``EvalCallback(best_model_save_path=...)``. Why: on HZ-3 at ``paper`` the 20
    episodes once ended far below where they started (the BC fit inside the residual: about
    -0.01; after TRPO -0.16, 586 red-light violations and 102 collisions in the check run),
    while at ``ci`` the same recipe improves on its start. Model selection on the true reward
    is fair here: the expert is the benchmark's ground truth, not a method under test.

    Returns:
        ``(policy, selection)``: the chosen policy and one row per evaluation
        (``episodes``, ``mean_reward``, ``red_light_violations``, ``collisions``, ``chosen``).
    """
    dyn = dynamics or task.dynamics
    per_episode = int(round(horizon / task.step_length))
    total = steps if steps is not None else EXPERT_EPISODES * per_episode
    action = init.speed_window.action if init.speed_window is not None else "speed"

    def score(policy: Any, episodes: float) -> dict[str, float]:
        q = evaluate_reward(task, horizon, BetaSpeedPolicy(policy), seed + 2, dyn,
                            scenario=scenario)
        if charge is not None:  # the selection's episodes are simulation spent on training
            charge(int(q["sim_steps"]))
        return {"episodes": float(episodes), "mean_reward": q["mean_reward"],
                "red_light_violations": q["red_light_violations"], "collisions": q["collisions"]}

    rows = [score(init, 0)]
    best_state, best = copy.deepcopy(init.state_dict()), rows[0]["mean_reward"]
    algo = None
    done = 0
    while done < total:
        n = min(EXPERT_EVAL_EVERY * per_episode, total - done)
        # One simulation per process (libsumo): train, close, then evaluate in a fresh one.
        sim = make_sim(scenario, seed=seed, horizon=horizon, step_length=task.step_length,
                         accel=dyn.accel, decel=dyn.decel, controlled=True, record=False,
                         control=task.control)
        sim.reward_fn = HandcraftedReward(len(sim.lane_ids))
        if algo is None:
            algo = trpo(sim, dyn, task.step_length, seed, action)
            algo.policy.load_state_dict(init.state_dict())
        algo.cursor.needs_reset = True
        try:
            algo.learn(policy_env(algo.policy, sim), n,
                       callback=(lambda info: log({"phase": "retrain", **info})) if log else None)
        finally:
            sim.close()
            if charge is not None:
                charge(sim.stats.steps)
        done += n
        rows.append(score(algo.policy, done / per_episode))
        if log is not None:
            log({"phase": "selection", **rows[-1]})
        if rows[-1]["mean_reward"] > best:
            best_state, best = copy.deepcopy(algo.policy.state_dict()), rows[-1]["mean_reward"]
    for r in rows:
        r["chosen"] = float(r["mean_reward"] == best)
    out = algo.policy if algo is not None else init
    out.load_state_dict(best_state)
    return out, rows
