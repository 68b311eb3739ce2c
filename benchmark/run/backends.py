"""Where runs execute: a pool of local worker processes, or the tasks of a Ray cluster.

:func:`benchmark.run.sweep.sweep` decides *what* runs (cache, locks, recording); a backend only
decides *where*. Both backends execute the same :func:`benchmark.run.worker.execute` in a fresh
process per run (one simulation per process: libsumo's global state, memory and a crash stay
inside it), so the results store has the same layout and the same numbers either way.

The interface is deliberately small::

    backend.submit(spec)            # start a run (never more than backend.slots at once)
    outcomes = backend.wait(1.0)    # runs that ended, within at most 1 s
    backend.close()                 # stop whatever still runs

A run ends with an :class:`Outcome`: the manifest its worker returned, or, when the worker
died or was killed, no manifest and the reason; the sweep records those through the same
path for both backends (:func:`benchmark.run.store.record_crash`).

Both backends also enforce the wall-time budget from the outside: ``execute`` stops a run
with SIGALRM, but a run stuck in native code (a C extension that blocks signals or never
returns to the interpreter) never sees it, so the backend kills a worker that is still
running ``grace`` seconds after its budget and reports it as a timeout. Locally the budget
counts from the moment the worker process is up; on Ray from submission.
"""

from __future__ import annotations

import abc
import ctypes
import multiprocessing as mp
import multiprocessing.connection as mpc
import os
import signal
import sys
import threading
import time
import traceback
from dataclasses import dataclass
from typing import Any

from benchmark.run.procinfo import descendants, peak_rss_mb
from benchmark.run.spec import RunSpec
from benchmark.run.worker import execute

#: Seconds a worker may run past its wall-time budget before the backend kills it: room for
#: the worker's own orderly timeout (and, on Ray, for the worker's start-up).
DEFAULT_KILL_GRACE = 30.0

#: Shown when ``--backend ray`` is asked for but Ray cannot be imported.
RAY_INSTALL_HINT = "pip install 'learnsim-bench[ray]'"

BACKENDS = ("local", "ray")


class BackendError(RuntimeError):
    """A backend cannot be used (Ray missing, cluster unreachable); the message says why."""


@dataclass
class Outcome:
    """How one submitted run ended.

    Attributes:
        spec: The run.
        manifest: What ``execute`` returned (it records finished, failed and timed-out runs
            itself), or None if the worker died or was killed before it could return.
        reason: Why there is no manifest (for the failure record).
        status: Status to record when there is no manifest: "failed" or "timeout".
        wall_time: Seconds from submission to the end, as the backend saw it.
        max_rss_mb: The worker's peak resident memory when the backend measured it (a
            worker killed for its time budget), else None.
        exitcode: The local worker process's exit code (negative: the signal that ended
            it; None where unknown, e.g. on Ray).
    """

    spec: RunSpec
    manifest: dict[str, Any] | None
    reason: str = ""
    status: str = "failed"
    wall_time: float | None = None
    max_rss_mb: float | None = None
    exitcode: int | None = None


class Backend(abc.ABC):
    """Executes runs, at most :attr:`slots` at a time."""

    #: Short name, as in ``--backend``.
    name: str = ""

    def __init__(self, *, grace: float = DEFAULT_KILL_GRACE) -> None:
        if grace < 0:
            raise ValueError(f"the kill grace period must be >= 0 s, got {grace:g}")
        self.grace = float(grace)

    @property
    @abc.abstractmethod
    def slots(self) -> int:
        """How many runs may execute at once."""

    @property
    @abc.abstractmethod
    def running(self) -> int:
        """How many submitted runs have not been returned by :meth:`wait` yet."""

    @abc.abstractmethod
    def submit(self, spec: RunSpec) -> None:
        """Start executing a run (the caller keeps ``running < slots``)."""

    @abc.abstractmethod
    def wait(self, timeout: float | None = None) -> list[Outcome]:
        """Block until at least one run ended, or ``timeout`` seconds passed.

        Returns:
            The runs that ended (possibly none on timeout; none if nothing is running).
        """

    @abc.abstractmethod
    def abort(self) -> None:
        """Stop every run still executing; their outcomes are dropped (nothing is recorded)."""

    def close(self) -> None:
        """:meth:`abort`, then free the backend's resources."""
        self.abort()

    def describe(self) -> str:
        """How the runs execute, for the command line's summary (e.g. ``2 job(s)``)."""
        return f"{self.slots} {self.name} slot(s)"

    def hard_deadline(self, spec: RunSpec) -> float | None:
        """Seconds after the start at which the backend kills the run (None: never)."""
        return spec.wall_time + self.grace if spec.wall_time > 0 else None

    def timeout_reason(self, spec: RunSpec) -> str:
        """The recorded error of a run the backend had to kill for its time budget."""
        return (f"wall-time budget exceeded ({spec.wall_time:g} s); the worker did not stop "
                f"within {self.grace:g} s more (stuck in native code?) and was killed")

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def make_backend(name: str, *, jobs: int | None = None, address: str | None = None,
                 grace: float = DEFAULT_KILL_GRACE) -> Backend:
    """The backend called ``name`` ("local" or "ray").

    Args:
        name: Backend name.
        jobs: Runs at once (None: 1 locally, the cluster's CPUs on Ray).
        address: Ray cluster address (None: Ray's default resolution, see
            :class:`RayBackend`); only for "ray".
        grace: Seconds past the wall-time budget before a worker is killed.

    Raises:
        BackendError: for an unknown name, an address given to the local backend, or Ray
            missing or unreachable.
    """
    if name == "local":
        if address:
            raise BackendError("--address only applies to --backend ray; the local backend "
                               "runs on this machine")
        return LocalBackend(jobs or 1, grace=grace)
    if name == "ray":
        return RayBackend(address, jobs=jobs, grace=grace)
    raise BackendError(f"unknown backend {name!r}; choose one of: {', '.join(BACKENDS)}")


# ---------------------------------------------------------------------------------------------
# Processes
# ---------------------------------------------------------------------------------------------


def kill_descendants() -> None:
    """SIGKILL every process this one started, recursively: called when a run is stored, so
    nothing a plugin started outlives it (a child would hold memory and cores the next run
    counts on)."""
    for pid in descendants(os.getpid()):
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass


def _kill_tree(pid: int) -> None:
    """SIGKILL a process and everything it started (SUMO tools, a method's own pool)."""
    # Collect before killing: once the worker dies its children are re-parented and lost.
    for p in [pid, *descendants(pid)]:
        try:
            os.kill(p, signal.SIGKILL)
        except OSError:
            pass


# ---------------------------------------------------------------------------------------------
# The local backend
# ---------------------------------------------------------------------------------------------

_PR_SET_PDEATHSIG = 1


def exit_with_parent(parent_pid: int) -> None:
    """Make this worker die with the runner that started it.

    The runner holds the run's lock; if the runner is killed the kernel releases the lock,
    and a worker that went on would race a rerun on the same folder. On Linux the kernel
    sends SIGKILL to the worker when its parent dies (PR_SET_PDEATHSIG); a thread that polls
    the parent id covers other systems.
    """
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:  # the runner died before prctl took effect
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(1.0)
            if os.getppid() != parent_pid:
                os.kill(os.getpid(), signal.SIGKILL)

    threading.Thread(target=watch, name="learnsim-parent-watch", daemon=True).start()


def _local_worker(spec: RunSpec, conn: Any, parent_pid: int) -> None:
    """Entry point of a local worker process: execute one run, send back its manifest.

    Messages to the runner: ``("started", None)`` once the worker is up (the hard deadline
    counts from then, so slow imports on a busy machine do not eat the grace period), then
    ``("manifest", manifest)``.
    """
    exit_with_parent(parent_pid)
    code = 0
    try:
        conn.send(("started", None))
        manifest = execute(spec)
        kill_descendants()
        conn.send(("manifest", manifest))
    except OSError:  # the runner is gone; the run is stored on disk regardless
        pass
    except BaseException:  # execute() never raises; if it did, say what and exit non-zero
        traceback.print_exc()
        code = 1
    finally:
        conn.close()
    # Exit now: a non-daemon thread a plugin left running would otherwise keep the process
    # alive at interpreter shutdown (the runner would wait for it, then kill it). The
    # manifest is on disk and sent; only the standard streams need flushing.
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def describe_exit(exitcode: int | None) -> str:
    """Human wording of a worker's exit code (negative: killed by that signal)."""
    if exitcode is None:
        return "still running"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        if -exitcode == signal.SIGKILL:
            return f"killed by {name}: out of memory, or killed from outside"
        return f"killed by {name}"
    if exitcode == 0:
        return "exited without returning a result"
    return f"exited with code {exitcode}"


#: Seconds a local worker may take to start (imports) before the backend gives up on it.
STARTUP_ALLOWANCE = 300.0


@dataclass
class _LocalJob:
    spec: RunSpec
    proc: Any  # multiprocessing.Process (spawn context)
    conn: Any  # reading end of the result pipe
    started: float
    deadline: float | None
    manifest: dict[str, Any] | None = None


class LocalBackend(Backend):
    """Runs on this machine, each in a freshly spawned process (``jobs`` at a time).

    Processes are started with the ``spawn`` method, never ``fork``: a fork would copy the
    runner's libsumo, torch and thread state into the worker.
    """

    name = "local"

    def __init__(self, jobs: int = 1, *, grace: float = DEFAULT_KILL_GRACE) -> None:
        super().__init__(grace=grace)
        if jobs < 1:
            raise ValueError(f"--jobs must be >= 1, got {jobs}")
        self._slots = int(jobs)
        self._ctx = mp.get_context("spawn")
        self._jobs: dict[str, _LocalJob] = {}

    @property
    def slots(self) -> int:
        return self._slots

    @property
    def running(self) -> int:
        return len(self._jobs)

    def describe(self) -> str:
        return f"{self._slots} job(s)"

    def submit(self, spec: RunSpec) -> None:
        recv, send = self._ctx.Pipe(duplex=False)
        proc = self._ctx.Process(target=_local_worker, args=(spec, send, os.getpid()),
                                 name=f"learnsim {spec.run_id}")
        proc.start()
        # Only the worker keeps the writing end: EOF on the pipe then means it is gone.
        send.close()
        now = time.monotonic()
        limit = self.hard_deadline(spec)
        # Until the worker says it started, only a generous start-up limit applies.
        deadline = None if limit is None else now + limit + STARTUP_ALLOWANCE
        self._jobs[spec.run_id] = _LocalJob(spec, proc, recv, now, deadline)

    def _drain(self, job: _LocalJob) -> bool:
        """Read the worker's messages; True once it has ended (manifest received, or EOF)."""
        try:
            while job.conn.poll():
                kind, payload = job.conn.recv()
                if kind == "started":
                    limit = self.hard_deadline(job.spec)
                    job.deadline = None if limit is None else time.monotonic() + limit
                elif kind == "manifest":
                    job.manifest = payload
                    return True
        except (EOFError, OSError):
            return True
        return False

    def _finish(self, job: _LocalJob) -> Outcome:
        job.conn.close()
        # A worker that sent its manifest only has to exit; one that did not is dead already.
        job.proc.join(timeout=30)
        if job.proc.is_alive():
            _kill_tree(job.proc.pid)
            job.proc.join()
        elapsed = time.monotonic() - job.started
        if job.manifest is not None:
            return Outcome(job.spec, job.manifest, wall_time=elapsed, exitcode=job.proc.exitcode)
        reason = (f"worker process died ({describe_exit(job.proc.exitcode)}) before the run "
                  f"could be recorded")
        return Outcome(job.spec, None, reason=reason, wall_time=elapsed,
                       exitcode=job.proc.exitcode)

    def _kill_overdue(self, job: _LocalJob) -> Outcome:
        rss = peak_rss_mb(job.proc.pid)  # measured while it is still alive
        _kill_tree(job.proc.pid)
        job.proc.join()
        job.conn.close()
        return Outcome(job.spec, None, reason=self.timeout_reason(job.spec), status="timeout",
                       wall_time=time.monotonic() - job.started, max_rss_mb=rss)

    def _collect(self) -> list[Outcome]:
        out = []
        for rid, job in list(self._jobs.items()):
            ended = self._drain(job)
            if not ended and not job.proc.is_alive():
                self._drain(job)  # whatever it sent just before it exited
                ended = True
            if ended:
                out.append(self._finish(job))
            elif job.deadline is not None and time.monotonic() >= job.deadline:
                out.append(self._kill_overdue(job))
            else:
                continue
            del self._jobs[rid]
        return out

    def wait(self, timeout: float | None = None) -> list[Outcome]:
        end = None if timeout is None else time.monotonic() + timeout
        while True:
            done = self._collect()
            if done or not self._jobs:
                return done
            now = time.monotonic()
            if end is not None and now >= end:
                return []
            limits = [j.deadline for j in self._jobs.values() if j.deadline is not None]
            if end is not None:
                limits.append(end)
            t = max(0.0, min(limits) - now) if limits else None
            handles: list[Any] = [j.conn for j in self._jobs.values()]
            handles += [j.proc.sentinel for j in self._jobs.values()]
            mpc.wait(handles, timeout=t)

    def abort(self) -> None:
        for job in self._jobs.values():
            if job.proc.is_alive():
                _kill_tree(job.proc.pid)
            job.proc.join(timeout=10)
            job.conn.close()
        self._jobs.clear()


# ---------------------------------------------------------------------------------------------
# The Ray backend
# ---------------------------------------------------------------------------------------------


def import_ray() -> Any:
    """Import Ray, or fail with what to install.

    Raises:
        BackendError: if Ray cannot be imported.
    """
    try:
        import ray
    except ImportError as exc:
        raise BackendError(
            f"--backend ray needs Ray, which is not installed in this environment ({exc}). "
            f"Install it with: {RAY_INSTALL_HINT}") from None
    return ray


def _ray_execute(spec: RunSpec) -> dict[str, Any]:
    """The body of a Ray task: the same ``execute`` the local workers call, and the same
    end: no process the plugin started outlives its run."""
    manifest = execute(spec)
    kill_descendants()
    return manifest


@dataclass
class _RayJob:
    spec: RunSpec
    ref: Any  # ray.ObjectRef
    started: float
    deadline: float | None
    cancelled_at: float | None = None


class RayBackend(Backend):
    """Runs as Ray tasks, each in its own worker process, on a Ray cluster.

    Every run is a task with ``num_cpus=1`` and ``max_calls=1`` (the worker process exits
    after one run, as a local worker does) and ``max_retries=0`` (a worker that dies is
    recorded as failed, never silently run again). The results folder (and the repository
    checkout with ``tasks.yaml`` and the plugins) must be at the same path on every node, on
    a filesystem they share: workers write the run folders themselves.

    The hard deadline counts from submission; the sweep submits no more runs than
    :attr:`slots`, which defaults to the cluster's CPUs, so a run starts when it is submitted.

    Args:
        address: Cluster address (``auto``, ``HOST:PORT``, ``ray://HOST:10001``), or None for
            Ray's default: ``RAY_ADDRESS``, else a cluster started on this machine with
            ``ray start``, else a new local instance (stopped again by :meth:`close`). If Ray
            is already initialised in this process it is used as it is.
        jobs: Runs at once (None: the cluster's CPU count).
        grace: Seconds past the wall-time budget before a task is force-cancelled.
        init_kwargs: Extra ``ray.init`` arguments.

    Raises:
        BackendError: if Ray is missing or the cluster cannot be reached.
    """

    name = "ray"

    def __init__(self, address: str | None = None, *, jobs: int | None = None,
                 grace: float = DEFAULT_KILL_GRACE,
                 init_kwargs: dict[str, Any] | None = None) -> None:
        super().__init__(grace=grace)
        if jobs is not None and jobs < 1:
            raise ValueError(f"--jobs must be >= 1, got {jobs}")
        ray = import_ray()
        self._ray = ray
        self._owns = False
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, **(init_kwargs or {})}
            if address:
                kwargs["address"] = address
            # A benchmark run should not report usage data anywhere; whoever wants Ray's
            # usage stats can still set RAY_USAGE_STATS_ENABLED=1.
            os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
            # Ray starts its workers at nice 15, below everything else on the machine: beside
            # any other work (a second sweep, CI, a build) the runs starve and hit their
            # wall-time caps (measured: a 3 s tiny run timed out at 60 s beside two busy
            # processes). Here a worker's task is the run itself, so it runs at normal
            # priority; set RAY_worker_niceness to choose otherwise.
            os.environ.setdefault("RAY_worker_niceness", "0")
            try:
                ray.init(**kwargs)
            except Exception as exc:  # ConnectionError, RuntimeError, ValueError ...
                where = f"at {address!r}" if address else "(default address resolution)"
                raise BackendError(f"cannot start or reach a Ray cluster {where}: "
                                   f"{type(exc).__name__}: {exc}") from None
            self._owns = True
        self.address = address
        cpus = int(ray.cluster_resources().get("CPU", 0))
        self._slots = int(jobs) if jobs else max(1, cpus)
        self._cpus = cpus
        self._task = ray.remote(num_cpus=1, max_calls=1, max_retries=0)(_ray_execute)
        self._jobs: dict[Any, _RayJob] = {}

    @property
    def slots(self) -> int:
        return self._slots

    @property
    def running(self) -> int:
        return len(self._jobs)

    def describe(self) -> str:
        return f"{self._slots} Ray task(s) at once on a cluster with {self._cpus} CPU(s)"

    def submit(self, spec: RunSpec) -> None:
        ref = self._task.remote(spec)
        now = time.monotonic()
        limit = self.hard_deadline(spec)
        self._jobs[ref] = _RayJob(spec, ref, now, None if limit is None else now + limit)

    def _finish(self, job: _RayJob) -> Outcome:
        ray = self._ray
        elapsed = time.monotonic() - job.started
        try:
            manifest = ray.get(job.ref)
        except ray.exceptions.TaskCancelledError:
            return Outcome(job.spec, None, reason=self.timeout_reason(job.spec),
                           status="timeout", wall_time=elapsed)
        except ray.exceptions.RayTaskError as exc:
            # execute() records its own failures, so this is the task failing around it
            # (e.g. the package is not importable on that node).
            cause = getattr(exc, "cause", None) or exc
            first = str(cause).strip().splitlines()[0] if str(cause).strip() else ""
            return Outcome(job.spec, None, wall_time=elapsed,
                           reason=f"the Ray task failed: {type(cause).__name__}: {first}")
        except ray.exceptions.RayError as exc:
            if job.cancelled_at is not None:
                return Outcome(job.spec, None, reason=self.timeout_reason(job.spec),
                               status="timeout", wall_time=elapsed)
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
            return Outcome(job.spec, None, wall_time=elapsed,
                           reason=f"Ray worker died ({type(exc).__name__}: {first}) before "
                                  f"the run could be recorded")
        # Also after a cancel: the worker recorded the run itself just before it was killed.
        return Outcome(job.spec, manifest, wall_time=elapsed)

    def _cancel_overdue(self) -> None:
        now = time.monotonic()
        for job in self._jobs.values():
            if job.cancelled_at is None and job.deadline is not None and now >= job.deadline:
                # force=True kills the worker process: the only way out of native code.
                self._ray.cancel(job.ref, force=True)
                job.cancelled_at = now

    def wait(self, timeout: float | None = None) -> list[Outcome]:
        ray = self._ray
        end = None if timeout is None else time.monotonic() + timeout
        while self._jobs:
            self._cancel_overdue()
            refs = list(self._jobs)
            now = time.monotonic()
            limits = [j.deadline for j in self._jobs.values()
                      if j.deadline is not None and j.cancelled_at is None]
            if end is not None:
                limits.append(end)
            t = max(0.0, min(limits) - now) if limits else None
            ready, _ = ray.wait(refs, num_returns=1, timeout=t)
            if ready:
                ready, _ = ray.wait(refs, num_returns=len(refs), timeout=0)
                return [self._finish(self._jobs.pop(ref)) for ref in ready]
            if end is not None and time.monotonic() >= end:
                return []
        return []

    def abort(self) -> None:
        for job in self._jobs.values():
            try:
                self._ray.cancel(job.ref, force=True)
            except Exception:  # already finished or the cluster is gone
                pass
        self._jobs.clear()

    def close(self) -> None:
        self.abort()
        if self._owns:
            self._ray.shutdown()
            self._owns = False


__all__ = ["Backend", "BackendError", "LocalBackend", "RayBackend", "Outcome", "make_backend",
           "import_ray", "peak_rss_mb", "describe_exit", "DEFAULT_KILL_GRACE", "BACKENDS",
           "RAY_INSTALL_HINT"]
