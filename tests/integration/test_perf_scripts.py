"""The speed benchmarks of `nox -s perf` run (scripts/bench_env_step.py, bench_learner.py):
on the tiny scenario with a few steps, each prints and saves its ratios. They are not timed
here (speed is measured by the scripts themselves, never asserted by a test); the test keeps
them from breaking silently, as bench_learner once did after the house redesign."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from types import ModuleType

import pytest
from helpers import REPO

pytestmark = pytest.mark.sumo


def _script(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"_{name}", REPO / "scripts" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_env_step_benchmark_reports_both_controls(tmp_path: Path, capsys) -> None:
    out = tmp_path / "env_step.json"
    assert _script("bench_env_step").main(["--dataset", "tiny", "--horizon", "60",
                                           "--repeats", "1", "--json", str(out)]) == 0
    figures = json.loads(out.read_text())
    assert set(figures) == {"direct", "ceiling"}
    for f in figures.values():
        assert f["ratio_per_step"] > 0 and f["ratio_per_vehicle_step"] > 0
    assert "ratio controlled/uncontrolled" in capsys.readouterr().out


@pytest.mark.parametrize("features", ["kinematic", "all"])
def test_learner_benchmark_reports_its_ratio(tmp_path: Path, capsys, features: str) -> None:
    out = tmp_path / "learner.json"
    assert _script("bench_learner").main(["--dataset", "tiny", "--steps", "60", "--warmup",
                                          "10", "--horizon", "120", "--features", features,
                                          "--json", str(out)]) == 0
    figures = json.loads(out.read_text())
    assert figures["features"] == features and figures["ratio"] > 0
    assert figures["train_transitions"] > 0 and figures["floor_transitions"] > 0
    assert "ratio training / environment" in capsys.readouterr().out
