"""Training, checking and caching the reward-optimal expert (the expert of the reward
protocols; its declaration is :mod:`benchmark.experts.reward_optimal`).

How it is trained is :mod:`benchmark.learners.reward_rl`'s (PS-TRPO from the reward's
one-step lookahead prior, best checkpoint kept). Here it is built once per dataset, horizon,
seed and control, checked (its mean reward beside that of SUMO's own IDM driver and of the
greedy prior alone, scored by the same reward) and cached, and its demonstrations (driven by
the policy's mode) are recorded and cached like every other demonstration set.
"""


from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from benchmark import scenario as _scenario
from benchmark.api import SumoModel
from benchmark.demos import Demonstrations, record
from benchmark.env.make import make_sim
from benchmark.experts.sumo_model import EXPERTS as SUMO_EXPERTS
from benchmark.learners.learned import BetaSpeedPolicy, bc_rows, fit_bc, policy_actions
from benchmark.learners.reward_rl import (
    EXPERT_ACTION,
    EXPERT_BC_EPOCHS,
    EXPERT_EPISODES,
    TERMINAL_VALUE,
    GreedyPolicy,
    action_space_for,
    expert_policy,
    train_on_true_reward,
)
from benchmark.reward import evaluate_reward
from benchmark.versioning import closure_hash

#: SUMO's IDM driver: the expert's warm-start demonstrations and its quality yardstick.
IDM = next(e for e in SUMO_EXPERTS if e.name == "idm")


def _code_hash() -> str:
    return closure_hash(Path(__file__))


def learned_expert(task: Any, horizon: float, seed: int, *, scenario: Any,
                   cache: Path | None = None) -> tuple[Any, dict[str, Any]]:
    """The reward-optimal expert policy for a task's dataset and horizon (trained once, cached).

    Returns:
        ``(BetaPolicy, info)``; info holds the quality check (its mean reward and that of
        SUMO's IDM driver under the same reward) and the training settings.
    """
    # Keyed on the code it is trained and checked with (this module's import closure: the
    # harness's evaluation and the shared learner code). The control is in the key: the
    # expert of a ceiling task drives under the safety layer.
    key = (f"{task.dataset}-{scenario.key}-h{horizon:g}-s{seed}-e{EXPERT_EPISODES}"
           f"-a{task.dynamics.accel:g}-d{task.dynamics.decel:g}-{EXPERT_ACTION}"
           f"{_control_tag(task)}"
           f"-c{_code_hash()}")
    folder = (cache or _scenario.CACHE_ROOT / "experts") / key
    info_path = folder / "expert.json"
    if info_path.is_file():
        info = json.loads(info_path.read_text())
        state = torch.load(folder / "policy.pt")
        pol = expert_policy(info["obs_dim"], info["v_max"], info["action"], task.dynamics,
                             task.step_length)
        pol.load_state_dict(state)
        return pol, info
    t0 = time.perf_counter()
    # Warm start: imitate SUMO's IDM driver on this dataset (its own demonstrations task).
    idm_task = task.model_copy(update={"expert": "idm", "protocol": "trajectory"})
    idm = IDM.demonstrations(idm_task, horizon, seed, scenario=scenario)
    v_max = float(idm.meta["v_max"])
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        pol = expert_policy(idm.obs.shape[1], v_max, EXPERT_ACTION, task.dynamics,
                             task.step_length)
    bc_obs, bc_speed = bc_rows(idm)
    fit_bc(pol, bc_obs, policy_actions(pol, bc_obs, bc_speed), epochs=EXPERT_BC_EPOCHS,
           batch_size=64, lr=1e-3, rng=np.random.default_rng(seed))
    steps = EXPERT_EPISODES * int(round(horizon / task.step_length))
    pol, selection = train_on_true_reward(scenario, task, horizon, pol, seed)
    quality = evaluate_reward(task, horizon, BetaSpeedPolicy(pol), seed + 1, task.dynamics,
                              scenario=scenario)
    greedy_q = evaluate_reward(task, horizon, GreedyPolicy(action_space_for(
        "residual", int(idm.obs.shape[1]), task.dynamics, task.step_length, v_max)[2]), seed + 1,
                               task.dynamics, scenario=scenario)
    idm_q = evaluate_reward(idm_task, horizon,
                            SumoModel("IDM", route_file=IDM.route_file(idm_task, scenario)),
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
    pol, info = learned_expert(task, horizon, seed, scenario=scenario)
    key = (f"{task.dataset}-reward-optimal-{scenario.key}-h{horizon:g}-s{seed}{_control_tag(task)}"
           f"-c{_code_hash()}")
    # Read at call time: the cache root can be moved (LEARNSIM_CACHE, tests).
    folder = _scenario.CACHE_ROOT / "demos" / key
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
    demos.save(folder, replace=False)
    return Demonstrations.load(folder)


