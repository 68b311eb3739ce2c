"""A manifest reproduces its run alone (issue #23, item 3): its ``command`` reruns exactly
that run (repetition, task file, results folder, plugins) and gives the same metric rows; it
records the sweep's own command line, the environment that can change numbers, and its
demonstrations by content hash relative to the cache root. Toy simulation, no SUMO."""

from __future__ import annotations

import json
import shlex
from pathlib import Path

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
    assert env["torch_threads"] == 1
    assert "PYTHONHASHSEED" in env["variables"] and env["cpu_count"] >= 1
    assert man["demonstrations"]["source"].startswith("cache:demos/")
    before = (rep1 / "metrics.csv").read_bytes()
    rep0 = (results / "ci" / "toy__trajectory-v1" / "Const-Vmax" / "rep0" / "manifest.json")
    rep0_before = rep0.read_bytes()
    r = cli(*cmd[3:])
    assert r.returncode == 0, r.stderr
    assert "1 runs: 0 cached, 1 to run" in r.stdout and "1 finished" in r.stdout
    assert (rep1 / "metrics.csv").read_bytes() == before  # the same numbers
    assert rep0.read_bytes() == rep0_before  # and no other run touched
