"""Benchmark: PS-AIRL training throughput vs the environment alone, on gd.

Measured in one process, one after the other, on the same scenario and horizon:

1. the floor: ``N`` controlled environment steps driven by random speeds (one batched numpy
   draw per step);
2. ``N`` steps of PS-AIRL training (rollouts of ``update_period`` steps, discriminator epochs,
   TRPO step, critic epochs), split into time in the environment and time in the networks.

Prints vehicle-transitions per second, the share of time in SUMO vs the networks, and the
ratio training / floor (issue #24: <= 4 at the paper's hyper-parameters).

    python scripts/bench_learner.py [--dataset gd] [--steps 200] [--horizon 400]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmark.api import FitContext  # noqa: E402
from benchmark.env.make import build  # noqa: E402
from benchmark.experts import demonstrations_for, task_route_file  # noqa: E402
from benchmark.learners.action import action_space  # noqa: E402
from benchmark.learners.adversarial import (  # noqa: E402
    AdversarialConfig,
    AdversarialParams,  # noqa: E402
    AdversarialTrainer,
    AIRLDiscriminator,
)
from benchmark.learners.features import encoded_env, encoding_for, input_width  # noqa: E402
from benchmark.learners.learned import ExpertTransitions, policy_env  # noqa: E402
from benchmark.learners.ps_trpo import PSTRPO, PSTRPOConfig  # noqa: E402
from benchmark.tasks import load_tasks  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", default="gd")
    ap.add_argument("--steps", type=int, default=200, help="environment steps of each measurement")
    ap.add_argument("--horizon", type=float, default=400.0, help="episode length (s); warm-up included")
    ap.add_argument("--warmup", type=int, default=150, help="steps driven before timing (fills the net)")
    ap.add_argument("--batch-size", type=int, default=None, help="override the paper's batch size 64")
    ap.add_argument("--features", default=None,
                    help="input encoding of the learner (benchmark/learners/features.py; default: "
                         "the plugin's, 'kinematic'; 'all' is the raw observation with the lane "
                         "one-hot, the paper's input)")
    ap.add_argument("--json", default=".benchmarks/learner.json")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    task = load_tasks().get(f"{args.dataset}/trajectory-v0")
    prof = task.profile("ci").model_copy(update={"horizon": args.horizon})
    sc = build(task.dataset)
    demos = demonstrations_for(task, args.horizon, 1, scenario=sc)
    ctx = FitContext(task=task, profile_name="ci", profile=prof, scenario=sc, demos=demos,
                     expert_route_file=task_route_file(task, sc), seed=0, workdir=Path("/tmp"))
    p = AdversarialParams()
    if args.batch_size:
        p.batch_size = args.batch_size
    if args.features:
        p.features = args.features
    n_lanes = len(demos.meta["lane_ids"])
    width = input_width(p.features, n_lanes)
    encoding = encoding_for(p.features, n_lanes)
    high = float(demos.meta["v_max"])

    # 1. The floor: random speeds.
    env = ctx.make_env()
    ids, obs = env.reset()
    rng = np.random.default_rng(0)
    for _ in range(args.warmup):
        b = env.step(rng.uniform(0, high, len(ids)))
        ids = b.ids
    t0 = time.perf_counter()
    trans = 0
    for _ in range(args.steps):
        b = env.step(rng.uniform(0, high, len(ids)))
        trans += len(b.prev_ids)
        ids = b.ids
    floor = time.perf_counter() - t0
    env.close()

    # 2. PS-AIRL training on the same env settings (after the same warm-up).
    cfg = PSTRPOConfig(update_period=p.update_period, critic_epochs=p.generator_epochs,
                       batch_size=p.batch_size, seed=0)
    # The plugin's default action parameterisation (benchmark/learners/action.py).
    a_low, a_high, window = action_space(p.action, width, ctx.task.dynamics,
                                         ctx.task.step_length, high)
    algo = PSTRPO(width, a_low, a_high, cfg)
    algo.policy.speed_window = window
    algo.policy.encoding = encoding  # as fit_adversarial: the learner reads its encoding
    trainer = AdversarialTrainer(algo, AIRLDiscriminator(width, (32, 32), 0.99),
                                 ExpertTransitions(demos, algo.policy),
                                 AdversarialConfig(batch_size=p.batch_size), seed=0)
    env = policy_env(algo.policy, encoded_env(ctx.make_env(), encoding))
    algo.collect(env, args.warmup)  # warm-up, not timed
    rows: list[dict] = []
    t0 = time.perf_counter()
    trainer.learn(env, args.steps, log=rows.append, progress=lambda f: None)
    train = time.perf_counter() - t0
    env.close()
    t_env = sum(r["env_seconds"] for r in rows)
    n_tr = sum(r["transitions"] for r in rows)
    out = {
        "dataset": args.dataset, "steps": args.steps, "batch_size": p.batch_size,
        "features": p.features, "input_width": width,
        "floor_seconds": floor, "floor_transitions": trans,
        "train_seconds": train, "train_transitions": n_tr,
        "ratio": train / floor, "share_env": t_env / train, "share_networks": 1 - t_env / train,
        "train_transitions_per_second": n_tr / train,
        "floor_transitions_per_second": trans / floor,
    }
    print(f"{args.dataset}: {args.steps} env steps each, batch size {p.batch_size}, input "
          f"{p.features!r} ({width} columns)")
    print(f"  env with random speeds : {floor:.2f} s ({trans / floor:,.0f} vehicle-transitions/s)")
    print(f"  PS-AIRL training       : {train:.2f} s ({n_tr / train:,.0f} vehicle-transitions/s); "
          f"{100 * t_env / train:.0f}% in the environment, {100 * (1 - t_env / train):.0f}% in the networks")
    print(f"  ratio training / environment: {train / floor:.2f} (issue #24 target <= 4)")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
