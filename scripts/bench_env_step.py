"""Benchmark: the controlled environment step vs SUMO's own (uncontrolled) step, on gd.

Both are measured in this one process, one after the other, on the same scenario, seed and
horizon: first SUMO's own model drives (a bare ``simulationStep`` loop), then the policy
drives every vehicle through :class:`benchmark.env.core.TrafficSim` (read every vehicle's
state, build all observations, apply the speeds, step). The policy replays the expert's own
recorded actions (next-step speeds by vehicle and time), so the traffic is as close to SUMO's
own as external control allows (lane changes under external speed control still differ, so
the runs drift apart slowly: collisions of the replay are printed). Since SUMO's own step gets
slower with collisions, the time spent outside ``simulationStep`` (the environment's
overhead) is given separately. Target (issue): controlled / uncontrolled <= 1.5.

Both controls are measured by default, each against the same uncontrolled baseline of this
run: ``direct`` (speed mode 32) and ``ceiling`` (the safety layer's type and speed mode 31,
where SUMO also computes its safe speed for every vehicle).

    python scripts/bench_env_step.py [--dataset gd] [--horizon 1200] [--repeats 3]
                                     [--control both|direct|ceiling]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmark import sumo as _sumo  # noqa: E402
from benchmark.demos import record  # noqa: E402
from benchmark.env.core import TrafficSim  # noqa: E402
from benchmark.env.make import build  # noqa: E402
from benchmark.experts import get_expert
from benchmark.experts.sumo_model import expert_route_file  # noqa: E402
from benchmark.scenario import SumoOptions, sumo_command  # noqa: E402


def uncontrolled(sc, route_file: Path, seed: int, horizon: float) -> tuple[float, int]:
    ls = _sumo.libsumo()
    ls.start(sumo_command(sc, SumoOptions(seed=seed), route_files=[route_file]))
    vsteps = 0
    t0 = time.perf_counter()
    while ls.simulation.getTime() < horizon:
        ls.simulationStep()
        vsteps += ls.vehicle.getIDCount()
    dt = time.perf_counter() - t0
    ls.close()
    return dt, vsteps


def expert_actions(sc, route_file: Path, seed: int, horizon: float) -> np.ndarray:
    """The expert's next-step speeds as a [time, vehicle] table (recorded, not timed)."""
    sim = TrafficSim(sc, seed=seed, horizon=horizon, controlled=False, route_file=route_file)
    demos = record(sim)
    sim.close()
    table = np.zeros((int(horizon) + 2, len(demos.meta["vehicle_ids"])))
    table[np.rint(demos.t).astype(int), demos.vehicle] = demos.action
    return table


def controlled(sc, route_file: Path, seed: int, horizon: float, table: np.ndarray,
               control: str = "direct") -> tuple[float, int, float, int]:
    sim = TrafficSim(sc, seed=seed, horizon=horizon, controlled=True, route_file=route_file,
                     record=True, control=control)
    sim.reset()
    t0 = time.perf_counter()
    while not sim.done:
        speeds = table[int(round(sim.time)), sim.current_state()["vehicle"]]
        sim.step(speeds)
    dt = time.perf_counter() - t0
    sim.close()
    return dt, sim.stats.vehicle_steps, sim.time_in_sumo, sim.stats.collisions


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", default="gd")
    ap.add_argument("--horizon", type=float, default=1200.0, help="simulated seconds per run")
    ap.add_argument("--repeats", type=int, default=3, help="alternating repeats; the minimum counts")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--control", default="both", choices=["both", "direct", "ceiling"],
                    help="which control's step to time against SUMO's own (default: both)")
    ap.add_argument("--json", default=".benchmarks/env_step.json", help="where to save the figures")
    args = ap.parse_args(argv)
    sc = build(args.dataset)
    rf = expert_route_file(sc, get_expert("idm"))
    table = expert_actions(sc, rf, args.seed, args.horizon)
    controls = ["direct", "ceiling"] if args.control == "both" else [args.control]
    unc: list[tuple[float, int]] = []
    con: dict[str, list[tuple[float, int, float, int]]] = {c: [] for c in controls}
    for _ in range(args.repeats):
        unc.append(uncontrolled(sc, rf, args.seed, args.horizon))
        for c in controls:
            con[c].append(controlled(sc, rf, args.seed, args.horizon, table, c))
    results = {c: report(args, min(unc), min(con[c]), c) for c in controls}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(results, indent=1) + "\n")
    return 0


def report(args: argparse.Namespace, unc: tuple[float, int],
           con: tuple[float, int, float, int], control: str) -> dict:
    """Print and return the figures of one control against the uncontrolled baseline."""
    u_t, u_vs = unc
    c_t, c_vs, c_sumo, c_coll = con
    steps = int(args.horizon)
    out = {
        "control": control,
        "dataset": args.dataset, "horizon": args.horizon, "repeats": args.repeats,
        "uncontrolled_ms_per_step": 1e3 * u_t / steps,
        "controlled_ms_per_step": 1e3 * c_t / steps,
        "ratio_per_step": c_t / u_t,
        "uncontrolled_us_per_vehicle_step": 1e6 * u_t / max(u_vs, 1),
        "controlled_us_per_vehicle_step": 1e6 * c_t / max(c_vs, 1),
        "ratio_per_vehicle_step": (c_t / max(c_vs, 1)) / (u_t / max(u_vs, 1)),
        "controlled_share_in_sumo_step": c_sumo / c_t,
        "overhead_ratio": 1.0 + (c_t - c_sumo) / u_t,
        "replay_collisions": c_coll,
        "vehicle_steps": {"uncontrolled": u_vs, "controlled": c_vs},
        "sumo_version": _sumo.sumo_version(),
    }
    print(f"{args.dataset}, {steps} steps, best of {args.repeats}, control={control}:")
    print(f"  uncontrolled SUMO step : {out['uncontrolled_ms_per_step']:.3f} ms/step "
          f"({out['uncontrolled_us_per_vehicle_step']:.2f} us per vehicle-step, {u_vs} vehicle-steps)")
    print(f"  controlled env step    : {out['controlled_ms_per_step']:.3f} ms/step "
          f"({out['controlled_us_per_vehicle_step']:.2f} us per vehicle-step, {c_vs} vehicle-steps; "
          f"{100 * out['controlled_share_in_sumo_step']:.0f}% inside simulationStep)")
    print(f"  ratio controlled/uncontrolled: {out['ratio_per_step']:.2f} per step, "
          f"{out['ratio_per_vehicle_step']:.2f} per vehicle-step (target <= 1.5)")
    print(f"  environment overhead alone (time outside simulationStep): "
          f"{out['overhead_ratio']:.2f} x the uncontrolled step; replay collisions: {c_coll}")
    return out


if __name__ == "__main__":
    sys.exit(main())
