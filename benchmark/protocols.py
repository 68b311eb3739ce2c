"""The reward protocols (paper Sec. 5.3 and 5.4): reward recovery and dynamics transfer.

**Reward-optimal expert.** As in the paper, the expert of these tasks is a policy trained on
the hand-crafted reward (:mod:`benchmark.reward`) with parameter-sharing TRPO under the
training dynamics (accel 2 / decel 4 m/s^2), one per dataset and horizon. Training starts from
a behavioural-cloning fit of the IDM expert's demonstrations (a sensible driver to improve on:
from scratch, TRPO needs far more simulation than any profile affords) and then runs
``EXPERT_EPISODES`` episodes of TRPO on the true reward. Its demonstrations (driven by the
policy's mode) are cached like every other demonstration set, keyed by scenario, horizon, seed
and code. Its quality is checked and recorded: the mean reward it reaches, beside that of SUMO's
own IDM driver scored by the same reward.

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
from pathlib import Path
from typing import Any

import numpy as np

from benchmark.reward import HandcraftedReward, handcrafted_reward, mean_reward

#: Episodes of TRPO on the true reward when training the reward-optimal expert.
EXPERT_EPISODES = 20
#: Behavioural-cloning epochs of the expert's warm start.
EXPERT_BC_EPOCHS = 10
#: The expert policy's action parameterisation (``methods/_action.py``).
EXPERT_ACTION = "speed"


def _trpo(sim: Any, dynamics: Any, step_length: float, seed: int, action: str) -> Any:
    """PS-TRPO for ``sim`` whose policy's actions are ``action`` under ``dynamics``."""
    from methods._action import action_space
    from methods._ps_trpo import PSTRPO, PSTRPOConfig

    low, high, window = action_space(action, sim.obs_dim, dynamics, step_length, sim.action_high)
    algo = PSTRPO(sim.obs_dim, low, high, PSTRPOConfig(seed=seed % (2**31)))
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
    from methods._learned import BetaSpeedPolicy, fit_bc, new_speed_policy, policy_actions

    # Keyed on the harness code and on the shared learner code it trains with.
    key = (f"{task.dataset}-{scenario.key}-h{horizon:g}-s{seed}-e{EXPERT_EPISODES}"
           f"-a{task.dynamics.accel:g}-d{task.dynamics.decel:g}-{EXPERT_ACTION}"
           f"-c{code_hash(EVAL_CODE)}-m{methods_code_hash()}")
    folder = (cache or CACHE_ROOT / "experts") / key
    info_path = folder / "expert.json"
    if info_path.is_file():
        info = json.loads(info_path.read_text())
        state = torch.load(folder / "policy.pt")
        pol = new_speed_policy(info["obs_dim"], info["v_max"], action=info["action"],
                               dynamics=task.dynamics, step_length=task.step_length)
        pol.load_state_dict(state)
        return pol, info
    t0 = time.perf_counter()
    # Warm start: imitate SUMO's IDM driver on this dataset (its own demonstrations task).
    idm_task = task.model_copy(update={"expert": "idm", "protocol": "trajectory"})
    idm = demonstrations_for(idm_task, horizon, seed, scenario=scenario)
    v_max = float(idm.meta["v_max"])
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        pol = new_speed_policy(idm.obs.shape[1], v_max, action=EXPERT_ACTION,
                               dynamics=task.dynamics, step_length=task.step_length)
    fit_bc(pol, idm.obs, policy_actions(pol, idm.obs, idm.action), epochs=EXPERT_BC_EPOCHS,
           batch_size=64, lr=1e-3, rng=np.random.default_rng(seed))
    steps = EXPERT_EPISODES * int(round(horizon / task.step_length))
    algo = train_reward_policy(scenario, task, horizon, task.dynamics, steps=steps, seed=seed,
                               init_policy=pol)
    pol = algo.policy
    quality = evaluate_reward(task, horizon, BetaSpeedPolicy(pol), seed + 1, task.dynamics,
                              scenario=scenario)
    from benchmark.evaluate import task_route_file

    idm_q = evaluate_reward(idm_task, horizon,
                            SumoModel("IDM", route_file=task_route_file(idm_task, scenario)),
                            seed + 1, task.dynamics, scenario=scenario)
    info = {"obs_dim": int(idm.obs.shape[1]), "v_max": v_max, "horizon": horizon, "seed": seed,
            "episodes": EXPERT_EPISODES, "bc_epochs": EXPERT_BC_EPOCHS, "train_steps": steps,
            "action": EXPERT_ACTION,
            "mean_reward": quality["mean_reward"], "sumo_idm_mean_reward": idm_q["mean_reward"],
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
