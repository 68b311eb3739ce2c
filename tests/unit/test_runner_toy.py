"""The runner's promises on the toy simulation, without SUMO (``nox -s quick``): resume,
failures recorded while the sweep goes on, bad actions named, and determinism.

The same promises are tested on SUMO's tiny scenario, with crashes, timeouts and SIGKILLs,
in ``tests/integration/test_runner.py`` and ``test_crash.py``; this module is the seconds-long
version that a machine without SUMO can run.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
from helpers import TEST_PLUGINS, TOY_TASKS, file_bytes, leftovers

from benchmark.plugins import discover
from benchmark.run.plan import plan
from benchmark.run.sweep import sweep
from benchmark.tasks import load_tasks

PROFILE = "smoke"
TASKS = ["toy/trajectory-v0", "toy/krauss-sanity-v0"]
REFERENCE = ["Expert", "CFM-default", "Const-Vmax"]
FAULTY = ["raise_in_fit.py", "nan_actions.py"]


@pytest.fixture(scope="module")
def swept(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """One sweep on the toy: the reference rows, then two failing plugins on one task."""
    root = tmp_path_factory.mktemp("toy") / "results"
    plugins = discover(extra=[str(TEST_PLUGINS / f) for f in FAULTY])
    reg = load_tasks(TOY_TASKS)
    runs, _ = plan(reg, plugins, profile=PROFILE, tasks=TASKS, methods=REFERENCE, results=root)
    bad, _ = plan(reg, plugins, profile=PROFILE, tasks=[TASKS[0]],
                  methods=["Test-RaiseInFit", "Test-NaNActions"], results=root)
    res = sweep(bad + runs, jobs=2)
    return {"root": root, "runs": runs, "bad": bad, "res": res, "plugins": plugins, "reg": reg}


def _manifest(run: Any) -> dict[str, Any]:
    return json.loads((Path(run.spec.run_dir) / "manifest.json").read_text())


def test_failures_are_recorded_and_the_sweep_goes_on(swept: dict[str, Any]) -> None:
    res = swept["res"]
    assert sorted(res.finished) == sorted(r.spec.run_id for r in swept["runs"])
    failed = dict(res.failed)
    raise_run, nan_run = swept["bad"]
    assert failed[raise_run.spec.run_id] == "RuntimeError: deliberate failure in fit (test plugin)"
    man = _manifest(raise_run)
    assert man["status"] == "failed" and man["failed_in"] == "fit"
    assert "raise_in_fit.py" in man["traceback"]
    # A bad action fails its run with the vehicle's name.
    nan = _manifest(nan_run)
    vehicle = (Path(nan_run.spec.run_dir) / "artifacts" / "poisoned.txt").read_text()
    assert nan["status"] == "failed" and nan["error"].startswith("ActionError: ")
    assert "non-finite action nan" in nan["error"] and f"for vehicle {vehicle!r}" in nan["error"]
    assert leftovers(swept["root"]) == []


def test_expert_rerun_is_exact_and_rows_are_stored(swept: dict[str, Any]) -> None:
    for run in swept["runs"]:
        man = _manifest(run)
        assert man["status"] == "finished" and man["scenario"]["simulator"] == "toy"
        rows = pd.read_parquet(Path(run.spec.run_dir) / "metrics.parquet")
        metrics = dict(zip(rows["metric"], rows["value"], strict=True))
        assert {"rmse_position", "rmse_speed", "collisions", "realism_score",
                "realism_w1_queue", "realism_ks_headway", "realism_energy_jerk"} <= set(metrics)
        if run.spec.method == "Expert" and run.spec.task_id == "toy/trajectory-v0":
            assert metrics["rmse_position"] == 0.0  # the deterministic IDM re-run
            assert metrics["realism_score"] == 0.0


def test_resume_runs_nothing_and_changes_no_byte(swept: dict[str, Any]) -> None:
    root = swept["root"]
    before = file_bytes(root)
    again, _ = plan(swept["reg"], swept["plugins"], profile=PROFILE, tasks=TASKS,
                    methods=REFERENCE, results=root)
    assert [r.state for r in again] == ["cached"] * len(again)
    res = sweep(again, jobs=2)
    assert res.finished == [] and len(res.cached) == len(again)
    assert file_bytes(root) == before


def test_a_run_reproduces_in_another_store_and_profiles_are_distinct(
        swept: dict[str, Any], tmp_path: Path) -> None:
    reg, plugins = swept["reg"], swept["plugins"]
    first, _ = plan(reg, plugins, profile="smoke", tasks=[TASKS[0]], methods=["Const-Vmax"],
                    results=tmp_path)
    assert sweep(first, jobs=1).finished
    cached, _ = plan(reg, plugins, profile="smoke", tasks=[TASKS[0]], methods=["Const-Vmax"],
                     results=tmp_path)
    assert [r.state for r in cached] == ["cached"]
    # The same configuration in another store gives the same metric rows, byte for byte.
    twin = [r for r in swept["runs"] if r.spec.method == "Const-Vmax"
            and r.spec.task_id == TASKS[0]][0]
    a = pd.read_parquet(Path(first[0].spec.run_dir) / "metrics.parquet")
    b = pd.read_parquet(Path(twin.spec.run_dir) / "metrics.parquet")
    pd.testing.assert_frame_equal(a.drop(columns=["run_id"]), b.drop(columns=["run_id"]))
    # Another profile is another configuration.
    other, _ = plan(reg, plugins, profile="ci", tasks=[TASKS[0]], methods=["Const-Vmax"],
                    results=tmp_path)
    assert {r.state for r in other} == {"todo"}
