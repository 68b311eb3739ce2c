"""The reward protocols (paper Sec. 5.3 and 5.4): reward recovery and dynamics transfer.

**Reward-optimal expert.** As in the paper, the expert of these tasks is a policy trained on
the hand-crafted reward (:mod:`benchmark.reward`) with parameter-sharing TRPO under the
training dynamics (accel 2 / decel 4 m/s^2), one per dataset and horizon. Its actions are a
correction of at most ``RESIDUAL_RADIUS`` m/s to the reward's one-step greedy speed
(:class:`ResidualWindow`: why, there); training fits SUMO's IDM inside that residual by
behavioural cloning (``EXPERT_BC_EPOCHS``), then runs ``EXPERT_EPISODES`` episodes of TRPO on
the true reward, with exits bootstrapped (``TERMINAL_VALUE``: the metric is a time average, so
leaving the network early must not pay). Its demonstrations (driven by the policy's mode) are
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

from methods._action import SpeedWindow

from benchmark.reward import HandcraftedReward, desired, handcrafted_reward, mean_reward, obstacle

#: Episodes of TRPO on the true reward when training the reward-optimal expert.
EXPERT_EPISODES = 20
#: Behavioural-cloning epochs of the expert's warm start (a fit of IDM inside the residual).
EXPERT_BC_EPOCHS = 30
#: The expert policy's action parameterisation: ``"residual"`` (:class:`ResidualWindow`) or one
#: of ``methods/_action.py``'s.
EXPERT_ACTION = "residual"
#: PS-TRPO's value after a vehicle leaves the network when training on a reward (the expert,
#: and every dynamics-transfer retraining): see :func:`train_reward_policy`.
TERMINAL_VALUE = "bootstrap"
#: Half-width (m/s) of the expert's residual interval around the reward's greedy speed.
RESIDUAL_RADIUS = 4.0


@dataclass(frozen=True)
class ResidualWindow(SpeedWindow):
    """The expert's action: a correction of at most ``radius`` m/s to the reward's greedy speed.

    The greedy speed is the hand-crafted reward's ``v_des`` clipped to what the dynamics allow
    from the vehicle's speed: the one-step maximiser of the reward, a driver that stops at
    every red (0 violations, 0 collisions on HZ-3 over 300 s). A Beta policy that has to find
    that behaviour by itself does not: PS-TRPO on the true reward, from a fresh policy or from
    a behavioural-cloning fit of SUMO's IDM, converges to cruising at v_max through red lights
    (~30 violations in 300 s on HZ-3, flat over 300 episodes; NOTES.md), because a Beta sample
    is never exactly a stop and the crossing penalty is rare. So, as residual policy learning
    does (Silver et al. 2018, Johannink et al. 2019), the policy learns a correction to a
    controller that is already sound: ``u`` in ``[0, 1]`` picks a speed in ``[greedy - radius,
    greedy + radius]``, clipped to the feasible window; ``u = 0.5`` (the mode of the initial
    policy, whose output layer starts at zero) is the greedy speed itself. PS-TRPO then
    improves on the greedy driver where looking ahead pays (braking earlier for a queue,
    keeping a longer headway). The prior reads only the observation, as the policy does.

    Measured on HZ-3 at ``ci`` (300 s, seed 12345, 2026-12-12; mean reward / red-light
    violations / collisions of the check run): the greedy prior alone -0.012 / 0 / 0; SUMO's
    IDM -0.007 / 0 / 0; the recipe above (radius 4, 30 BC epochs, 20 episodes) -0.009 / 0 / 2;
    the same from a plain Beta over speeds (the previous recipe) -0.13 / 29 / 1, and 300
    episodes do not change it (-0.115 / 29). TRPO on the residual without the BC fit ends
    near the prior (-0.016 to -0.024 after 20-100 episodes); the BC fit without TRPO runs reds
    (9-15), which the 20 episodes of TRPO then remove. So at ``ci`` the expert stops at every
    red but does not beat IDM, whose car following the safe-gap reward all but describes.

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
        """The reward's desired speed, clipped to the feasible window."""
        if len(obs) == 0:
            return np.zeros(0)
        o = np.asarray(obs).reshape(len(obs), -1)
        v_des, _ = desired(*obstacle(o, self.n_lanes))
        lo, hi = self.feasible(o)
        return np.clip(v_des, lo, hi)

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
            last.bias.zero_()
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
    from benchmark.env.core import TrafficSim
    from methods._learned import policy_env

    sim = TrafficSim(scenario, seed=seed, horizon=horizon, step_length=task.step_length,
                     accel=dynamics.accel, decel=dynamics.decel, controlled=True, record=False)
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
    from benchmark.env.core import TrafficSim

    return len(TrafficSim(scenario, seed=0, horizon=1.0).lane_ids)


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
    key = (f"{task.dataset}-{scenario.key}-h{horizon:g}-s{seed}-e{EXPERT_EPISODES}"
           f"-a{task.dynamics.accel:g}-d{task.dynamics.decel:g}-{EXPERT_ACTION}"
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
    algo = train_reward_policy(scenario, task, horizon, task.dynamics, steps=steps, seed=seed,
                               init_policy=pol)
    pol = algo.policy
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
            "greedy_mean_reward": greedy_q["mean_reward"],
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


def learned_expert_demos(task: Any, horizon: float, seed: int, *, scenario: Any) -> Any:
    """Demonstrations of the reward-optimal expert (recorded once, cached, validated)."""
    from benchmark.demos import Demonstrations, record
    from benchmark.env.core import TrafficSim
    from benchmark.scenario import CACHE_ROOT
    from benchmark.versioning import EVAL_CODE, code_hash, methods_code_hash
    from methods._learned import BetaSpeedPolicy

    pol, info = learned_expert(task, horizon, seed, scenario=scenario)
    key = (f"{task.dataset}-reward-optimal-{scenario.key}-h{horizon:g}-s{seed}"
           f"-c{code_hash(EVAL_CODE)}-m{methods_code_hash()}")
    folder = CACHE_ROOT / "demos" / key
    if (folder / "manifest.json").is_file():
        return Demonstrations.load(folder)
    sim = TrafficSim(scenario, seed=seed, horizon=horizon, step_length=task.step_length,
                     accel=task.dynamics.accel, decel=task.dynamics.decel, controlled=True)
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
    if task.protocol == "reward-recovery":
        m = evaluate_reward(task, prof.horizon, policy, eval_seed, task.dynamics, scenario=scenario)
        if learned is not None:
            m["reward_rank_correlation"] = reward_rank_correlation(learned, ctx.demos)
            np.savez_compressed(Path(ctx.workdir) / "reward_grid.npz",
                                **reward_grid(learned, ctx.demos))
        rows[name] = m
        return rows
    if task.protocol != "dynamics-transfer":
        raise ValueError(f"not a reward protocol: {task.protocol!r}")
    new = task.transfer_dynamics
    is_expert = getattr(method, "reference", False) and name == "Expert"
    if not is_expert:
        rows[f"{name} (D)"] = evaluate_reward(task, prof.horizon, policy, eval_seed, new,
                                              scenario=scenario)
    if learned is not None or is_expert:
        init = getattr(policy, "policy", None)  # BetaSpeedPolicy -> BetaPolicy warm start
        algo = train_reward_policy(scenario, task, prof.horizon, new, steps=ctx.budget,
                                   seed=ctx.seed, init_policy=init,
                                   learned_reward=None if is_expert else learned,
                                   log=ctx.log, charge=ctx.charge)
        rows[name] = evaluate_reward(task, prof.horizon, BetaSpeedPolicy(algo.policy), eval_seed,
                                     new, scenario=scenario)
    return rows
