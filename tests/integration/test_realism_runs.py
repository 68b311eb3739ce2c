"""The realism metrics on SUMO's tiny scenario: every trajectory run stores them, and the
evaluation log reads as the demonstrations do (the headway's gap and the signal plan)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchmark import realism
from benchmark.demos import record
from benchmark.env.core import FAR, TrafficSim
from benchmark.plugins import discover
from benchmark.run.plan import plan
from benchmark.run.sweep import sweep
from benchmark.scenario import Scenario
from benchmark.tasks import load_tasks

NAMES = [realism.SCORE] + [realism.metric_name(d, f.name) for f in realism.FEATURES
                           for d in realism.DISTANCES]


@pytest.mark.sumo
@pytest.mark.integration
def test_tiny_trajectory_runs_store_the_realism_metrics(tmp_path: Path) -> None:
    runs, _ = plan(load_tasks(), discover(), profile="smoke", tasks=["tiny/trajectory-v0"],
                   methods=["Expert", "Const-Vmax"], results=tmp_path / "results")
    res = sweep(runs, jobs=1)
    assert not res.failed, res.failed
    scores = {}
    for run in runs:
        rows = pd.read_parquet(Path(run.spec.run_dir) / "metrics.parquet")
        metrics = dict(zip(rows["metric"], rows["value"], strict=True))
        assert set(NAMES) <= set(metrics), sorted(set(NAMES) - set(metrics))
        # tiny has a signal: queues and throughput are measured, so every value is a number.
        assert all(np.isfinite(metrics[n]) for n in NAMES), metrics
        scores[run.spec.method] = metrics[realism.SCORE]
        with np.load(Path(run.spec.run_dir) / "trajectory.npz") as z:
            assert "gap" in z.files
    # The expert re-run under another seed (the noise floor) is closer than a constant policy.
    assert scores["Expert"] < scores["Const-Vmax"]


@pytest.mark.sumo
def test_sumo_log_reads_as_its_demonstrations(tiny_scenario: Scenario) -> None:
    demos = record(TrafficSim(tiny_scenario, seed=2, horizon=60.0, controlled=False))
    sim = TrafficSim(tiny_scenario, seed=2, horizon=60.0, controlled=False)
    try:
        sim.reset()
        while not sim.done:
            sim.step(None)
    finally:
        sim.close()
    log, expert = sim.log.arrays(), demos.trajectory()
    assert set(log) == set(expert)
    for k in log:
        np.testing.assert_array_equal(log[k], expert[k], err_msg=k)
    assert (log["gap"] < FAR).any()
    cycles = sim.signal_cycles()
    assert cycles and all(c > 0 for c in cycles.values())
    # Only lanes that end at the signal are approaches.
    assert len(cycles) < len(sim.lane_ids)
