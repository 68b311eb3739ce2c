"""The realism metrics' noise floor for a heterogeneous expert, beyond the Expert row.

The Expert row of a trajectory task is the expert re-run under the evaluation seed against its
demonstrations (recorded under the demonstration seed): the distance between two expert runs
that differ only in SUMO's seed. For ``idm-hetero`` that distance is exactly 0: its per-vehicle
parameters are drawn once from a fixed ``population_seed`` and its sigma is 0, so SUMO's seed
changes nothing. This script measures the floor a reader may have in mind instead: the same
heterogeneous expert with its population drawn from another seed (other drivers from the same
distributions), driven under the evaluation seed and scored against the demonstrations with
:func:`benchmark.realism.realism_metrics`. Not a benchmark run: nothing is stored::

    python scripts/realism_noise_floor.py                               # hz1/idm-hetero-v0, ci
    python scripts/realism_noise_floor.py --profile paper --population-seeds 1 2 3
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmark import realism  # noqa: E402
from benchmark.env.make import build, make_sim  # noqa: E402
from benchmark.experts import expert_for  # noqa: E402
from benchmark.experts.sumo_model import SumoModelExpert, expert_route_file  # noqa: E402
from benchmark.metrics import trajectory_rmse  # noqa: E402
from benchmark.seeding import PURPOSE_DEMO, PURPOSE_EVAL, derive_seed  # noqa: E402
from benchmark.tasks import load_tasks  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    """Print the realism W1 distances and the composite of each population seed."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="hz1/idm-hetero-v0", help="a task with a hetero expert")
    ap.add_argument("--profile", default="ci", help="profile whose horizon is used (default ci)")
    ap.add_argument("--rep", type=int, default=0, help="repetition of the evaluation seed")
    ap.add_argument("--population-seeds", type=int, nargs="+", default=[1, 2],
                    help="population seeds to draw other drivers from (default 1 2)")
    args = ap.parse_args(argv)

    registry = load_tasks()
    task = registry.get(args.task)
    expert = expert_for(task)
    if not isinstance(expert, SumoModelExpert) or not expert.hetero:
        print(f"error: {args.task}'s expert {expert.name!r} is not a heterogeneous SUMO model",
              file=sys.stderr)
        return 2
    horizon = task.profile(args.profile).horizon
    scenario = build(task.dataset)
    demos = expert.demonstrations(task, horizon, derive_seed(registry.base_seed, PURPOSE_DEMO,
                                                             task.id, 0), scenario=scenario)
    seed = derive_seed(registry.base_seed, PURPOSE_EVAL, task.id, args.rep)
    names = [f.name for f in realism.FEATURES]
    print(f"{args.task}, horizon {horizon:g} s, evaluation seed {seed}: W1 against the "
          f"demonstrations (population seed {expert.population_seed})")
    print(f"{'population':>12} {'pos RMSE':>9} {'score':>7} " + " ".join(f"{n:>11}" for n in names))
    for pop in [expert.population_seed, *args.population_seeds]:
        variant = dataclasses.replace(expert, name=f"{expert.name}-pop{pop}", population_seed=pop)
        sim = make_sim(scenario, seed=seed, horizon=horizon, step_length=task.step_length,
                       accel=task.dynamics.accel, decel=task.dynamics.decel, controlled=False,
                       route_file=expert_route_file(scenario, variant))
        try:
            sim.reset()
            while not sim.done:
                sim.step(None)
        finally:
            sim.close()
        log, ref = sim.log.arrays(), demos.trajectory()
        m = realism.realism_metrics(ref, log, horizon=horizon, step_length=task.step_length,
                                    lane_ids=list(demos.meta["lane_ids"]),
                                    signal_cycles=sim.signal_cycles())
        rmse = trajectory_rmse(ref, log, horizon=horizon, step_length=task.step_length,
                               n_vehicles=len(demos.meta["vehicle_ids"]))["rmse_position"]
        label = f"{pop}" + (" (Expert)" if pop == expert.population_seed else "")
        print(f"{label:>12} {rmse:9.2f} {m[realism.SCORE]:7.3f} "
              + " ".join(f"{m[realism.metric_name('w1', n)]:11.3f}" for n in names))
    return 0


if __name__ == "__main__":
    sys.exit(main())
