"""Process bookkeeping from /proc: peak and current memory of a worker and of the processes it
started, sampled during a run for its manifest (Linux; elsewhere the kernel's rusage)."""

from __future__ import annotations

import os
import resource
import sys
import threading
from pathlib import Path


def peak_rss_mb(pid: int | str = "self") -> float | None:
    """Peak resident memory (MiB) of a live process, from ``/proc/<pid>/status`` (VmHWM).

    VmHWM belongs to the process's current address space, so it is right for a worker
    started with fork+exec (``spawn``); ``getrusage(RUSAGE_SELF).ru_maxrss`` is not, because
    Linux carries the parent's peak over the exec into the child's ``ru_maxrss`` (a worker
    spawned by a 2 GB runner reports at least 2 GB).

    Returns:
        MiB, or None where /proc is unavailable (not Linux) or the process is gone.
    """
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        return None
    return None


def _rusage_mb(who: int) -> float:
    """``ru_maxrss`` in MiB (kilobytes on Linux, bytes on macOS)."""
    raw = resource.getrusage(who).ru_maxrss
    return raw / (1024.0 * 1024.0) if sys.platform == "darwin" else raw / 1024.0


def descendants(pid: int) -> list[int]:
    """Process ids started by ``pid``, recursively, from /proc (empty where unavailable)."""
    out: list[int] = []
    todo = [pid]
    while todo:
        p = todo.pop()
        try:
            tids = os.listdir(f"/proc/{p}/task")
        except OSError:
            continue
        for tid in tids:
            try:
                with open(f"/proc/{p}/task/{tid}/children") as fh:
                    kids = [int(k) for k in fh.read().split()]
            except (OSError, ValueError):
                continue
            out.extend(kids)
            todo.extend(kids)
    return out


class ChildMemory:
    """Samples the peak memory of the subprocesses a run starts (a method's own pool, SUMO
    tools), every ``interval`` seconds, in a daemon thread.

    ``getrusage(RUSAGE_CHILDREN)`` alone is not enough: a child's ``ru_maxrss`` includes the
    parent's peak at the time it was started (see :func:`peak_rss_mb`), so for a worker that
    starts `git` or a process pool early it reports the worker's own memory. Sampling each
    live child's VmHWM gives its own peak; the rusage figure is still used when it exceeds the
    worker's own peak, because then it can only be a child's (one too short-lived to sample).
    """

    def __init__(self, interval: float = 0.5) -> None:
        self.interval = interval
        self.peak_child_mb = 0.0
        self.peak_total_mb = 0.0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        if Path("/proc/self/task").is_dir():
            self._thread = threading.Thread(target=self._loop, name="learnsim-memory",
                                            daemon=True)
            self._thread.start()

    def _sample(self) -> None:
        me = os.getpid()
        total = _current_rss_mb(me)
        for pid in descendants(me):
            hwm = peak_rss_mb(pid)
            if hwm is not None:
                self.peak_child_mb = max(self.peak_child_mb, hwm)
            total += _current_rss_mb(pid)
        self.peak_total_mb = max(self.peak_total_mb, total)

    def _loop(self) -> None:
        while not self._stop.wait(self.interval):
            try:
                self._sample()
            except Exception:  # never let bookkeeping fail a run
                pass

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)


def _current_rss_mb(pid: int) -> float:
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        pass
    return 0.0


def memory_fields(sampler: ChildMemory) -> dict[str, float | None]:
    """The manifest's memory fields (MiB), measured at the end of a run."""
    own = peak_rss_mb()
    if own is None:  # no /proc: the kernel's figure (may include the runner's peak)
        own = _rusage_mb(resource.RUSAGE_SELF)
    children = sampler.peak_child_mb
    kernel_children = _rusage_mb(resource.RUSAGE_CHILDREN)
    if kernel_children > own:
        children = max(children, kernel_children)
    return {"max_rss_mb": own, "max_rss_children_mb": children,
            "max_rss_total_mb": max(own, sampler.peak_total_mb)}
