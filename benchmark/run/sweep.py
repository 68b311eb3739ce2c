"""The sweep: execute every non-cached run of a plan on a backend, seed by seed, each under its
lock, after building each task's shared data once; every outcome is recorded and the sweep
goes on."""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchmark.run.backends import Backend, LocalBackend, exit_with_parent
from benchmark.run.spec import PlannedRun, RunSpec
from benchmark.run.store import lock_path, manifest_bytes, read_manifest, record_crash, take_lock
from benchmark.run.worker import prepare_task


@dataclass
class SweepResult:
    """What a sweep did.

    Attributes:
        finished: Runs this sweep executed and finished.
        cached: Runs already finished (skipped).
        failed: ``(run_id, error)`` of runs that failed or timed out (also those another
            runner failed while this one waited for it).
        locked: Runs another runner held, left alone (only with ``wait_locked=False``).
        by_other: Runs another runner finished while this one waited for them.
    """

    finished: list[str] = field(default_factory=list)
    cached: list[str] = field(default_factory=list)
    failed: list[tuple[str, str]] = field(default_factory=list)
    locked: list[str] = field(default_factory=list)
    by_other: list[str] = field(default_factory=list)


def prepare_tasks(specs: list[RunSpec], *, jobs: int = 1,
                  on_event: Callable[..., None] | None = None) -> dict[str, str]:
    """Prepare every distinct (task, profile, demonstration seed) of ``specs`` in parallel
    worker processes (one simulation per process). Returns task id -> error ("" if fine)."""
    keys = sorted({(s.tasks_path, s.task_id, s.profile, s.seeds["demo"]) for s in specs})
    out: dict[str, str] = {}
    if not keys:
        return out
    ctx = mp.get_context("spawn")
    # Prepare workers die with the runner, as run workers do: one left behind would go on
    # writing a task's cache after the runner was killed.
    with cf.ProcessPoolExecutor(max_workers=min(jobs, len(keys)), mp_context=ctx,
                                max_tasks_per_child=1, initializer=exit_with_parent,
                                initargs=(os.getpid(),)) as pool:
        futs = {pool.submit(prepare_task, *k): k for k in keys}
        for fut in cf.as_completed(futs):
            k = futs[fut]
            try:
                out[k[1]] = fut.result()
            except BaseException as exc:  # a dead worker: the runs will say more
                out[k[1]] = f"{type(exc).__name__}: {exc}"
    return out


def sweep(planned: list[PlannedRun], *, jobs: int = 1, force: bool = False,
          on_event: Callable[[str, PlannedRun, dict[str, Any] | None], None] | None = None,
          backend: Backend | None = None, wait_locked: bool = True, poll: float = 0.5,
          prepare: bool = True) -> SweepResult:
    """Execute every non-cached run of a plan on a backend (a local process pool by default).

    Runs start seed by seed: repetition 0 of every cell before any repetition 1, so a sweep
    that is stopped early leaves complete single-seed tables.

    Each run's lock is taken just before it starts, so several runners on one results folder
    share the work instead of racing for it. A run another runner holds is put aside and
    tried again whenever a slot is free; with ``wait_locked`` the sweep ends only when it
    got each of them: finished or failed by the other runner meanwhile (then taken as is,
    never executed twice), or released without a result (that runner died: then this sweep
    runs it).

    Args:
        planned: The plan.
        jobs: Worker processes of the default local backend (ignored with ``backend``).
        force: Re-run cached runs too.
        on_event: Callback ``(event, run, manifest)``, events: "cached", "locked" (another
            runner holds it), "start", "done" (with the manifest), "other" (another runner
            completed it while this sweep waited; with its manifest).
        backend: Where runs execute (default: ``LocalBackend(jobs)``, closed at the end; a
            given backend is left open for the caller).
        wait_locked: Wait for runs other runners hold (False: report them as ``locked``).
        poll: Seconds between attempts at locked runs.
        prepare: First build each task's data (scenario, demonstrations, a learned expert) once,
            in worker processes, so that no run spends its wall-time budget on shared data and
            no two runs build the same data at once.
    """
    if jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {jobs}")
    emit = on_event or (lambda e, r, m: None)
    out = SweepResult()
    queue: deque[PlannedRun] = deque()
    for pr in planned:
        if pr.state == "cached" and not force:
            out.cached.append(pr.spec.run_id)
            emit("cached", pr, None)
        else:
            queue.append(pr)
    if not queue:
        return out
    # Seed by seed: every cell's repetition 0 before any repetition 1 (stable, so the plan's
    # task and method order holds within a repetition). A sweep stopped early, or still
    # running, then has complete single-seed tables instead of some cells with every seed
    # and others with none.
    queue = deque(sorted(queue, key=lambda pr: pr.spec.rep))
    if prepare:
        prepare_tasks([pr.spec for pr in queue], jobs=jobs, on_event=on_event)
    own = backend is None
    if backend is None:
        backend = LocalBackend(jobs)
    running: dict[str, tuple[PlannedRun, Any]] = {}
    # Runs another runner holds: run id -> (run, its manifest's bytes when first seen locked).
    waiting: dict[str, tuple[PlannedRun, bytes | None]] = {}
    retry_at = 0.0

    def start(pr: PlannedRun) -> None:
        rid, rdir = pr.spec.run_id, Path(pr.spec.run_dir)
        try:
            lock = take_lock(rdir)
        except OSError as exc:  # e.g. a read-only or full results folder: say so, go on
            error = (f"cannot create the run's lock file {lock_path(rdir)}: "
                     f"{type(exc).__name__}: {exc}")
            out.failed.append((rid, error))
            emit("done", pr, {"status": "failed", "error": error, "stored": False})
            return
        if lock is None:
            if rid not in waiting:
                waiting[rid] = (pr, manifest_bytes(rdir))
                emit("locked", pr, None)
            return
        seen = waiting.pop(rid, None)
        man = read_manifest(rdir) or {}  # {}: no readable manifest
        same = bool(man) and man.get("config_hash") == pr.spec.config_hash
        if seen is not None and same and manifest_bytes(rdir) != seen[1]:
            # The other runner completed it while we waited: take its outcome as it is.
            lock.close()
            if man.get("status") == "finished":
                out.by_other.append(rid)
            else:
                out.failed.append((rid, f"{man.get('error', '')} (in another runner)"))
            emit("other", pr, man)
            return
        if not force and same and man.get("status") == "finished":
            lock.close()
            out.cached.append(rid)
            emit("cached", pr, None)
            return
        emit("start", pr, None)
        try:
            backend.submit(pr.spec)
        except Exception as exc:  # e.g. the Ray cluster went away: record, go on
            man = record_crash(pr.spec, f"could not start the run on the {backend.name} "
                                        f"backend: {type(exc).__name__}: {exc}")
            lock.close()
            out.failed.append((rid, str(man.get("error", ""))))
            emit("done", pr, man)
            return
        running[rid] = (pr, lock)

    try:
        while queue or waiting or running:
            while queue and len(running) < backend.slots:
                start(queue.popleft())
            if waiting and not queue:
                if not wait_locked:
                    out.locked.extend(waiting)
                    waiting.clear()
                elif len(running) < backend.slots and time.monotonic() >= retry_at:
                    queue.extend(pr for pr, _ in list(waiting.values()))
                    retry_at = time.monotonic() + poll
                    continue
            if not running:
                if waiting:
                    time.sleep(max(0.0, retry_at - time.monotonic()))
                continue
            for o in backend.wait(timeout=poll if waiting else None):
                pr, lock = running.pop(o.spec.run_id)
                try:
                    man = o.manifest
                    if man is None:
                        man = record_crash(o.spec, o.reason, status=o.status,
                                           wall_time=o.wall_time, max_rss_mb=o.max_rss_mb)
                finally:
                    lock.close()
                if man.get("status") == "finished":
                    out.finished.append(pr.spec.run_id)
                else:
                    out.failed.append((pr.spec.run_id, str(man.get("error", ""))))
                emit("done", pr, man)
    finally:
        if own:
            backend.close()
        elif running:  # interrupted: stop our runs on the caller's backend
            backend.abort()
        for _, lock in running.values():
            lock.close()
    return out
