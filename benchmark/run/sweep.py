"""The sweep: execute every non-cached run of a plan on a backend, seed by seed, each under its
lock, after building each task's shared data once; every outcome is recorded and the sweep
goes on."""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import platform
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchmark.run.backends import Backend, LocalBackend, exit_with_parent
from benchmark.run.spec import PlannedRun, RunSpec
from benchmark.run.store import (
    clear_progress,
    intact_finished,
    lock_holder,
    lock_path,
    manifest_bytes,
    read_manifest,
    record_crash,
    take_lock,
)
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
        not_started: Runs of ``failed`` that never reached a worker (their lock file could
            not be created, the backend refused them, or a lock was never released).
    """

    finished: list[str] = field(default_factory=list)
    cached: list[str] = field(default_factory=list)
    failed: list[tuple[str, str]] = field(default_factory=list)
    locked: list[str] = field(default_factory=list)
    by_other: list[str] = field(default_factory=list)
    not_started: list[str] = field(default_factory=list)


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


#: Seconds a run's lock may be held by a runner that is stopped (SIGSTOP, ^Z) before this
#: sweep gives up on it (a short ^Z and ``fg`` is not worth failing a run over).
STOPPED_HOLDER_TIMEOUT = 60.0


def holder_pid(run_dir: Path) -> int | None:
    """The pid in a run's lock note, if the holder is on this host."""
    note = lock_holder(run_dir).split()
    if len(note) >= 4 and note[0] == "pid" and note[1].isdigit() and note[3] == platform.node():
        return int(note[1])
    return None


def is_stopped(pid: int) -> bool:
    """True if process ``pid`` is stopped (state T in /proc; False where unknown)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            stat = fh.read()
    except OSError:
        return False
    return stat.rsplit(")", 1)[-1].split()[:1] in (["T"], ["t"])


def lock_timeout_for(spec: RunSpec) -> float | None:
    """Seconds to wait for a run another runner holds before giving up on it: twice the
    run's wall-time cap plus ten minutes (its holder cannot legitimately need longer), or
    None (wait for ever) for a run without a cap."""
    return None if spec.wall_time <= 0 else 2.0 * spec.wall_time + 600.0


def sweep(planned: list[PlannedRun], *, jobs: int = 1, force: bool = False,
          on_event: Callable[[str, PlannedRun, dict[str, Any] | None], None] | None = None,
          backend: Backend | None = None, wait_locked: bool = True, poll: float = 0.5,
          prepare: bool = True, stopped_timeout: float = STOPPED_HOLDER_TIMEOUT,
          on_tick: Callable[[list[RunSpec]], None] | None = None,
          tick: float = 1.0) -> SweepResult:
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
        stopped_timeout: Seconds to wait on a lock whose holder (on this host) is stopped
            before failing that run with a message; any held lock is given up after
            :func:`lock_timeout_for`.
        on_tick: Called about every ``tick`` seconds while runs are executing, with the
            specs of the running ones (the live status line reads their progress notes,
            :func:`benchmark.run.store.read_progress`).
        tick: Seconds between two ``on_tick`` calls.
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
    # Since when each waiting run has been locked, and since when its holder is stopped.
    locked_since: dict[str, float] = {}
    stopped_since: dict[str, float] = {}
    retry_at = 0.0

    def give_up(pr: PlannedRun, why: str) -> None:
        rid = pr.spec.run_id
        waiting.pop(rid, None)
        out.failed.append((rid, why))
        out.not_started.append(rid)
        emit("done", pr, {"status": "failed", "error": why, "stored": False})

    def still_locked(pr: PlannedRun) -> None:
        """Bookkeeping for a run another runner holds: wait, or give up on it."""
        rid, rdir = pr.spec.run_id, Path(pr.spec.run_dir)
        now = time.monotonic()
        since = locked_since.setdefault(rid, now)
        pid = holder_pid(rdir)
        if pid is not None and is_stopped(pid):
            first = stopped_since.setdefault(rid, now)
            if now - first >= stopped_timeout:
                give_up(pr, f"locked by pid {pid} ({lock_holder(rdir)}), which has been "
                            f"stopped for {now - first:.0f} s: resume it (kill -CONT {pid}) "
                            f"or end it (kill {pid}), then run this command again")
                return
        else:
            stopped_since.pop(rid, None)
        limit = lock_timeout_for(pr.spec)
        if limit is not None and now - since >= limit:
            give_up(pr, f"locked by another runner ({lock_holder(rdir)}) for {now - since:.0f} "
                        f"s, longer than the run may take ({limit:.0f} s); if that runner is "
                        "hung, end it, then run this command again")

    def start(pr: PlannedRun) -> None:
        rid, rdir = pr.spec.run_id, Path(pr.spec.run_dir)
        try:
            lock = take_lock(rdir)
        except OSError as exc:  # e.g. a read-only or full results folder: say so, go on
            error = (f"cannot create the run's lock file {lock_path(rdir)}: "
                     f"{type(exc).__name__}: {exc}")
            out.failed.append((rid, error))
            out.not_started.append(rid)
            emit("done", pr, {"status": "failed", "error": error, "stored": False})
            return
        if lock is None:
            # Finished by its holder, who has not let go of the lock yet (still recording
            # it, or stopped right after): that is the result, no need to wait for the lock.
            done = None if force else intact_finished(rdir, pr.spec.config_hash)
            if done is not None:
                waiting.pop(rid, None)
                out.by_other.append(rid)
                emit("other", pr, done)
                return
            if rid not in waiting:
                waiting[rid] = (pr, manifest_bytes(rdir))
                emit("locked", pr, None)
            still_locked(pr)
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
        if not force and intact_finished(rdir, pr.spec.config_hash) is not None:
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
            out.not_started.append(rid)
            emit("done", pr, man)
            return
        running[rid] = (pr, lock)

    ticked_at = time.monotonic()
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
            timeout = poll if waiting else None
            if on_tick is not None:
                timeout = tick if timeout is None else min(timeout, tick)
            outcomes = backend.wait(timeout=timeout)
            if on_tick is not None and time.monotonic() >= ticked_at + tick:
                ticked_at = time.monotonic()
                on_tick([pr.spec for pr, _ in running.values()
                         if pr.spec.run_id not in {o.spec.run_id for o in outcomes}])
            for o in outcomes:
                pr, lock = running.pop(o.spec.run_id)
                # A worker that was killed or died leaves its progress note behind.
                clear_progress(Path(o.spec.run_dir))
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
