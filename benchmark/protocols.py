"""The reward protocols (paper Sec. 5.3 and 5.4): reward recovery and dynamics transfer.

**Reward-optimal expert.** As in the paper, the expert of these tasks is a policy trained on
the hand-crafted reward (:mod:`benchmark.reward`) with parameter-sharing TRPO under the
training dynamics (accel 2 / decel 4 m/s^2), one per dataset and horizon. Its actions are a
correction of at most ``RESIDUAL_RADIUS`` m/s to the reward's one-step lookahead speed
(:class:`ResidualWindow`: why, there), starting at that speed with a concentrated Beta
(``EXPERT_INIT_BIAS``; a behavioural-cloning fit of SUMO's IDM inside the residual,
``EXPERT_BC_EPOCHS``, is off), then runs ``EXPERT_EPISODES`` episodes of TRPO on
the true reward, with exits bootstrapped (``TERMINAL_VALUE``: the metric is a time average, so
leaving the network early must not pay), and keeps the best of the checkpoints scored every
``EXPERT_EVAL_EVERY`` episodes (:func:`_train_expert`). Its demonstrations (driven by the policy's mode) are
cached like every other demonstration set, keyed by scenario, horizon, seed and code. Its
quality is checked and recorded: the mean reward it reaches, beside that of SUMO's own IDM
driver and of the greedy prior alone, scored by the same reward.

**Reward recovery** (``reward-recovery``): a method learns from the expert's demonstrations;
its policy is scored by the mean hand-crafted reward r-bar (per vehicle averaged over its time
in the network, then over vehicles; higher is better). For methods that learn a reward
(``learned_reward(obs)``), also the Spearman rank correlation between learned and true reward
over the states the expert visits, and a speed x gap grid of both (``reward_grid.npz``).

**Dynamics transfer** (``dynamics-transfer``): accel/decel become the task's
``transfer_dynamics`` (5/5), nothing else changes. A method with a learned reward trains a
policy on it under the new dynamics, with no demonstrations (row: the method's name); every
method's own policy is also applied directly (row: "<name> (D)"). The Expert row is the expert
policy retrained on the true reward under the new dynamics. Retraining starts from the policy
being transferred (a warm start, the same for every method) and spends the profile's
``sim_steps``. Metric: mean hand-crafted reward under the new dynamics.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from benchmark.reward import (
    RED_LIGHT_PENALTY,
    STOP_MARGIN,
    HandcraftedReward,
    handcrafted_reward,
    mean_reward,
    obstacle,
    reward_from,
)
from methods._action import SpeedWindow

#: Episodes of TRPO on the true reward when training the reward-optimal expert.
EXPERT_EPISODES = 20
#: Episodes of TRPO between two evaluations of the expert (:func:`_train_expert`).
EXPERT_EVAL_EVERY = 5
#: Behavioural-cloning epochs of the expert's warm start (a fit of IDM inside the residual).
#: 0: the expert starts at the greedy speed (:class:`ResidualWindow` says why); the IDM
#: demonstrations still set the observation normaliser.
EXPERT_BC_EPOCHS = 0
#: The expert policy's action parameterisation: ``"residual"`` (:class:`ResidualWindow`) or one
#: of ``methods/_action.py``'s.
EXPERT_ACTION = "residual"
#: PS-TRPO's value after a vehicle leaves the network when training on a reward (the expert,
#: and every dynamics-transfer retraining): see :func:`train_reward_policy`.
TERMINAL_VALUE = "bootstrap"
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
    start (:func:`_train_expert`); at ``paper`` they degraded the earlier prior within 5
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


class _GreedyPolicy:
    """The residual's prior alone (``u = 0.5`` everywhere): recorded beside the expert."""

    def __init__(self, window: Any) -> None:
        self.window = window

    def act(self, obs: np.ndarray, ids: list[str]) -> np.ndarray:
        """The greedy speeds."""
        return self.window.greedy(obs)


def _action_space(action: str, obs_dim: int, dynamics: Any, step_length: float, v_max: float
                  ) -> tuple[float, float, SpeedWindow | None]:
    """``methods._action.action_space`` plus the expert's ``"residual"`` parameterisation."""
    from benchmark.env.core import N_FEATURES
    from methods._action import action_space, make_window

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
    window = _action_space("residual", obs_dim, dynamics, step_length, v_max)[2]
    return window.greedy


def _expert_policy(obs_dim: int, v_max: float, action: str, dynamics: Any,
                   step_length: float) -> Any:
    """A fresh expert policy; with residual actions its mode starts at the greedy speed."""
    import torch

    from methods._nets import BetaPolicy

    low, high, window = _action_space(action, obs_dim, dynamics, step_length, v_max)
    pol = BetaPolicy(obs_dim, low, high)
    pol.speed_window = window
    if action == "residual":
        last = [m for m in pol.actor.modules() if isinstance(m, torch.nn.Linear)][-1]
        with torch.no_grad():  # alpha = beta everywhere: the mode is u = 0.5, the greedy speed
            last.weight.zero_()
            last.bias.fill_(EXPERT_INIT_BIAS)
    return pol


def _trpo(sim: Any, dynamics: Any, step_length: float, seed: int, action: str) -> Any:
    """PS-TRPO for ``sim`` whose policy's actions are ``action`` under ``dynamics``."""
    from methods._ps_trpo import PSTRPO, PSTRPOConfig

    low, high, window = _action_space(action, sim.obs_dim, dynamics, step_length, sim.action_high)
    algo = PSTRPO(sim.obs_dim, low, high, PSTRPOConfig(seed=seed % (2**31),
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
    from benchmark.env.make import make_sim
    from methods._learned import policy_env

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
    algo = _trpo(sim, dynamics, task.step_length, seed, action)
    if init_policy is not None:
        algo.policy.load_state_dict(init_policy.state_dict())
    try:
        algo.learn(policy_env(algo.policy, sim), steps,
                   callback=(lambda info: log({"phase": "retrain", **info})) if log else None)
    finally:
        sim.close()
        if charge is not None:
            charge(sim.stats.steps)
    return algo


def evaluate_reward(task: Any, horizon: float, policy: Any, seed: int, dynamics: Any, *,
                    scenario: Any) -> dict[str, float]:
    """Roll a policy out under ``dynamics`` and score it by the hand-crafted reward."""
    from benchmark.evaluate import n_scheduled, rollout
    from benchmark.metrics import run_summary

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
    from benchmark.env.make import make_sim

    return len(make_sim(scenario, seed=0, horizon=1.0).lane_ids)


def reward_rank_correlation(learned: Callable[[np.ndarray], np.ndarray], demos: Any) -> float:
    """Spearman rank correlation of learned and true reward over the expert's states."""
    from scipy.stats import spearmanr

    n_lanes = len(demos.meta["lane_ids"])
    obs = np.asarray(demos.obs)
    true = handcrafted_reward(obs, n_lanes)
    got = np.asarray(learned(obs), dtype=np.float64).reshape(-1)
    if np.std(got) == 0 or np.std(true) == 0:
        return float("nan")
    return float(spearmanr(got, true).statistic)


def reward_grid(learned: Callable[[np.ndarray], np.ndarray] | None, demos: Any,
                speeds: np.ndarray | None = None, gaps: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Learned and true reward over speed x gap; other features at a typical following state.

    Defaults: the median observation of the expert's following (non-leader, green-signal)
    states; the leader's speed is that state's, the signal green. Speeds 0..11 m/s, gaps
    0..60 m.
    """
    from benchmark.env.core import feature_index

    n_lanes = len(demos.meta["lane_ids"])
    obs = np.asarray(demos.obs)
    fi = lambda name: feature_index(name, n_lanes)  # noqa: E731
    following = (obs[:, fi("is_leader")] < 0.5) & (obs[:, fi("signal")] >= 1.0)
    base_rows = obs[following] if following.any() else obs
    base = np.median(base_rows, axis=0).astype(np.float32)
    lane = int(np.argmax(base_rows[:, :n_lanes].sum(axis=0))) if n_lanes else 0
    base[:n_lanes] = 0.0
    if n_lanes:
        base[lane] = 1.0
    base[fi("is_leader")] = 0.0
    base[fi("signal")] = 1.0
    speeds = np.linspace(0.0, 11.0, 23) if speeds is None else speeds
    gaps = np.linspace(0.0, 60.0, 31) if gaps is None else gaps
    vv, gg = np.meshgrid(speeds, gaps, indexing="ij")
    grid = np.repeat(base[None, :], vv.size, axis=0)
    grid[:, fi("speed")] = vv.ravel()
    grid[:, fi("gap")] = gg.ravel()
    out = {"speeds": speeds, "gaps": gaps,
           "true": handcrafted_reward(grid, n_lanes).reshape(vv.shape),
           "leader_speed": np.array(float(base[fi("leader_speed")]))}
    if learned is not None:
        out["learned"] = np.asarray(learned(grid), dtype=np.float64).reshape(vv.shape)
    return out


# ---------------------------------------------------------------------------------------------
# The reward-optimal expert
# ---------------------------------------------------------------------------------------------


def _clone_policy(policy: Any, dynamics: Any, task: Any) -> Any:
    """A copy of a Beta policy whose window (if any) is that of ``dynamics``."""
    import copy

    out = copy.deepcopy(policy)
    w = policy.speed_window
    if w is not None:
        out.speed_window = _action_space(w.action, policy.obs_dim, dynamics, task.step_length,
                                         w.v_max)[2]
    return out


def _train_expert(scenario: Any, task: Any, horizon: float, init: Any, seed: int, *,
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
    import copy

    from benchmark.env.make import make_sim
    from methods._learned import BetaSpeedPolicy, policy_env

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
            algo = _trpo(sim, dyn, task.step_length, seed, action)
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


def learned_expert(task: Any, horizon: float, seed: int, *, scenario: Any,
                   cache: Path | None = None) -> tuple[Any, dict[str, Any]]:
    """The reward-optimal expert policy for a task's dataset and horizon (trained once, cached).

    Returns:
        ``(BetaPolicy, info)``; info holds the quality check (its mean reward and that of
        SUMO's IDM driver under the same reward) and the training settings.
    """
    import torch

    from benchmark.evaluate import demonstrations_for
    from benchmark.plugins import SumoModel
    from benchmark.scenario import CACHE_ROOT
    from benchmark.versioning import EVAL_CODE, code_hash, methods_code_hash
    from methods._learned import BetaSpeedPolicy, fit_bc, policy_actions

    # Keyed on the harness code and on the shared learner code it trains with.
    # The control is in the key: the expert of a ceiling task drives under the safety layer.
    key = (f"{task.dataset}-{scenario.key}-h{horizon:g}-s{seed}-e{EXPERT_EPISODES}"
           f"-a{task.dynamics.accel:g}-d{task.dynamics.decel:g}-{EXPERT_ACTION}"
           f"{_control_tag(task)}"
           f"-c{code_hash(EVAL_CODE)}-m{methods_code_hash()}")
    folder = (cache or CACHE_ROOT / "experts") / key
    info_path = folder / "expert.json"
    if info_path.is_file():
        info = json.loads(info_path.read_text())
        state = torch.load(folder / "policy.pt")
        pol = _expert_policy(info["obs_dim"], info["v_max"], info["action"], task.dynamics,
                             task.step_length)
        pol.load_state_dict(state)
        return pol, info
    t0 = time.perf_counter()
    # Warm start: imitate SUMO's IDM driver on this dataset (its own demonstrations task).
    idm_task = task.model_copy(update={"expert": "idm", "protocol": "trajectory"})
    idm = demonstrations_for(idm_task, horizon, seed, scenario=scenario)
    v_max = float(idm.meta["v_max"])
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        pol = _expert_policy(idm.obs.shape[1], v_max, EXPERT_ACTION, task.dynamics,
                             task.step_length)
    fit_bc(pol, idm.obs, policy_actions(pol, idm.obs, idm.action), epochs=EXPERT_BC_EPOCHS,
           batch_size=64, lr=1e-3, rng=np.random.default_rng(seed))
    steps = EXPERT_EPISODES * int(round(horizon / task.step_length))
    pol, selection = _train_expert(scenario, task, horizon, pol, seed)
    quality = evaluate_reward(task, horizon, BetaSpeedPolicy(pol), seed + 1, task.dynamics,
                              scenario=scenario)
    from benchmark.evaluate import task_route_file

    greedy_q = evaluate_reward(task, horizon, _GreedyPolicy(_action_space(
        "residual", int(idm.obs.shape[1]), task.dynamics, task.step_length, v_max)[2]), seed + 1,
                               task.dynamics, scenario=scenario)
    idm_q = evaluate_reward(idm_task, horizon,
                            SumoModel("IDM", route_file=task_route_file(idm_task, scenario)),
                            seed + 1, task.dynamics, scenario=scenario)
    info = {"obs_dim": int(idm.obs.shape[1]), "v_max": v_max, "horizon": horizon, "seed": seed,
            "episodes": EXPERT_EPISODES, "bc_epochs": EXPERT_BC_EPOCHS, "train_steps": steps,
            "action": EXPERT_ACTION, "terminal_value": TERMINAL_VALUE,
            "mean_reward": quality["mean_reward"], "sumo_idm_mean_reward": idm_q["mean_reward"],
            "greedy_mean_reward": greedy_q["mean_reward"], "selection": selection,
            "greedy_red_light_violations": greedy_q["red_light_violations"],
            "better_than_sumo": bool(quality["mean_reward"] > idm_q["mean_reward"]),
            "collisions": quality["collisions"],
            "red_light_violations": quality["red_light_violations"],
            "train_seconds": time.perf_counter() - t0}
    # Atomic: write a temporary folder, then rename it into place; a concurrent run that
    # trained the same expert first wins (its files are identical: same seed, same code).
    import os
    import shutil
    import tempfile

    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name[:40]}-", dir=folder.parent))
    torch.save(pol.state_dict(), tmp / "policy.pt")
    (tmp / "expert.json").write_text(json.dumps(info, indent=1, sort_keys=True) + "\n")
    try:
        os.replace(tmp, folder)
    except OSError:
        shutil.rmtree(tmp, ignore_errors=True)
    return pol, info


def _control_tag(task: Any) -> str:
    """Cache-key part of a task's control: empty for ``direct``, so the caches of the ``-v0``
    tasks (made before the key existed) keep their names."""
    return "" if task.control == "direct" else f"-{task.control}"


def learned_expert_demos(task: Any, horizon: float, seed: int, *, scenario: Any) -> Any:
    """Demonstrations of the reward-optimal expert (recorded once, cached, validated)."""
    from benchmark.demos import Demonstrations, record
    from benchmark.env.make import make_sim
    from benchmark.scenario import CACHE_ROOT
    from benchmark.versioning import EVAL_CODE, code_hash, methods_code_hash
    from methods._learned import BetaSpeedPolicy

    pol, info = learned_expert(task, horizon, seed, scenario=scenario)
    key = (f"{task.dataset}-reward-optimal-{scenario.key}-h{horizon:g}-s{seed}{_control_tag(task)}"
           f"-c{code_hash(EVAL_CODE)}-m{methods_code_hash()}")
    folder = CACHE_ROOT / "demos" / key
    if (folder / "manifest.json").is_file():
        return Demonstrations.load(folder)
    sim = make_sim(scenario, seed=seed, horizon=horizon, step_length=task.step_length,
                     accel=task.dynamics.accel, decel=task.dynamics.decel, controlled=True,
                     control=task.control)
    speed_policy = BetaSpeedPolicy(pol)
    try:
        demos = record(sim, lambda obs, ids: speed_policy.act(obs, ids),
                       meta={"expert": {"name": "reward-optimal", **info},
                             "dataset": task.dataset, "task": task.id})
    finally:
        sim.close()
    demos.save(folder)
    return Demonstrations.load(folder)


# ---------------------------------------------------------------------------------------------
# The protocols, as the runner calls them
# ---------------------------------------------------------------------------------------------


def run_reward_protocol(task: Any, prof: Any, method: Any, policy: Any, ctx: Any,
                        eval_seed: int, scenario: Any) -> dict[str, dict[str, float]]:
    """Evaluate a fitted method under a reward protocol.

    Returns:
        Row label -> metrics (one row for reward recovery; for dynamics transfer the retrained
        row and/or the direct "(D)" row).
    """
    from methods._learned import BetaSpeedPolicy

    name = type(method).name
    learned = getattr(method, "learned_reward", None)
    rows: dict[str, dict[str, float]] = {}
    # Row label -> the policy that drove it, for the one-step errors scored at the end.
    drove: dict[str, Any] = {}
    if task.protocol == "reward-recovery":
        m = evaluate_reward(task, prof.horizon, policy, eval_seed, task.dynamics, scenario=scenario)
        if learned is not None:
            m["reward_rank_correlation"] = reward_rank_correlation(learned, ctx.demos)
            np.savez_compressed(Path(ctx.workdir) / "reward_grid.npz",
                                **reward_grid(learned, ctx.demos))
        rows[name], drove[name] = m, policy
        return _with_one_step(rows, drove, ctx.demos)
    if task.protocol != "dynamics-transfer":
        raise ValueError(f"not a reward protocol: {task.protocol!r}")
    new = task.transfer_dynamics
    is_expert = getattr(method, "reference", False) and name == "Expert"
    if not is_expert:
        rows[f"{name} (D)"] = evaluate_reward(task, prof.horizon, policy, eval_seed, new,
                                              scenario=scenario)
        drove[f"{name} (D)"] = policy
    init = getattr(policy, "policy", None)  # BetaSpeedPolicy -> BetaPolicy warm start
    if is_expert:
        # The expert's own recipe under the new dynamics (checkpoint selection included): the
        # Expert row is the reference, trained on the true reward; methods retrain on their
        # learned rewards without it (selecting on the true reward would leak it to them).
        retrained, _ = _train_expert(scenario, task, prof.horizon, _clone_policy(init, new, task),
                                     ctx.seed, dynamics=new, steps=ctx.budget, log=ctx.log,
                                     charge=ctx.charge)
        drove[name] = BetaSpeedPolicy(retrained)
        rows[name] = evaluate_reward(task, prof.horizon, drove[name], eval_seed, new,
                                     scenario=scenario)
    elif learned is not None:
        algo = train_reward_policy(scenario, task, prof.horizon, new, steps=ctx.budget,
                                   seed=ctx.seed, init_policy=init, learned_reward=learned,
                                   log=ctx.log, charge=ctx.charge)
        drove[name] = BetaSpeedPolicy(algo.policy)
        rows[name] = evaluate_reward(task, prof.horizon, drove[name], eval_seed, new,
                                     scenario=scenario)
    return _with_one_step(rows, drove, ctx.demos)


def _with_one_step(rows: dict[str, dict[str, float]], drove: dict[str, Any],
                   demos: Any) -> dict[str, dict[str, float]]:
    """Add each row's one-step error against the task's demonstrations (the reward-optimal
    expert under the training dynamics), as for trajectory runs. Called once every rollout
    and retraining of the run is done, so it cannot change them."""
    from benchmark.evaluate import one_step_metrics

    for label, pol in drove.items():
        rows[label].update(one_step_metrics(pol, demos))
    return rows
