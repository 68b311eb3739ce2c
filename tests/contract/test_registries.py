"""The protocol and expert registries: a protocol or an expert is one new file (here one in
``tests/extensions/``, found through ``LEARNSIM_PROTOCOL_PATH`` / ``LEARNSIM_EXPERT_PATH``)
plus the tasks that use it, and the runner runs it end to end with no other change.

Runs on the toy simulation (no SUMO): part of ``nox -s quick``.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pandas as pd
import pytest
from helpers import TESTS

from benchmark import experts as experts_mod
from benchmark import protocols as protocols_mod
from benchmark.experts import get_expert
from benchmark.metric_registry import get_metric
from benchmark.plugins import discover
from benchmark.protocols import get_protocol, protocol_names
from benchmark.registry import RegistryError
from benchmark.run.plan import plan
from benchmark.run.sweep import sweep
from benchmark.tasks import TaskConfigError, load_tasks

EXT = TESTS / "extensions"

NEW_TASKS = """
  toy/mean-speed-v0:
    control: direct
    dataset: toy
    protocol: mean-speed
    expert: idm
    metrics: {primary: [mean_speed_gap], secondary: [mean_speed]}
    description: "Registry test: a protocol from tests/extensions."

  toy/slow-krauss-v0:
    control: direct
    dataset: toy
    protocol: trajectory
    expert: krauss-slow
    description: "Registry test: an expert from tests/extensions."
"""


@pytest.fixture
def extended(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Iterator[Path]:
    """The two extension files registered, and a tasks file with one task for each."""
    monkeypatch.setenv(protocols_mod.PROTOCOL_PATH_ENV, str(EXT / "mean_speed_protocol.py"))
    monkeypatch.setenv(experts_mod.EXPERT_PATH_ENV, str(EXT / "slow_krauss_expert.py"))
    protocols_mod.reset_registry()
    experts_mod.reset_registry()
    tasks = tmp_path / "tasks.yaml"
    tasks.write_text((TESTS / "toy_tasks.yaml").read_text().rstrip() + "\n" + NEW_TASKS)
    yield tasks
    monkeypatch.delenv(protocols_mod.PROTOCOL_PATH_ENV)
    monkeypatch.delenv(experts_mod.EXPERT_PATH_ENV)
    protocols_mod.reset_registry()
    experts_mod.reset_registry()


def test_builtin_registries() -> None:
    assert protocol_names() == ["trajectory", "reward-recovery", "dynamics-transfer",
                              "generalization"]
    assert {"idm", "idm-hetero", "krauss-sanity", "reward-optimal", "ngsim"} <= set(
        experts_mod.expert_names())
    assert get_protocol("dynamics-transfer").uses_transfer_dynamics
    assert get_expert("reward-optimal").kind == get_protocol("reward-recovery").expert_kind
    with pytest.raises(KeyError, match="Did you mean 'trajectory'"):
        get_protocol("trajectroy")


def test_new_protocol_and_expert_run_end_to_end(extended: Path, tmp_path: Path) -> None:
    assert "mean-speed" in protocol_names() and get_expert("krauss-slow").is_sumo_model
    assert get_metric("mean_speed_gap").direction == "min"  # the protocol's own metric
    registry = load_tasks(extended)
    plugins = discover()
    runs, skipped = plan(registry, plugins, profile="smoke",
                         tasks=["toy/mean-speed-v0", "toy/slow-krauss-v0"],
                         methods=["Expert", "Const-Vmax"], results=tmp_path / "results")
    assert not skipped and len(runs) == 4
    res = sweep(runs, jobs=1)
    assert not res.failed, res.failed
    assert len(res.finished) == 4
    for r in runs:
        folder = Path(r.spec.run_dir)
        man = json.loads((folder / "manifest.json").read_text())
        rows = pd.read_parquet(folder / "metrics.parquet")
        metrics = dict(zip(rows["metric"], rows["value"], strict=True))
        if r.spec.task_id == "toy/mean-speed-v0":
            assert set(metrics) == {"mean_speed_gap", "mean_speed"}
            if r.spec.method == "Expert":  # the expert re-run: its own mean speed
                assert metrics["mean_speed_gap"] == pytest.approx(0.0, abs=1e-9)
        else:
            assert man["demonstrations"]["rows"] > 0
            if r.spec.method == "Expert":  # deterministic Krauss: the expert itself
                assert metrics["rmse_position"] == pytest.approx(0.0, abs=1e-9)


def test_task_of_unknown_protocol_is_an_error_until_registered(tmp_path: Path) -> None:
    tasks = tmp_path / "tasks.yaml"
    tasks.write_text((TESTS / "toy_tasks.yaml").read_text().rstrip() + "\n" + NEW_TASKS)
    with pytest.raises(TaskConfigError, match="unknown protocol 'mean-speed'"):
        load_tasks(tasks)


def test_broken_registry_files_name_the_file(monkeypatch: pytest.MonkeyPatch,
                                             tmp_path: Path) -> None:
    bad = tmp_path / "bad_expert.py"
    bad.write_text("from benchmark.experts.base import Expert\n"
                   "EXPERTS = [Expert('odd', kind='sorcery', model='x')]\n")
    monkeypatch.setenv(experts_mod.EXPERT_PATH_ENV, str(bad))
    experts_mod.reset_registry()
    try:
        with pytest.raises(RegistryError, match=r"bad_expert\.py.*unknown kind 'sorcery'"):
            experts_mod.experts()
        monkeypatch.setenv(experts_mod.EXPERT_PATH_ENV, str(tmp_path / "missing.py"))
        experts_mod.reset_registry()
        with pytest.raises(RegistryError, match="missing.py.*not a .py file"):
            experts_mod.experts()
    finally:
        monkeypatch.delenv(experts_mod.EXPERT_PATH_ENV)
        experts_mod.reset_registry()
