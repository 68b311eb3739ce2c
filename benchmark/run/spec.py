"""What one run is: :class:`RunSpec` (everything a worker needs), its place in the store and
the plan's cells (:class:`PlannedRun`, :class:`SkippedCell`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: Bump when evaluation changes in a way that changes numbers: invalidates every cached run.
EVAL_VERSION = "1"


@dataclass(frozen=True)
class RunSpec:
    """Everything a worker needs to execute one run (picklable).

    Attributes:
        task_id: Task id.
        profile: Profile name.
        method: Method name.
        plugin_source: Plugin file path or ``module:Class``.
        plugin_hash: sha256 of the plugin file.
        rep: Repetition index.
        seeds: ``{"demo", "train", "eval"}`` derived seeds.
        params: Resolved method parameters.
        config_hash: Hash of everything that determines the result.
        run_dir: Final folder of the run.
        tasks_path: The tasks.yaml the task came from.
        wall_time: Budget in seconds (0: unlimited).
        n_workers: Processes the method may use inside the run.
        command: The command that reproduces this run.
    """

    task_id: str
    profile: str
    method: str
    plugin_source: str
    plugin_hash: str
    rep: int
    seeds: dict[str, int]
    params: dict[str, Any]
    config_hash: str
    run_dir: str
    tasks_path: str
    wall_time: float
    n_workers: int
    command: str

    @property
    def run_id(self) -> str:
        """Stable, readable id: ``profile/task/method/repK``."""
        return f"{self.profile}/{self.task_id}/{self.method}/rep{self.rep}"


@dataclass
class PlannedRun:
    """A grid cell with its cache state."""

    spec: RunSpec
    state: str  # "cached", "todo", "retry" (previous attempt failed), "stale" (config changed)


@dataclass
class SkippedCell:
    """A grid cell that is not run, with the reason."""

    task_id: str
    method: str
    reason: str


def slug(text: str) -> str:
    """File-system-safe name for a task id or method name."""
    return "".join(c if c.isalnum() or c in "-._" else "_" for c in text.replace("/", "__"))


def run_dir_for(root: Path, profile: str, task_id: str, method: str, rep: int) -> Path:
    """Folder of one run in the results store."""
    return root / profile / slug(task_id) / slug(method) / f"rep{rep}"
