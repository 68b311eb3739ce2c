"""A manifest reproduces its run alone (issue #23, item 3): its ``command`` reruns exactly
that run (repetition, task file, results folder, plugins) and gives the same metric rows; it
records the sweep's own command line, the environment that can change numbers, and its
demonstrations by content hash relative to the cache root. Toy simulation, no SUMO."""

from __future__ import annotations

import json
import shlex
from pathlib import Path

import pytest
from helpers import TOY_TASKS, cli

TASK = "toy/trajectory-v1"


def test_the_manifest_command_reruns_exactly_that_run(tmp_path: Path) -> None:
    results = tmp_path / "results"
    r = cli("--tasks-file", str(TOY_TASKS), "run", "--profile", "ci", "--tasks", TASK,
            "--methods", "Const-Vmax", "--results", str(results))
    assert r.returncode == 0, r.stderr
    rep1 = results / "ci" / "toy__trajectory-v1" / "Const-Vmax" / "rep1"
    man = json.loads((rep1 / "manifest.json").read_text())
    cmd = shlex.split(man["command"])
    assert cmd[:5] == ["python", "-m", "benchmark", "--tasks-file", str(TOY_TASKS)]
    for flag, value in (("--rep", "1"), ("--results", str(results)), ("--tasks", TASK),
                        ("--methods", "Const-Vmax"), ("--profile", "ci")):
        assert cmd[cmd.index(flag) + 1] == value, (flag, cmd)
    assert "--force" in cmd
    assert man["sweep_command"].startswith("python -m benchmark --tasks-file ")
    env = man["environment"]
    # Const-Vmax never imports torch, so neither does its worker (tests/unit/test_worker_startup
    # checks that a run importing it is seeded and pinned to one thread).
    assert env["torch_threads"] is None
    assert "PYTHONHASHSEED" in env["variables"] and env["cpu_count"] >= 1
    # What the run cost: CPU seconds (the estimate's basis) and the load it ran under.
    assert 0 < man["cpu_time"] and len(man["load_average"]) == 2
    assert man["demonstrations"]["source"].startswith("cache:demos/")
    before = (rep1 / "metrics.csv").read_bytes()
    rep0 = (results / "ci" / "toy__trajectory-v1" / "Const-Vmax" / "rep0" / "manifest.json")
    rep0_before = rep0.read_bytes()
    r = cli(*cmd[3:])
    assert r.returncode == 0, r.stderr
    assert "1 runs: 0 cached, 1 to run" in r.stdout and "1 finished" in r.stdout
    assert (rep1 / "metrics.csv").read_bytes() == before  # the same numbers
    assert rep0.read_bytes() == rep0_before  # and no other run touched


@pytest.mark.sumo
def test_demos_verify_reproduces_a_committed_paper_run() -> None:
    """The hz3 trajectory-v1 paper runs in results/ record their demonstrations' sha256;
    recording them afresh (3,600 s of the IDM expert, about 15 s) gives the same bytes."""
    r = cli("demos", "hz3/trajectory-v1", "--profile", "paper", "--verify", timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    assert ("hz3/trajectory-v1: verified: 95339 rows recorded afresh match the sha256 "
            "faf63697741fa102cafad42f1b06183342c771f2a2f6fce1cfafbc8fd0476054") in r.stdout


def test_demos_verify_says_when_a_recording_differs(tmp_path: Path) -> None:
    """A manifest whose recorded sha256 differs from a fresh recording is a mismatch (exit 1)."""
    results = tmp_path / "results"
    r = cli("--tasks-file", str(TOY_TASKS), "run", "--profile", "smoke", "--tasks", TASK,
            "--methods", "Const-Vmax", "--results", str(results))
    assert r.returncode == 0, r.stderr
    verify = ["--tasks-file", str(TOY_TASKS), "demos", TASK, "--profile", "smoke", "--verify",
              "--results", str(results)]
    r = cli(*verify)
    assert r.returncode == 0 and f"{TASK}: verified: " in r.stdout, r.stdout + r.stderr
    man_path = results / "smoke" / "toy__trajectory-v1" / "Const-Vmax" / "rep0" / "manifest.json"
    man = json.loads(man_path.read_text())
    man["demonstrations"]["sha256"] = "0" * 64
    man_path.write_text(json.dumps(man))
    r = cli(*verify)
    assert r.returncode == 1 and f"{TASK}: MISMATCH: recorded afresh " in r.stdout
    assert "0" * 64 in r.stdout
