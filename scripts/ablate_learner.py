"""Fit one learner with parameter overrides and a chosen budget, then evaluate it: the quick
loop for ablations of BC, MA-GAIL and PS-AIRL (not a benchmark run: nothing is stored).

Prints the trajectory metrics, the last-20-iteration means of the discriminator's accuracy
and of the rollout census (stopped share and mean speed, beside the expert's), and for PS-AIRL
what its learned reward r(s) says about the expert's states by speed, beside the
discriminator's logit for alternative actions. This is how the findings in NOTES.md on the
adversarial learners' racing were measured, e.g.::

    python scripts/ablate_learner.py PS-AIRL --steps 30000
    python scripts/ablate_learner.py PS-AIRL --steps 30000 --set action=window bc_epochs=0
    python scripts/ablate_learner.py BC --seed 2 --set action=window

Values of ``--set`` are parsed as JSON where they can be (``5``, ``false``), else as strings.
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

from benchmark.api import FitContext
from benchmark.env.core import N_FEATURES, feature_index  # noqa: E402
from benchmark.env.make import build  # noqa: E402
from benchmark.evaluate import evaluate_trajectory
from benchmark.experts import demonstrations_for, task_route_file  # noqa: E402
from benchmark.plugins import discover, get_plugin  # noqa: E402
from benchmark.tasks import load_tasks  # noqa: E402

SHOWN = ("rmse_position", "rmse_speed", "collisions", "red_light_violations", "mean_travel_time",
         "onestep_mae", "onestep_mae_signal")


def _overrides(pairs: list[str]) -> dict[str, object]:
    out: dict[str, object] = {}
    for kv in pairs:
        if "=" not in kv:
            raise SystemExit(f"--set expects name=value, got {kv!r}")
        k, v = kv.split("=", 1)
        try:
            out[k] = json.loads(v)
        except json.JSONDecodeError:
            out[k] = v
    return out


def _airl_report(trainer, demos) -> None:
    """r(s) by speed band on the expert's states, and the logit of alternative actions."""
    # The trainer's states may be an encoding (features=...): the physical features are the
    # last N_FEATURES columns either way.
    nl = trainer.expert.obs.shape[1] - N_FEATURES
    vi, si, di = (feature_index(n, nl) for n in ("speed", "signal", "signal_distance"))
    ex = trainer.expert
    idx = np.random.default_rng(0).choice(len(ex), min(2000, len(ex)), replace=False)
    o, act, on, term = ex.obs[idx], ex.act[idx], ex.next_obs[idx], ex.terminal[idx]
    v = o[:, vi]
    high = float(demos.meta["v_max"])
    with torch.no_grad():
        for name, a in [("expert's", act), ("keep speed", v), ("accel 2", np.minimum(v + 2, high)),
                        ("v_max", np.full_like(v, high)), ("brake 4", np.maximum(v - 4, 0))]:
            if trainer.algo.policy.speed_window is not None and name != "expert's":
                a = trainer.algo.policy.speed_window.from_speed(o, a)
            b = trainer._batch(o, np.asarray(a, dtype=np.float32), on, term)
            print(f"  action {name:10s}: logit {trainer.disc.logit(*b).mean():7.2f}, "
                  f"log pi {b[4].mean():7.2f}")
        if getattr(trainer, "absorbing", False):
            print(f"  absorbing state: policy reward {trainer.absorbing_reward():7.2f} "
                  f"(an exit is worth it / (1 - gamma))")
        if hasattr(trainer.disc, "reward"):
            z = trainer.std(torch.tensor(o))
            if getattr(trainer, "absorbing", False):  # states in the network: indicator 0
                z = torch.cat([z, torch.zeros((len(z), 1))], dim=1)
            r = trainer.disc.reward(z).numpy()
            for lo, hi in [(0, 0.5), (0.5, 4), (4, 8), (8, 99)]:
                s = (v >= lo) & (v < hi)
                if s.any():
                    print(f"  r(s) on expert states at {lo}-{hi} m/s: {r[s].mean():6.2f} (n={s.sum()})")
            red = (o[:, si] < 0.5) & (o[:, di] < 60)
            if red.any():
                print(f"  r(s) on expert states within 60 m of a red: {r[red].mean():6.2f} (n={red.sum()})")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("method", help="plugin name, e.g. BC, MA-GAIL, PS-AIRL")
    ap.add_argument("--task", default="hz3/trajectory-v0", help="trajectory task id")
    ap.add_argument("--steps", type=int, default=3000, help="simulator-step budget of the fit")
    ap.add_argument("--horizon", type=float, default=300.0,
                    help="seconds of demonstrations and of evaluation")
    ap.add_argument("--seed", type=int, default=0, help="training seed")
    ap.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE",
                    help="parameter overrides of the plugin's Params")
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    task = load_tasks().get(a.task)
    prof = task.profile("ci").model_copy(update={"sim_steps": a.steps, "horizon": a.horizon,
                                                 "wall_time": 1e9})
    sc = build(task.dataset)
    demos = demonstrations_for(task, prof.horizon, 1, scenario=sc)
    logs: list[dict] = []
    work = Path("/tmp") / "ablate_learner"
    work.mkdir(exist_ok=True)
    ctx = FitContext(task=task, profile_name="ci", profile=prof, scenario=sc, demos=demos,
                     expert_route_file=task_route_file(task, sc), seed=a.seed, workdir=work,
                     log=logs.append)
    cls = get_plugin(a.method, discover()).cls
    m = cls(cls.make_params(_overrides(a.set) or None, profile="ci"))
    t0 = time.perf_counter()
    m.fit(ctx)
    fit_s = time.perf_counter() - t0
    r = evaluate_trajectory(task, prof.horizon, m.policy(), 99, demos, scenario=sc)
    print(f"{a.method} {' '.join(a.set)} | {a.steps} steps, fit {fit_s:.0f} s | "
          + ", ".join(f"{k} {r.metrics[k]:.2f}" for k in SHOWN if k in r.metrics))
    adv = [row for row in logs if row.get("phase") == "adversarial"][-20:]
    if adv:
        print("  last 20 iterations: " + ", ".join(
            f"{k} {np.mean([row[k] for row in adv]):.3f}"
            for k in ("disc_accuracy_expert", "disc_accuracy_policy", "entropy",
                      "mean_surrogate_reward", "rollout_stopped_fraction",
                      "expert_stopped_fraction", "rollout_mean_speed", "expert_mean_speed")
            if all(k in row for row in adv)))
    if getattr(m, "trainer", None) is not None:
        _airl_report(m.trainer, demos)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
