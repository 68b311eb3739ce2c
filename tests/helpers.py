"""Helpers shared by the test tiers (``tests/unit``, ``tests/contract``, ``tests/integration``):
where things are, strict readers of what the runner stores, copies of plugins and tasks
files, the CLI as a subprocess, and a closing simulation context.

Imported as ``helpers`` (``pythonpath = ["tests"]`` in pyproject.toml). Nothing here imports
SUMO at module level, so the SUMO-free tiers can use every helper but :func:`sim`.
"""

from __future__ import annotations

import contextlib
import json
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pandas as pd

from benchmark.run.store import iter_manifests
from benchmark.tasks import DEFAULT_TASKS_PATH

#: The tests folder (shared data: plugins_for_tests, extensions, golden, reference, toy tasks).
TESTS = Path(__file__).resolve().parent
#: The repository root.
REPO = TESTS.parent
#: Method plugins written for the tests (crashes, hangs, bad actions ...).
TEST_PLUGINS = TESTS / "plugins_for_tests"
#: Tasks of the toy simulation (no SUMO).
TOY_TASKS = TESTS / "toy_tasks.yaml"


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not valid JSON")


def strict_json(path: Path) -> Any:
    """Parse a JSON file strictly (no NaN/Infinity literals, which RFC 8259 forbids)."""
    return json.loads(path.read_text(), parse_constant=_no_constant)


def run_folders(results: Path) -> list[Path]:
    """Final (non-hidden) run folders below results/<profile>/<task>/<method>/."""
    return sorted(p for p in results.glob("*/*/*/*") if p.is_dir() and not p.name.startswith("."))


def leftovers(results: Path) -> list[Path]:
    """Temporary or replaced run folders an interrupted runner left behind."""
    return [p for p in results.rglob("*") if ".tmp-" in p.name or ".old-" in p.name]


def metric_frames(results: Path) -> dict[str, pd.DataFrame]:
    """run_id -> metric rows of every finished run (sorted by metric)."""
    out = {}
    for folder, man in iter_manifests(results):
        if man["status"] == "finished":
            df = pd.read_parquet(folder / "metrics.parquet")
            out[man["run_id"]] = df.sort_values("metric").reset_index(drop=True)
    return out


def file_bytes(root: Path) -> dict[str, bytes]:
    """Every file below ``root``: POSIX relative path -> bytes."""
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def copy_plugins(folder: Path, *names: str) -> list[str]:
    """Copy test plugins into ``folder``; return their paths (``--plugin`` arguments)."""
    folder.mkdir(parents=True, exist_ok=True)
    return [str(shutil.copy(TEST_PLUGINS / n, folder / n)) for n in names]


def tasks_copy(folder: Path, wall_time: float | None = None) -> Path:
    """A copy of tasks.yaml; with ``wall_time``, tiny/krauss-sanity-v0's smoke budget is it."""
    text = DEFAULT_TASKS_PATH.read_text()
    if wall_time is not None:
        old = ("  tiny/krauss-sanity-v0:\n    control: direct\n    dataset: tiny\n"
               "    protocol: trajectory\n"
               "    expert: krauss-sanity\n")
        assert text.count(old) == 1, "tasks.yaml layout drifted; update this test"
        head, tail = text.split(old)
        smoke = "      smoke: {horizon: 30, sim_steps: 150}\n"
        assert tail.count(smoke) >= 1
        tail = tail.replace(smoke, f"      smoke: {{horizon: 30, sim_steps: 150, wall_time: {wall_time}}}\n", 1)
        text = head + old + tail
    path = folder / "tasks.yaml"
    folder.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def calibrated_wall_time(results: Path, floor: float, *, factor: float = 2.0) -> int:
    """A wall-time cap measured on this machine as busy as it is now: ``factor`` times what a
    whole Expert run of tiny/krauss-sanity-v0 at ``smoke`` takes here (worker start, imports,
    setup, the episode, store), and at least ``floor`` s.

    Tests whose runs must reach ``fit`` (or finish) before a deliberately small cap use it
    instead of a fixed number: on a loaded machine a fixed 5-12 s let setup overrun the cap,
    and the run timed out before the mechanism under test was reached.
    """
    import math

    from benchmark.plugins import discover  # the SUMO tiers only; keeps this module light
    from benchmark.run.plan import plan
    from benchmark.run.store import read_manifest
    from benchmark.run.sweep import sweep
    from benchmark.tasks import load_tasks

    runs, _ = plan(load_tasks(), discover(), profile="smoke", tasks=["tiny/krauss-sanity-v0"],
                   methods=["Expert"], results=results)
    res = sweep(runs, jobs=1)
    assert res.finished == [runs[0].spec.run_id], res.failed
    wall = float(read_manifest(Path(runs[0].spec.run_dir))["wall_time"])
    return max(math.ceil(floor), math.ceil(factor * wall))


def cli(*args: str, cwd: Path = REPO, env: dict[str, str] | None = None,
        timeout: float = 300) -> subprocess.CompletedProcess[str]:
    """``python -m benchmark ARGS`` as a subprocess (from the repository root by default)."""
    return subprocess.run([sys.executable, "-m", "benchmark", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


@contextlib.contextmanager
def sim(scenario: Any, **kwargs: Any) -> Iterator[Any]:
    """A SUMO :class:`~benchmark.env.core.TrafficSim`, closed on exit (one per process)."""
    from benchmark.env.core import TrafficSim  # SUMO tiers only; keeps this module SUMO-free

    s = TrafficSim(scenario, **kwargs)
    try:
        yield s
    finally:
        s.close()
