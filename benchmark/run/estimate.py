"""What a sweep will cost before it runs: a wall-time estimate per planned run, fitted from
the manifests of runs already stored (``run --dry-run`` prints it).

The model is the simplest one the stored manifests support, stated so a reader can check it:
a run's wall time is proportional to the simulation it drives: the profile's training budget
``sim_steps`` times the traffic load of the task's dataset (vehicles departing per simulated
second within the horizon, read from the dataset's flow file), plus the evaluation horizon's
steps times the load of the dataset evaluated on (``test_dataset`` where a task has one). For each planned run the estimate is, by the first basis that exists:

1. ``measured`` -- the median wall time of stored runs of the same method, task and profile;
2. ``scaled`` -- the median over stored runs of the same method (same protocol and profile
   first, then same profile, then any) of their wall time times the ratio of the two runs'
   steps x load;
3. ``no basis`` -- the method has never run here: nothing is guessed.

A stored run's cost is its CPU time (``cpu_time`` in the manifest: the worker's threads,
libsumo's included, and its children) where it is recorded, else its wall time (manifests
from before ``cpu_time``). CPU time is what the run needed whatever else the machine was
doing, so a basis measured beside other work does not inflate the estimate; the estimate
is then the wall time on an idle machine (a run is single-threaded: torch uses one thread).
Besides the stored manifests, the cost files committed with the regression reference
(``tests/reference/ci_costs.csv``, written by ``python -m benchmark.regression --update``
from the same runs as the reference values) are a basis: a fresh clone has no ``ci`` runs,
and scaling ``paper`` runs down to ``ci`` misses the fixed costs (a 100-epoch BC fit, a
SUMO start, the demonstrations) that dominate a short run, by about 5x (NOTES.md).
Stored runs of any code version count (a stale run cost what it cost); failed runs do not
(a failure ends early), timed-out ones do (they cost their cap, a wall time). The
estimate's error against a real sweep is recorded in NOTES.md.
"""

from __future__ import annotations

import functools
import json
import statistics
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmark.run.store import read_manifest


@dataclass(frozen=True)
class Estimate:
    """The predicted wall time of one planned run.

    Attributes:
        seconds: Predicted wall time (s), or None without a basis.
        basis: ``measured``, ``scaled`` or ``no basis``, with the runs it rests on.
    """

    seconds: float | None
    basis: str


@dataclass(frozen=True)
class _Past:
    task_id: str
    protocol: str
    method: str
    profile: str
    wall_time: float
    work: float  # steps x load of that run


@functools.cache
def departures(dataset: str, horizon: float) -> int:
    """Vehicles of a dataset's flow that depart within ``horizon`` seconds (0 if unknown: the
    toy, a native SUMO scenario's routes)."""
    from benchmark.datasets import find_dataset

    spec = find_dataset(dataset)
    if spec is None or spec.simulator != "sumo" or spec.format != "cityflow":
        return 0
    try:
        flows = json.loads(spec.flow_path.read_text())
    except (OSError, ValueError):
        return 0
    n = 0
    for f in flows:
        start, end = float(f.get("startTime", 0)), float(f.get("endTime", 0))
        step = max(float(f.get("interval", 1.0)), 1e-9)
        if start > horizon:
            continue
        n += int((min(end, horizon) - start) // step) + 1
    return n


@functools.cache
def last_departure(dataset: str) -> float | None:
    """When the last vehicle of a dataset's flow departs (s), or None if unknown."""
    from benchmark.datasets import find_dataset

    spec = find_dataset(dataset)
    if spec is None or spec.simulator != "sumo" or spec.format != "cityflow":
        return None
    try:
        flows = json.loads(spec.flow_path.read_text())
    except (OSError, ValueError):
        return None
    ends = [max(float(f.get("startTime", 0)), float(f.get("endTime", 0))) for f in flows]
    return max(ends) if ends else None


def work(task: Any, profile: str) -> float:
    """Simulator steps x load of a run of ``task`` at ``profile`` (0 if the load is
    unknown, e.g. the toy simulation or a recorded NGSIM flow)."""
    prof = task.profile(profile)
    horizon = float(prof.horizon)

    def load(dataset: str) -> float:
        return departures(dataset, horizon) / horizon

    # Training simulates the task's dataset; the evaluation drives the test dataset where a
    # task has one (the generalization protocol: trained on hz1, scored on gd's flow).
    test = getattr(task, "test_dataset", None) or task.dataset
    return prof.sim_steps * load(task.dataset) + horizon / task.step_length * load(test)


#: The columns of a cost file (one row per run; ``cpu_time`` may be empty).
COST_COLUMNS = ["run_id", "config_hash", "task_id", "profile", "method", "status",
                "wall_time", "cpu_time"]


def cost_rows(roots: Iterable[Path]) -> list[dict[str, Any]]:
    """One :data:`COST_COLUMNS` row per finished or timed-out run stored under ``roots``
    (what a cost file holds)."""
    rows = []
    for root in roots:
        for man_path in sorted(Path(root).glob("*/*/*/rep*/manifest.json")):
            man = read_manifest(man_path.parent)
            if man and man.get("status") in ("finished", "timeout"):
                rows.append({k: man.get(k) for k in COST_COLUMNS})
    return rows


def _read_cost_file(path: Path) -> list[dict[str, Any]]:
    """The rows of a cost file; a missing or unreadable one gives none (it is only a basis
    for an estimate, never a reason for a sweep not to start)."""
    import csv

    try:
        with open(path, newline="") as f:
            return list(csv.DictReader(f))
    except (OSError, UnicodeDecodeError, csv.Error):
        return []


def _num(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if v == v else None  # NaN: not recorded


def history(roots: Iterable[Path], registry: Any,
            cost_files: Iterable[Path] = ()) -> list[_Past]:
    """Finished and timed-out runs stored under ``roots``, then those listed in
    ``cost_files`` (a run in both counts once), whose task is in ``registry``."""
    rows = cost_rows(roots) + [row for path in cost_files for row in _read_cost_file(Path(path))]
    out: list[_Past] = []
    seen: set[str] = set()
    for row in rows:
        key = f"{row.get('run_id')}:{row.get('config_hash')}"
        wall, cpu = _num(row.get("wall_time")), _num(row.get("cpu_time"))
        if row.get("status") == "finished" and cpu is not None and cpu > 0:
            wall = cpu  # the module docstring: the cost whatever the machine's load
        if key in seen or wall is None or wall <= 0:
            continue
        seen.add(key)
        try:
            task = registry.get(str(row.get("task_id")))
            w = work(task, str(row.get("profile")))
        except Exception:  # a task or profile not in this registry: no basis from it
            continue
        out.append(_Past(task.id, task.protocol, str(row.get("method")),
                         str(row.get("profile")), wall, w))
    return out


def estimate(spec: Any, task: Any, past: list[_Past]) -> Estimate:
    """The estimate of one planned run (see the module docstring)."""
    same = [p.wall_time for p in past if (p.task_id, p.method, p.profile)
            == (spec.task_id, spec.method, spec.profile)]
    if same:
        return Estimate(statistics.median(same), f"measured ({len(same)} run"
                        f"{'s' if len(same) > 1 else ''})")
    target = work(task, spec.profile)
    mine = [p for p in past if p.method == spec.method]
    for tier, pool in (
            ("this protocol and profile", [p for p in mine if p.profile == spec.profile
                                           and p.protocol == task.protocol]),
            ("this profile", [p for p in mine if p.profile == spec.profile]),
            ("any profile", mine)):
        pool = [p for p in pool if p.work > 0]
        if pool and target > 0:
            tasks = sorted({p.task_id for p in pool})
            shown = ", ".join(tasks[:2]) + (" ..." if len(tasks) > 2 else "")
            return Estimate(statistics.median(p.wall_time * target / p.work for p in pool),
                            f"scaled ({len(pool)} runs on {shown}, {tier})")
    return Estimate(None, "no basis")


def fmt_seconds(seconds: float) -> str:
    """``42 s``, ``12 min``, ``3.4 h``."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def summary(estimates: list[Estimate], slots: int) -> str:
    """Totals for the runs still to do: core-hours and hours at ``slots`` runs at once."""
    known = [e.seconds for e in estimates if e.seconds is not None]
    missing = sum(e.seconds is None for e in estimates)
    total = sum(known)
    # Runs are packed greedily onto ``slots`` workers, longest first (a lower bound on
    # the sweep's span is the longest run).
    lanes = [0.0] * max(slots, 1)
    for s in sorted(known, reverse=True):
        lanes[lanes.index(min(lanes))] += s
    span = max(lanes) if known else 0.0
    text = (f"estimated cost of the {len(estimates)} run(s) to do: {total / 3600:.2f} "
            f"core-hours, about {fmt_seconds(span)} at {slots} run(s) at once")
    if missing:
        text += f"; {missing} run(s) have no basis (methods never run here) and are not counted"
    return text


class SweepClock:
    """A sweep's live status: finished / running / failed / left, elapsed, what each running
    run is doing (its stage, and in ``fit`` the fraction its method reports), and an ETA:
    the remaining seconds of the runs not done yet over the slots. A run not started counts
    its estimate; a running one the part of its estimate not yet spent, or, once its method
    has reported at least 2 % of ``fit``, its own pace (time spent over the fraction done),
    which corrects an estimate with no or a poor basis.

    Args:
        estimates: Run id -> estimated seconds (None: no basis) of every run to do.
        slots: Runs at once.
    """

    def __init__(self, estimates: dict[str, float | None], slots: int) -> None:
        import time

        self._time = time.monotonic
        self.estimates = estimates
        self.slots = max(int(slots), 1)
        self.started: dict[str, float] = {}
        self.done: set[str] = set()
        self.failed = 0
        self.t0 = self._time()
        self.notes: dict[str, tuple[str, float | None]] = {}

    def start(self, run_id: str) -> None:
        """A run started."""
        self.started[run_id] = self._time()

    def observe(self, run_id: str, stage: str, fraction: float | None) -> None:
        """A running run's progress note (:func:`benchmark.run.store.read_progress`)."""
        if run_id in self.started:
            self.notes[run_id] = (stage, fraction)

    def finish(self, run_id: str, ok: bool) -> None:
        """A run ended (finished, or failed / timed out)."""
        self.started.pop(run_id, None)
        self.notes.pop(run_id, None)
        self.done.add(run_id)
        self.failed += 0 if ok else 1

    def eta(self) -> float | None:
        """Seconds until the sweep ends, by the estimates (None if no run left has one)."""
        now = self._time()
        left = 0.0
        known = False
        for rid, est in self.estimates.items():
            if rid in self.done:
                continue
            spent = now - self.started[rid] if rid in self.started else 0.0
            stage, frac = self.notes.get(rid, ("", None))
            if stage == "fit" and frac is not None and frac >= 0.02:
                known = True
                left += spent * (1.0 - frac) / frac
            elif est is not None:
                known = True
                left += max(est - spent, 0.0)
        return left / self.slots if known else None

    def line(self) -> str:
        """``3 finished, 1 running, 0 failed, 11 left, 12 min elapsed, ETA ~40 min``."""
        n_left = sum(r not in self.done and r not in self.started for r in self.estimates)
        eta = self.eta()
        # Runs the ETA cannot count: no basis in the stored manifests and no pace yet.
        blind = sum(1 for r, est in self.estimates.items()
                    if r not in self.done and est is None and not self._paced(r))
        return (f"{len(self.done) - self.failed} finished, {len(self.started)} running, "
                f"{self.failed} failed, {n_left} left, "
                f"{fmt_seconds(self._time() - self.t0)} elapsed"
                + ("" if eta is None else f", ETA ~{fmt_seconds(eta)}")
                + ("" if eta is None or not blind else f" (+{blind} without an estimate)")
                + "".join(f"; {self._doing(rid)}" for rid in self.started))

    def _paced(self, run_id: str) -> bool:
        """Whether a running run's own pace counts in the ETA (2 % of its fit reported)."""
        stage, frac = self.notes.get(run_id, ("", None))
        return stage == "fit" and frac is not None and frac >= 0.02

    def _doing(self, run_id: str) -> str:
        """``PS-AIRL hz3/trajectory-v1 rep0: fit 42%`` (run ids are profile/task/method/repK)."""
        parts = run_id.split("/")
        name = f"{parts[-2]} {'/'.join(parts[1:-2])} {parts[-1]}" if len(parts) >= 4 else run_id
        stage, frac = self.notes.get(run_id, ("starting", None))
        return f"{name}: {stage}" + ("" if frac is None else f" {100 * frac:.0f}%")

