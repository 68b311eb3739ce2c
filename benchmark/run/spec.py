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
        command: The command that reruns exactly this run (its repetition, task file,
            results folder and plugins, with ``--force``).
        sweep_command: The command line of the sweep that planned it ("" if not from the
            command line).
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
    sweep_command: str = ""

    @property
    def run_id(self) -> str:
        """Stable, readable id: ``profile/task/method/repK``."""
        return f"{self.profile}/{self.task_id}/{self.method}/rep{self.rep}"


@dataclass
class PlannedRun:
    """A grid cell with its cache state."""

    spec: RunSpec
    #: "cached", "todo", "retry" (previous attempt failed), "stale" (config changed) or
    #: "damaged" (its stored files do not check out: benchmark.run.store.check_run).
    state: str


@dataclass
class SkippedCell:
    """A grid cell that is not run, with the reason."""

    task_id: str
    method: str
    reason: str


def slug(text: str) -> str:
    """File-system-safe folder name for a task id or method name; injective.

    Letters, digits and ``-`` stay as they are (every task id and built-in method name is
    made of them, so their folders read as the names), ``/`` becomes ``__``, and any other
    character becomes ``_<hex code point>_`` (``My Method`` -> ``My_20_Method``,
    ``My_Method`` -> ``My_5f_Method``, ``..`` -> ``_2e__2e_``). Decoding is unambiguous, so
    two names never share a folder, and a slug never starts with a dot (no hidden folder)
    and is never ``.`` or ``..``.
    """
    out = []
    for c in text:
        if c.isascii() and (c.isalnum() or c == "-"):
            out.append(c)
        elif c == "/":
            out.append("__")
        else:
            out.append(f"_{ord(c):x}_")
    return "".join(out)


def run_dir_for(root: Path, profile: str, task_id: str, method: str, rep: int) -> Path:
    """Folder of one run in the results store."""
    return root / profile / slug(task_id) / slug(method) / f"rep{rep}"
