"""PS-TRPO on the hand-crafted reward from the expert's greedy start, episode by episode: what
the *sampled* rollouts that TRPO learns from do at red lights and behind leaders, beside what
the policy does when it drives by its mode (not a benchmark run: nothing is stored).

This is how NOTES.md's finding on the reward-optimal expert was measured: the greedy driver
of ``benchmark.protocols.ResidualWindow`` runs no red light when it drives by its mode, but its
sampled rollouts cross ~30 reds in 300 s on HZ-3 from the first episode (a Beta sample around
a stop creeps over the line), so TRPO's objective sees red running as unavoidable and the
mode drifts to running them too::

    python scripts/diagnose_expert.py                    # hz3, 300 s episodes, 6 episodes
    python scripts/diagnose_expert.py --radius 2 --episodes 10
    python scripts/diagnose_expert.py --dataset hz1 --horizon 3600 --episodes 5
"""

from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import benchmark.learners.reward_rl as P  # noqa: E402
from benchmark.env.core import TrafficSim, feature_index  # noqa: E402
from benchmark.env.make import build  # noqa: E402
from benchmark.experts import demonstrations_for  # noqa: E402
from benchmark.learners.learned import BetaSpeedPolicy, policy_env  # noqa: E402
from benchmark.reward import HandcraftedReward, evaluate_reward  # noqa: E402
from benchmark.tasks import load_tasks  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    """Run the diagnosis; print one line per episode."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", default="hz3", help="dataset of the reward-recovery task")
    ap.add_argument("--horizon", type=float, default=300.0, help="episode length (s)")
    ap.add_argument("--episodes", type=int, default=6, help="TRPO episodes")
    ap.add_argument("--radius", type=float, default=P.RESIDUAL_RADIUS,
                    help="half-width (m/s) of the residual around the greedy speed")
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    P.RESIDUAL_RADIUS = args.radius
    task = load_tasks().get(f"{args.dataset}/reward-recovery-v0")
    sc = build(task.dataset)
    idm_task = task.model_copy(update={"expert": "idm", "protocol": "trajectory"})
    idm = demonstrations_for(idm_task, args.horizon, args.seed, scenario=sc)
    sim = TrafficSim(sc, seed=args.seed, horizon=args.horizon, step_length=task.step_length,
                     accel=task.dynamics.accel, decel=task.dynamics.decel, controlled=True,
                     record=False)
    n_lanes = len(sim.lane_ids)
    truth = HandcraftedReward(n_lanes)
    seen: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def reward_fn(obs, act, next_obs, terminated, ran_red=None):  # noqa: ANN001, ANN202
        r = truth(obs, act, next_obs, terminated, ran_red)
        crossed = np.zeros(len(r), bool) if ran_red is None else np.asarray(ran_red, bool)
        seen.append((crossed, r, next_obs[:, feature_index("gap", n_lanes)].copy()))
        return r

    sim.reward_fn = reward_fn
    start = P.expert_policy(idm.obs.shape[1], float(idm.meta["v_max"]), "residual",
                             task.dynamics, task.step_length)
    start.norm.update(idm.obs)
    algo = P.trpo(sim, task.dynamics, task.step_length, args.seed, "residual")
    algo.policy.load_state_dict(start.state_dict())
    env = policy_env(algo.policy, sim)
    per_episode = int(round(args.horizon / task.step_length))
    policy_state = []
    try:
        for ep in range(args.episodes):
            seen.clear()
            rows: list[dict] = []
            algo.learn(env, per_episode, callback=rows.append)
            crossed = np.concatenate([s[0] for s in seen])
            gap = np.concatenate([s[2] for s in seen])
            rew = np.concatenate([s[1] for s in seen])
            policy_state.append((ep, crossed.sum(), (gap < 0).sum(), rew.mean(),
                                 np.mean([r["entropy"] for r in rows]),
                                 copy.deepcopy(algo.policy.state_dict())))
    finally:
        sim.close()
    for ep, reds, overlaps, mean_r, ent, state in policy_state:
        algo.policy.load_state_dict(state)
        q = evaluate_reward(task, args.horizon, BetaSpeedPolicy(algo.policy), args.seed + 1,
                              task.dynamics, scenario=sc)
        print(f"episode {ep + 1}: sampled rollout {int(reds)} red crossings, {int(overlaps)} "
              f"overlap steps, mean reward {mean_r:+.4f}, entropy {ent:+.2f} | by its mode: "
              f"r-bar {q['mean_reward']:+.4f}, {q['red_light_violations']:g} violations, "
              f"{q['collisions']:g} collisions", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
