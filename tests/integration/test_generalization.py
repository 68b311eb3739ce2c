"""The generalization protocol end to end (issue #26, item 2), on small scenarios of a test's
own task file: fit on the tiny scenario, evaluate on (a) the same network with other demand
(the lane one-hot means the same lanes) and (b) another network, the native SUMO 2x2 grid
example (a policy sees the grid's observations in tiny's layout). The reference rows and BC
run at the smoke profile in worker processes, every metric is stored, and the report renders
the generalization table."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest
from helpers import REPO, cli

pytestmark = [pytest.mark.sumo, pytest.mark.slow]

TASKS = """\
schema_version: 1
extends: builtin
datasets:
  tiny-late:
    cityflow: late/
    description: "The tiny network, every vehicle 2 s later and every fourth left out"
  grid:
    sumo: grid/
    description: "The 2x2 grid example (another network)"
tasks:
  tiny/generalization-late-v1:
    dataset: tiny
    test_dataset: tiny-late
    protocol: generalization
    expert: idm
    description: "Fit on tiny, evaluate on tiny with other demand."
    profiles:
      smoke: {horizon: 30, sim_steps: 150}
  tiny/generalization-grid-v1:
    dataset: tiny
    test_dataset: grid
    protocol: generalization
    expert: idm
    description: "Fit on tiny, evaluate on the 2x2 grid."
    profiles:
      smoke: {horizon: 30, sim_steps: 150}
"""

METHODS = ("Expert", "Const-Vmax", "IDM-obs", "CFM-default", "BC")


@pytest.fixture
def task_file(tmp_path: Path) -> Path:
    folder = tmp_path / "mine"
    (folder / "late").mkdir(parents=True)
    shutil.copy(REPO / "datasets" / "tiny" / "roadnet.json", folder / "late" / "roadnet.json")
    flow = json.loads((REPO / "datasets" / "tiny" / "flow.json").read_text())
    late = [{**v, "startTime": v["startTime"] + 2, "endTime": v["endTime"] + 2}
            for i, v in enumerate(flow) if i % 4 != 3]
    (folder / "late" / "flow.json").write_text(json.dumps(late))
    shutil.copytree(REPO / "examples" / "sumo-grid2x2", folder / "grid")
    (folder / "tasks.yaml").write_text(TASKS)
    return folder / "tasks.yaml"


def test_generalization_runs_and_renders(task_file: Path, tmp_path: Path) -> None:
    results, out = tmp_path / "results", tmp_path / "report"
    r = cli("--tasks-file", str(task_file), "run", "--profile", "smoke",
            "--tasks", "tiny/generalization-*", "--methods", *METHODS,
            "--results", str(results), "--jobs", "2", timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"{2 * len(METHODS)} finished, 0 cached, 0 failed" in r.stdout, r.stdout
    for test, task in (("tiny-late", "late"), ("grid", "grid")):
        for method in METHODS:
            run = results / "smoke" / f"tiny__generalization-{task}-v1" / method / "rep0"
            man = json.loads((run / "manifest.json").read_text())
            assert man["status"] == "finished", man.get("error")
            assert man["test_dataset"] == test
            assert set(man["seeds"]) == {"demo", "train", "eval", "test_demo"}
            # The metrics compare with the test dataset's demonstrations; the method fitted
            # on tiny's.
            assert Path(man["demonstrations"]["source"]).name.startswith(f"{test}-idm-")
            assert Path(man["training_demonstrations"]["source"]).name.startswith("tiny-idm-")
            assert man["scenario"]["vehicles"] == 80  # the training scenario's
            m = man["metrics"]
            for name in ("rmse_position", "rmse_speed", "realism_score", "collisions"):
                assert name in m and m[name] is not None, (method, name)
            if method == "Expert":  # the expert re-run on the test network: the noise floor
                assert m["rmse_position"] == 0.0 and m["realism_score"] == 0.0
            if method in ("IDM-obs", "BC"):  # speed policies: one-step error on test states
                assert m["onestep_mae"] is not None
            stored = pd.read_parquet(run / "metrics.parquet")
            assert {"rmse_position", "realism_score"} <= set(stored["metric"])
    r = cli("--tasks-file", str(task_file), "report", "--profile", "smoke",
            "--results", str(results), "--out", str(out), timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    tex = (out / "generalization.tex").read_text()
    assert r"tiny $\rightarrow$ tiny-late" in tex and r"tiny $\rightarrow$ grid" in tex
    assert all(m in tex for m in METHODS)
    html = (out / "index.html").read_text()
    assert 'id="summary-generalization-ceiling"' in html and "tiny → grid" in html
