"""The trajectory protocol (paper Sec. 5.2, Table 1): imitate the expert's trajectories.

A method learns from the expert's demonstrations; its policy drives every vehicle of the
task's scenario under the evaluation seed, and the run is compared with the demonstrations:
RMSE of position and speed, plus collisions, red-light violations, unfinished vehicles,
mean travel time, the distributional realism metrics (:mod:`benchmark.realism`) and (for a
speed policy) its one-step error on the demonstration states. The evaluated trajectory is
kept beside the metrics (``trajectory.npz``) and the signal cycles per lane in the manifest
(``signal_cycles``), for the figures.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from benchmark.evaluate import evaluate_trajectory
from benchmark.protocols.base import Evaluation, PaperTable, Protocol, ProtocolRun


@dataclass(frozen=True)
class TrajectoryProtocol(Protocol):
    """Position and speed RMSE against the demonstrations."""

    def evaluate(self, run: ProtocolRun) -> Evaluation:
        """Roll the policy out once and compare with the demonstrations."""
        res = evaluate_trajectory(run.task, run.profile.horizon, run.policy, run.eval_seed,
                                  run.ctx.demos, scenario=run.scenario)
        # numpy's stub: mypy matches a **dict of arrays against savez_compressed's
        # `allow_pickle: bool` too; the keys here are array names.
        np.savez_compressed(run.run_dir / "trajectory.npz",
                            **res.trajectory)  # type: ignore[arg-type]
        lane_ids = run.ctx.demos.meta["lane_ids"]
        return Evaluation({type(run.method).name: dict(res.metrics)}, res.sim_steps,
                          {"vehicle_steps_eval": res.vehicle_steps,
                           "sumo_command_eval": res.command,
                           # For the realism figures (queues and throughput per approach).
                           "signal_cycles": {lane_ids[k]: c
                                             for k, c in res.signal_cycles.items()}})


PROTOCOL = TrajectoryProtocol(
    name="trajectory",
    title="Trajectory simulation",
    order=10,
    summary="Imitate expert trajectories, scored by position/speed RMSE (paper Table 1).",
    expert_kind="imitation",
    expert_note="it imitates a driver's trajectories",
    table=PaperTable(
        1, "table1_trajectory.tex", "tab:learnsim-trajectory",
        ("rmse_position", "rmse_speed"), True,
        "Trajectory simulation (paper Table 1): RMSE between the expert trajectories and the "
        "simulated ones.",
    ),
    const_vmax_badge=True,
)
