"""Cross-check our PS-TRPO against sb3-contrib's TRPO on gymnasium ``Pendulum-v1``.

Both learners get the same env-step budget and matched settings:

* rollout length ``--rollout`` env steps per TRPO iteration (ours: ``update_period``; sb3:
  ``n_steps`` with one env) -- with a single agent the paper's 50-step period would give 50
  transitions per update, far too few for a trust-region step, so both use sb3's scale;
* gamma (default 0.9, the rl-baselines3-zoo value for TRPO on Pendulum), GAE lambda 0.95,
  max KL 0.01, 10 CG iterations, 10 line-search steps (factor 0.8);
* CG damping: each learner's own default -- ours 0.01, sb3-contrib 0.1. Damping acts relative
  to the Fisher's scale, which differs between our Beta head and sb3's Gaussian (see
  ``PSTRPOConfig.cg_damping``); sb3-contrib was measured insensitive to it (0.1 slightly better),
  so it keeps its better value;
* critic: Adam 1e-3, 10 epochs of mini-batches of 64 (sb3's ``n_critic_updates``);
* actor and critic: two hidden layers of 32 ReLU units each, separate networks;
* observation normalisation: ours has its built-in running normaliser; sb3 gets
  ``VecNormalize(norm_obs=True, norm_reward=False)`` so neither side has an input-scale edge.

The remaining difference is the action distribution (our Beta vs sb3's state-independent-std
Gaussian, clipped to the bounds) -- which is what the cross-check is about.

Evaluation: deterministic policy (our Beta mean, sb3's Gaussian mean), ``--eval-episodes``
episodes on fixed seeds, mean undiscounted return. A uniform-random policy is the floor.

Usage::

    python scripts/bench_ps_trpo_vs_sb3.py --steps 51200 --seeds 2
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmark.learners.ps_trpo import PSTRPO, GymAgentBatchEnv, PSTRPOConfig  # noqa: E402

ENV_ID = "Pendulum-v1"
EVAL_SEED0 = 10_000  # evaluation episodes use seeds EVAL_SEED0 + k, disjoint from training
SB3_CG_DAMPING = 0.1  # sb3-contrib's default, and its better value in our measurements


def evaluate(policy_fn, episodes: int, env_id: str = ENV_ID) -> float:
    """Mean return of ``policy_fn(obs[1, d]) -> action[1]`` over ``episodes`` seeded episodes."""
    env = gym.make(env_id)
    rets = []
    for k in range(episodes):
        obs, _ = env.reset(seed=EVAL_SEED0 + k)
        total, done = 0.0, False
        while not done:
            a = np.asarray(policy_fn(np.asarray(obs, dtype=np.float32)[None]), dtype=np.float32).reshape(1)
            obs, r, term, trunc, _ = env.step(a)
            total += float(r)
            done = term or trunc
        rets.append(total)
    env.close()
    return float(np.mean(rets))


def random_return(episodes: int = 10, seed: int = 0) -> float:
    """Mean return of a uniform-random policy (the floor both learners must clear)."""
    space = gym.make(ENV_ID).action_space
    rng = np.random.default_rng(seed)
    return evaluate(lambda o: rng.uniform(space.low, space.high), episodes)


def run_ours(steps: int, seed: int, rollout: int = 1024, gamma: float = 0.9, eval_episodes: int = 10) -> float:
    """Train our PS-TRPO for ``steps`` env steps; return the deterministic evaluation return."""
    env = GymAgentBatchEnv(gym.make(ENV_ID))
    cfg = PSTRPOConfig(gamma=gamma, gae_lambda=0.95, max_kl=0.01, update_period=rollout, seed=seed)
    algo = PSTRPO(env.obs_dim, env.action_low, env.action_high, cfg)
    algo.learn(env, steps)
    return evaluate(lambda o: algo.act(o, deterministic=True), eval_episodes)


def run_sb3(steps: int, seed: int, rollout: int = 1024, gamma: float = 0.9, eval_episodes: int = 10) -> float:
    """Train sb3-contrib TRPO with matched settings; return the deterministic evaluation return."""
    from sb3_contrib import TRPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = VecNormalize(DummyVecEnv([lambda: gym.make(ENV_ID)]), norm_obs=True, norm_reward=False, gamma=gamma)
    venv.seed(seed)
    model = TRPO(
        "MlpPolicy",
        venv,
        learning_rate=1e-3,
        n_steps=rollout,
        batch_size=64,
        gamma=gamma,
        gae_lambda=0.95,
        cg_max_steps=10,
        cg_damping=SB3_CG_DAMPING,
        line_search_shrinking_factor=0.8,
        line_search_max_iter=10,
        n_critic_updates=10,
        target_kl=0.01,
        policy_kwargs={"net_arch": {"pi": [32, 32], "vf": [32, 32]}, "activation_fn": torch.nn.ReLU},
        seed=seed,
        device="cpu",
    )
    model.learn(total_timesteps=steps)
    venv.training = False  # freeze the observation statistics for evaluation

    def act(o: np.ndarray) -> np.ndarray:
        a, _ = model.predict(venv.normalize_obs(o), deterministic=True)
        return a

    return evaluate(act, eval_episodes)


def main() -> None:
    """Parse arguments, train both learners per seed and print the comparison."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=51_200, help="env steps per run (rounded up to --rollout)")
    ap.add_argument("--seeds", type=int, default=2, help="number of seeds (0..K-1)")
    ap.add_argument("--rollout", type=int, default=1024, help="env steps per TRPO iteration, both learners")
    ap.add_argument("--gamma", type=float, default=0.9)
    ap.add_argument("--eval-episodes", type=int, default=10)
    args = ap.parse_args()
    torch.set_num_threads(1)

    # sb3 always finishes its last rollout, so give both the same whole number of rollouts.
    steps = -(-args.steps // args.rollout) * args.rollout
    rand = random_return(args.eval_episodes)
    print(f"{ENV_ID}: {steps} env steps/run, rollout {args.rollout}, gamma {args.gamma}, "
          f"{args.eval_episodes} deterministic eval episodes; CG damping ours {PSTRPOConfig().cg_damping}, "
          f"sb3 {SB3_CG_DAMPING}; random policy {rand:.1f}")
    ours_l, sb3_l = [], []
    for seed in range(args.seeds):
        t0 = time.perf_counter()
        ours = run_ours(steps, seed, args.rollout, args.gamma, args.eval_episodes)
        t1 = time.perf_counter()
        sb3 = run_sb3(steps, seed, args.rollout, args.gamma, args.eval_episodes)
        t2 = time.perf_counter()
        ours_l.append(ours)
        sb3_l.append(sb3)
        print(f"seed {seed}: ours {ours:8.1f} ({t1 - t0:5.1f}s)   sb3-contrib {sb3:8.1f} ({t2 - t1:5.1f}s)", flush=True)
    mo, ms = float(np.mean(ours_l)), float(np.mean(sb3_l))
    print(f"mean final return: ours {mo:.1f}   sb3-contrib {ms:.1f}   random {rand:.1f}")
    # Returns are negative: ours/sb3 < 1 means ours is better. The random-normalised score
    # (ret - random) / (sb3 - random) reads as "fraction of sb3's improvement over random".
    print(f"ratio ours/sb3 (of returns) = {mo / ms:.3f}")
    print(f"random-normalised score ours vs sb3 = {(mo - rand) / (ms - rand):.3f}")


if __name__ == "__main__":
    main()
