"""The sweep's live status sees each running run's own progress (issue #23, item 5).

A worker notes its stage, and in fit the fraction its method reports through
``ctx.progress``, beside the run folder (``.repK.progress``); the sweep's ``on_tick`` reads
the notes of the running runs, and the note is gone once the run is recorded. On the toy
simulation (no SUMO), with a plugin that waits for the sweep's acknowledgement.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from helpers import TOY_TASKS, copy_plugins

from benchmark.plugins import discover
from benchmark.run.plan import plan
from benchmark.run.store import progress_path, read_progress
from benchmark.run.sweep import sweep
from benchmark.tasks import load_tasks

STAGES = {"setup", "scenario", "demonstrations", "fit", "save", "evaluate", "store"}


def test_running_runs_progress_reaches_the_sweep_and_is_cleared(tmp_path: Path) -> None:
    paths = copy_plugins(tmp_path / "plugins", "progress_probe.py")
    runs, _ = plan(load_tasks(TOY_TASKS), discover(extra=paths), profile="smoke",
                   tasks=["toy/trajectory-v1"], methods=["Test-ProgressProbe"],
                   results=tmp_path / "results")
    (run,) = runs
    run_dir = Path(run.spec.run_dir)
    seen: list[tuple[str, float | None]] = []

    def on_tick(specs: list[Any]) -> None:
        for spec in specs:
            note = read_progress(Path(spec.run_dir))
            if note is not None:
                seen.append(note)
                if note == ("fit", 0.5):  # acknowledge: the plugin stops waiting
                    (run_dir.parent / f".{run_dir.name}.seen").touch()

    res = sweep(runs, jobs=1, on_tick=on_tick, tick=0.05)
    assert res.finished == [run.spec.run_id], res.failed
    assert (run_dir / "artifacts" / "seen.txt").read_text() == "yes"
    assert ("fit", 0.5) in seen  # the bad value before it was ignored, not fatal
    assert {stage for stage, _ in seen} <= STAGES
    assert not progress_path(run_dir).exists()  # cleared once recorded
    assert read_progress(run_dir) is None
