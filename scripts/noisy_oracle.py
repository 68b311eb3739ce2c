"""Calibration of the closed-loop score: what position RMSE does the expert's own formula get
when its one-step error is that of a learner?

IDM on the observation (the ``IDM-obs`` row) is the oracle: its one-step error against the
demonstrations is ~0.015 m/s. Here its command gets i.i.d. Gaussian noise per vehicle and
step, sized so that the added error has a chosen mean absolute value (``sigma = MAE /
sqrt(2 / pi)``), and the closed loop is scored exactly as ``scripts/ablate_learner.py``
scores a learner (demonstrations seed 1, evaluation seed 99, the same horizon). Several
noise seeds per level show the spread a policy of that one-step error can land in: on a
signalised network a vehicle that arrives a second late waits a whole cycle, so the score
of one policy is a draw from that spread, not a measure of its error. Read a learner's
closed-loop RMSE beside the band of its one-step error here::

    python scripts/noisy_oracle.py --task hz3/trajectory-v1 --mae 0 0.02 0.05 0.1 --seeds 5

Prints, per noise level, the one-step MAE measured on the demonstrations and the position
RMSE of each noise seed with their median and range.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmark.env.make import build  # noqa: E402
from benchmark.evaluate import evaluate_trajectory, one_step_metrics  # noqa: E402
from benchmark.experts import demonstrations_for  # noqa: E402
from benchmark.oracles import IdmObsPolicy  # noqa: E402
from benchmark.tasks import load_tasks  # noqa: E402


class NoisyPolicy:
    """A speed policy's command plus i.i.d. Gaussian noise (seeded), inside [0, v_max] (the
    action space)."""

    def __init__(self, inner: IdmObsPolicy, sigma: float, seed: int) -> None:
        self.inner, self.sigma = inner, float(sigma)
        self.rng = np.random.default_rng(seed)

    def act(self, obs: np.ndarray, ids: list[str]) -> np.ndarray:
        """The inner policy's speeds, each with its own draw of noise."""
        speed = np.asarray(self.inner.act(obs, ids), dtype=np.float64)
        if self.sigma > 0:
            speed = speed + self.rng.normal(0.0, self.sigma, size=speed.shape)
        return np.clip(speed, 0.0, self.inner.v_max)


def main(argv: list[str] | None = None) -> int:
    """Run the calibration (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="hz3/trajectory-v1", help="trajectory task id")
    ap.add_argument("--horizon", type=float, default=300.0, help="seconds of demonstrations "
                    "and of evaluation (ablate_learner's default)")
    ap.add_argument("--mae", type=float, nargs="+", default=[0.0, 0.02, 0.05, 0.1],
                    help="mean absolute one-step errors to add (m/s)")
    ap.add_argument("--seeds", type=int, default=5, help="noise seeds per level")
    a = ap.parse_args(argv)
    task = load_tasks().get(a.task)
    sc = build(task.dataset)
    demos = demonstrations_for(task, a.horizon, 1, scenario=sc)
    oracle = IdmObsPolicy(len(demos.meta["lane_ids"]), float(demos.meta["v_max"]),
                          task.step_length)
    print(f"{a.task}, {a.horizon:g} s, IDM-obs with noise (demonstrations seed 1, evaluation "
          f"seed 99); position RMSE in m")
    for mae in a.mae:
        sigma = mae / math.sqrt(2.0 / math.pi)
        seeds = range(a.seeds) if sigma > 0 else range(1)  # no noise: one run says it all
        rmse, onestep = [], []
        for s in seeds:
            res = evaluate_trajectory(task, a.horizon, NoisyPolicy(oracle, sigma, 1000 + s), 99,
                                      demos, scenario=sc)
            rmse.append(res.metrics["rmse_position"])
            onestep.append(one_step_metrics(NoisyPolicy(oracle, sigma, 2000 + s), demos)
                           .get("onestep_mae", float("nan")))
        r = np.asarray(rmse)
        print(f"  added MAE {mae:5.3f} (sigma {sigma:.3f}): one-step MAE "
              f"{np.nanmean(onestep):.3f}; RMSE median {np.median(r):6.2f}, range "
              f"{r.min():6.2f}-{r.max():6.2f}  [{', '.join(f'{x:.2f}' for x in r)}]",
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
