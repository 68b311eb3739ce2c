"""The runner: a grid of tasks x methods x repetitions, run in worker processes.

* **Seeds** are derived from (base seed, purpose, task, repetition): the demonstration seed
  is the task's, the evaluation seed depends on the repetition but never on the method.
* **One simulation per process**: every run executes in a fresh worker process (a spawned
  local process, or a Ray worker that exits after one task; see ``benchmark.backends``), so
  libsumo's global state, memory and a crash stay inside it.
* **Resume**: a run whose stored manifest is ``finished`` with the same configuration hash
  (task entry, profile, method, parameters, plugin file hash, evaluation version) is skipped.
* **Atomic**: a run is written into a hidden temporary folder and renamed into place when
  complete, so an interrupted run never looks finished.
* **Locks**: a run's ``flock`` lock file is taken just before it starts and held until it is
  recorded, so concurrent runners on one results folder share the work and never execute a
  run twice; the kernel drops the lock of a runner that dies, and its workers die with it.
* **Failures** are recorded (status ``failed``, reason, stage, traceback) and the sweep goes
  on; a run over its wall-time budget is stopped (SIGALRM inside the worker, and a hard kill
  by the backend for a run stuck in native code) and recorded as ``timeout``; a worker that
  dies is recorded as failed with the reason.
* **Memory**: each manifest has the worker's peak resident memory and its subprocesses'.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import errno
import fcntl
import hashlib
import json
import multiprocessing as mp
import os
import platform
import resource
import shutil
import signal
import subprocess
import sys
import threading
import time
import traceback
import uuid
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from benchmark import __version__
from benchmark.seeding import PURPOSE_DEMO, PURPOSE_EVAL, PURPOSE_TRAIN, derive_seed

if TYPE_CHECKING:
    from benchmark.backends import Backend

#: Bump when evaluation changes in a way that changes numbers: invalidates every cached run.
EVAL_VERSION = "1"

#: Protocols implemented so far; tasks of other protocols are listed but not run.
AVAILABLE_PROTOCOLS: dict[str, str] = {
    "trajectory": "",
    "reward-recovery": "",
    "dynamics-transfer": "",
}

REPO_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_RESULTS = REPO_ROOT / "results"


def task_unavailable_reason(task: Any) -> str:
    """Why a task cannot run now ("" if it can): an unimplemented protocol, or missing data
    (the NGSIM task without the NGSIM file, with the download instructions)."""
    why = AVAILABLE_PROTOCOLS.get(task.protocol, f"unknown protocol {task.protocol!r}")
    if not why and task.expert == "ngsim":
        from benchmark.ngsim_map import ngsim_task_unavailable_reason

        why = ngsim_task_unavailable_reason(task)
    return why


class RunTimeout(BaseException):
    """A run exceeded its wall-time budget.

    A BaseException (like KeyboardInterrupt), so a plugin's ``except Exception`` (e.g. around
    one calibration trial) cannot swallow it and let the run go on past its budget.
    """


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


def config_hash(task: Any, profile: str, method: str, plugin_hash: str, params: dict[str, Any],
                rep: int, seeds: dict[str, int]) -> str:
    """Hash of everything that determines a run's result."""
    from benchmark.versioning import code_hash, eval_code, methods_code_hash

    key = {"task": task.config_hash(), "profile": profile, "method": method,
           "plugin": plugin_hash, "params": params, "rep": rep, "seeds": seeds,
           "eval": EVAL_VERSION, "code": code_hash(eval_code(task.protocol))}
    if task.protocol != "trajectory":  # its demonstrations come from the PS-TRPO-trained expert
        key["expert_code"] = methods_code_hash()
    blob = json.dumps(key, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def read_manifest(run_dir: Path) -> dict[str, Any] | None:
    """The manifest of a stored run, or None if there is none (or it is unreadable)."""
    p = run_dir / "manifest.json"
    try:
        return json.loads(p.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def plan(registry: Any, plugins: dict[str, Any], *, profile: str, tasks: list[str] | None,
         methods: list[str] | None, results: Path, n_workers: int = 1,
         extra_plugins: list[str] | None = None,
         max_reps: int | None = None,
         wall_time_scale: float = 1.0) -> tuple[list[PlannedRun], list[SkippedCell]]:
    """Expand the grid and mark what is cached.

    Args:
        registry: The task registry.
        plugins: Discovered plugins (name -> PluginInfo).
        profile: Profile name.
        tasks: Task id globs (None: all).
        methods: Method names (None: every available listed plugin).
        results: Results root.
        n_workers: Processes a method may use inside a run.
        extra_plugins: External plugin specs (recorded in the reproduce command).
        max_reps: Plan only repetitions ``0 .. max_reps - 1`` of each task (None: all the
            profile's seeds). Seeds do not depend on it, so a later full plan reuses these
            runs and adds the rest.
        wall_time_scale: Multiplies every run's ``wall_time`` cap. The caps are budgets for
            an idle reference machine (2 cores); on a slower or busier one (CI beside other
            jobs) a larger factor keeps "timeout" meaning "hung", not "slower". Results do
            not depend on it (runs are deterministic), so it is in no configuration hash.
    """
    from benchmark.plugins import get_plugin

    selected = registry.select(tasks)
    if methods:
        infos = [get_plugin(m, plugins) for m in methods]
    else:
        infos = [p for p in plugins.values() if p.available and p.cls.listed]
    runs: list[PlannedRun] = []
    skipped: list[SkippedCell] = []
    for task in selected:
        why = task_unavailable_reason(task)
        prof = task.profile(profile)
        for info in infos:
            cls = info.cls
            if why:
                skipped.append(SkippedCell(task.id, cls.name, why))
                continue
            if task.protocol not in cls.protocols:
                skipped.append(SkippedCell(task.id, cls.name,
                                           f"{cls.name} does not take part in {task.protocol}"))
                continue
            params = dataclasses.asdict(cls.make_params(profile=profile))
            for rep in range(prof.seeds if max_reps is None else min(prof.seeds, max_reps)):
                seeds = {
                    "demo": derive_seed(registry.base_seed, PURPOSE_DEMO, task.id, 0),
                    "train": derive_seed(registry.base_seed, PURPOSE_TRAIN, task.id, rep),
                    "eval": derive_seed(registry.base_seed, PURPOSE_EVAL, task.id, rep),
                }
                h = config_hash(task, profile, cls.name, info.file_hash, params, rep, seeds)
                rdir = run_dir_for(results, profile, task.id, cls.name, rep)
                cmd = (f"python -m benchmark run --profile {profile} --tasks '{task.id}' "
                       f"--methods '{cls.name}'"
                       + "".join(f" --plugin '{p}'" for p in (extra_plugins or [])))
                spec = RunSpec(task.id, profile, cls.name, info.source, info.file_hash, rep,
                               seeds, params, h, str(rdir), str(registry.path),
                               float(prof.wall_time) * float(wall_time_scale), n_workers, cmd)
                man = read_manifest(rdir)
                if man is None:
                    state = "todo"
                elif man.get("config_hash") != h:
                    state = "stale"
                elif man.get("status") == "finished":
                    state = "cached"
                else:
                    state = "retry"
                runs.append(PlannedRun(spec, state))
    return runs, skipped


# ---------------------------------------------------------------------------------------------
# Inside a worker process
# ---------------------------------------------------------------------------------------------


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version(), "learnsim-bench": __version__}
    for pkg in ("numpy", "torch", "eclipse-sumo", "libsumo", "gymnasium", "pettingzoo",
                "stable-baselines3", "sb3-contrib", "scikit-learn", "pandas", "pyarrow"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def git_commit() -> str:
    """The repository's HEAD commit (with ``+dirty`` if uncommitted changes), or "unknown"."""
    # GIT_OPTIONAL_LOCKS=0: `git status` must never take the index lock, or a worker killed
    # mid-call would leave .git/index.lock behind and block the user's next commit.
    env = {**os.environ, "GIT_OPTIONAL_LOCKS": "0"}
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True,
                              text=True, timeout=5, env=env).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=REPO_ROOT, capture_output=True, text=True, timeout=5,
                               env=env).stdout
        return (head or "unknown") + ("+dirty" if dirty.strip() else "")
    except Exception:
        return "unknown"


def _json_safe(obj: Any) -> Any:
    """``obj`` with NaN/inf floats as None (null): strict JSON has no NaN literal."""
    if isinstance(obj, float):
        return obj if obj == obj and obj not in (float("inf"), float("-inf")) else None
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_json_safe(v) for v in obj]
    return obj


def _code_hash() -> str:
    from benchmark.versioning import EVAL_CODE, code_hash

    return code_hash(EVAL_CODE)


def _write_json(path: Path, obj: Any) -> None:
    path.write_text(json.dumps(_json_safe(obj), indent=1, sort_keys=True, default=str,
                               allow_nan=False) + "\n")


def _alarm(signum: int, frame: Any) -> None:
    raise RunTimeout("wall-time budget exceeded")


class ScenarioLoadError(RuntimeError):
    """SUMO cannot load a scenario's network; the message names the file and SUMO's error."""


# ---------------------------------------------------------------------------------------------
# Memory
# ---------------------------------------------------------------------------------------------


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


class _ChildMemory:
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


def _memory_fields(sampler: _ChildMemory) -> dict[str, float | None]:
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


# ---------------------------------------------------------------------------------------------
# Explaining failures
# ---------------------------------------------------------------------------------------------


def network_problem(net_file: Path) -> str | None:
    """Why SUMO cannot load a network file, in SUMO's own words, or None if it loads.

    Runs the ``sumo`` binary on the network alone (a fraction of a second); libsumo only says
    "Process Error" and sumolib's parser errors name no file for a well-formed but invalid net.

    Returns:
        SUMO's error lines joined into one, or None if the network loads (or SUMO's binary is
        missing, in which case nothing can be said).
    """
    from benchmark import sumo as _sumo

    net_file = Path(net_file)
    if not net_file.is_file():
        return "the file does not exist"
    try:
        cmd = [_sumo.tool("sumo"), "--net-file", str(net_file), "--end", "0",
               "--no-step-log", "true", "--duration-log.disable", "true"]
        env = {**os.environ, "SUMO_HOME": str(_sumo.sumo_home())}
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
    except (OSError, subprocess.SubprocessError, RuntimeError):
        return None
    if proc.returncode == 0:
        return None
    errors: list[str] = []
    for line in (proc.stderr + "\n" + proc.stdout).splitlines():
        text = line.strip()
        if line.startswith("Error:"):
            errors.append(text)
        elif errors and line.startswith(" ") and text:  # continuation of the last error
            errors[-1] += " " + text
    if not errors:
        return f"sumo exited with code {proc.returncode}"
    more = f" (and {len(errors) - 3} more errors)" if len(errors) > 3 else ""
    return " ".join(errors[:3]) + more


def _is_disk_full(exc: BaseException) -> bool:
    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return True
    # pyarrow and some C libraries raise OSError without errno, with the C message.
    return isinstance(exc, OSError) and os.strerror(errno.ENOSPC) in str(exc)


def disk_full_message(exc: BaseException, where: Path) -> str:
    """The recorded error of a run that could not write its files."""
    name = getattr(exc, "filename", None)
    target = Path(name) if name and ".tmp-" not in str(name) else where
    return (f"disk full ({os.strerror(errno.ENOSPC)}) while writing {target}; free space on "
            f"that filesystem and rerun: this run will be retried")


def _explain(exc: BaseException, stage: str, scenario: Any) -> BaseException:
    """A clearer exception for a failed run, chained to the original, or ``exc`` itself."""
    # Only a SUMO network can be damaged in a way SUMO explains (a toy scenario has none).
    if (scenario is not None and getattr(scenario, "simulator", "sumo") == "sumo"
            and stage in ("demonstrations", "fit", "evaluate")):
        problem = network_problem(scenario.net_file)
        if problem:
            return _chain(ScenarioLoadError(
                f"SUMO cannot load the network {scenario.net_file}: {problem} The scenario "
                f"build is damaged: rebuild it with `python -m benchmark scenarios "
                f"{scenario.id} --build --force`"), exc)
    if stage == "demonstrations" and type(exc).__name__ == "DemonstrationError":
        return _chain(type(exc)(
            f"{exc} [the task's cached demonstrations are invalid: delete that folder and "
            f"rerun, they are recorded again]"), exc)
    return exc


def _chain(new: BaseException, cause: BaseException) -> BaseException:
    new.__cause__ = cause
    new.__traceback__ = cause.__traceback__
    return new


# ---------------------------------------------------------------------------------------------
# Executing one run
# ---------------------------------------------------------------------------------------------


@dataclass
class _Progress:
    """What a run has reached, for failure messages (``failed_in``)."""

    stage: str = "setup"
    scenario: Any = None


def execute(spec: RunSpec) -> dict[str, Any]:
    """Run one grid cell and store it atomically; never raises (failures are recorded).

    The manifest records, besides the result, ``failed_in`` (the stage a failed run stopped
    in: setup, scenario, demonstrations, fit, save, evaluate or store) and the run's memory:
    ``max_rss_mb`` (this worker's peak), ``max_rss_children_mb`` (the largest peak of a
    subprocess it started), ``max_rss_total_mb`` (worker and subprocesses together, sampled).

    Returns:
        The manifest written (or, if even that failed, the one that could not be written,
        with the reason in ``error``).
    """
    final = Path(spec.run_dir)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.parent / f".{final.name}.tmp-{uuid.uuid4().hex[:8]}"
    t_start = time.time()
    manifest: dict[str, Any] = {
        "run_id": spec.run_id, "config_hash": spec.config_hash, "task_id": spec.task_id,
        "profile": spec.profile, "method": spec.method, "rep": spec.rep, "seeds": spec.seeds,
        "params": spec.params, "plugin": {"source": spec.plugin_source, "sha256": spec.plugin_hash},
        "git_commit": git_commit(), "versions": _versions(), "host": platform.node(),
        "platform": platform.platform(), "command": spec.command, "eval_version": EVAL_VERSION,
        "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t_start)),
        "code_hash": _code_hash(), "worker_pid": os.getpid(),
        # The cap this run had (the profile's wall_time times --wall-time-scale).
        "wall_time_cap": spec.wall_time,
        "status": "running",
    }
    rows: list[dict[str, Any]] = []
    progress = _Progress()
    memory = _ChildMemory()
    memory.start()
    # SIGALRM can only be handled in the main thread (it is, in local and Ray workers); in
    # any other thread the backend's hard deadline is the only limit.
    use_alarm = spec.wall_time > 0 and threading.current_thread() is threading.main_thread()
    previous_handler = signal.getsignal(signal.SIGALRM) if use_alarm else None
    if use_alarm:
        signal.signal(signal.SIGALRM, _alarm)
        signal.setitimer(signal.ITIMER_REAL, spec.wall_time)
    diag = None
    try:
        try:
            tmp.mkdir()
            (tmp / "artifacts").mkdir()
            diag = open(tmp / "diagnostics.jsonl", "w")
            rows = _run(spec, tmp, manifest, diag, progress)
        finally:
            # Disarmed before the handlers below, so that explaining a failure (which may
            # run SUMO once) can never be cut short by the alarm and escape as a timeout.
            if use_alarm:
                signal.setitimer(signal.ITIMER_REAL, 0)
    except RunTimeout as exc:
        manifest.update({"status": "timeout", "error": f"{exc} ({spec.wall_time:g} s)",
                         "failed_in": progress.stage, "traceback": traceback.format_exc()})
    except BaseException as exc:  # recorded, never propagated: the sweep goes on
        if _is_disk_full(exc):
            error, tb = disk_full_message(exc, final), traceback.format_exc()
        else:
            clear = _explain(exc, progress.stage, progress.scenario)
            error = f"{type(clear).__name__}: {clear}"
            tb = "".join(traceback.format_exception(clear))
        manifest.pop("metrics", None)
        manifest.update({"status": "failed", "error": error, "failed_in": progress.stage,
                         "traceback": tb})
    finally:
        if use_alarm:
            signal.signal(signal.SIGALRM, previous_handler)
        if diag is not None:
            try:
                diag.close()
            except OSError:  # a full disk fails the flush; the run has failed already
                pass
        memory.stop()
    manifest["wall_time"] = time.time() - t_start
    manifest["finished"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    manifest.update(_memory_fields(memory))
    if manifest["status"] == "failed" and manifest.get("error", "").startswith("disk full"):
        # Nothing of the run may be kept: free its space so the failure record fits.
        shutil.rmtree(tmp, ignore_errors=True)
        return _record_failure_or_note(spec, manifest)
    try:
        _store(tmp, final, rows, manifest)
    except BaseException as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        error = (disk_full_message(exc, final) if _is_disk_full(exc)
                 else f"could not store results: {type(exc).__name__}: {exc}")
        manifest.pop("metrics", None)  # nothing of the result was kept
        manifest.update({"status": "failed", "error": error, "failed_in": "store",
                         "traceback": traceback.format_exc()})
        return _record_failure_or_note(spec, manifest)
    return manifest


def _run(spec: RunSpec, tmp: Path, manifest: dict[str, Any], diag: Any,
         progress: _Progress) -> list[dict[str, Any]]:
    """The stages of one run, inside ``tmp``; updates ``manifest``, returns the metric rows."""
    import numpy as np

    from benchmark.evaluate import demonstrations_for, evaluate_trajectory, task_route_file
    from benchmark.plugins import FitContext, load_file, load_spec
    from benchmark.scenario import build
    from benchmark.sumo import sumo_version
    from benchmark.tasks import load_tasks

    registry = load_tasks(spec.tasks_path)
    task = registry.get(spec.task_id)
    prof = task.profile(spec.profile)
    manifest["task"] = task.model_dump(mode="json")
    manifest["task_config_hash"] = task.config_hash()
    manifest["resolved_profile"] = prof.model_dump(mode="json")
    manifest["sumo_version"] = sumo_version()
    info = (load_file(Path(spec.plugin_source)) if spec.plugin_source.endswith(".py")
            else load_spec(spec.plugin_source))
    if not info.available:
        raise RuntimeError(f"plugin {spec.method} is unavailable: {info.error}")
    progress.stage = "scenario"
    scenario = build(task.dataset)
    progress.scenario = scenario
    manifest["scenario"] = {"key": scenario.key, "files": scenario.file_hashes(),
                            **scenario.summary}
    progress.stage = "demonstrations"
    demos = demonstrations_for(task, prof.horizon, spec.seeds["demo"], scenario=scenario)
    manifest["demonstrations"] = {"rows": demos.n_rows, "source": demos.source,
                                  "sha256": demos.meta.get("arrays_sha256")}
    expert_policy = None
    if task.expert == "reward-optimal":
        from benchmark.protocols import learned_expert

        expert_policy, expert_info = learned_expert(task, prof.horizon, spec.seeds["demo"],
                                                    scenario=scenario)
        manifest["expert"] = expert_info
    progress.stage = "fit"
    cls = info.cls
    method = cls(cls.Params(**spec.params))

    def log(row: dict[str, Any]) -> None:
        diag.write(json.dumps(row, default=float) + "\n")
        diag.flush()

    ctx = FitContext(task=task, profile_name=spec.profile, profile=prof, scenario=scenario,
                     demos=demos, expert_route_file=task_route_file(task, scenario),
                     seed=spec.seeds["train"], workdir=tmp / "artifacts",
                     n_workers=spec.n_workers, log=log, expert_policy=expert_policy)
    # Methods draw from their own seeded generators; global seeds make stray library
    # randomness reproducible too.
    np.random.seed(spec.seeds["train"] % (2**32))
    try:
        import torch

        torch.manual_seed(spec.seeds["train"])
        torch.set_num_threads(1)
    except ImportError:
        pass
    t0 = time.perf_counter()
    method.fit(ctx)
    fit_time = time.perf_counter() - t0
    progress.stage = "save"
    method.save(tmp / "artifacts")
    progress.stage = "evaluate"
    pol = method.policy()
    if task.protocol == "trajectory":
        res = evaluate_trajectory(task, prof.horizon, pol, spec.seeds["eval"], demos,
                                  scenario=scenario)
        np.savez_compressed(tmp / "trajectory.npz", **res.trajectory)
        by_label = {spec.method: dict(res.metrics)}
        eval_info = {"eval_time": res.wall_time, "sim_steps_eval": res.sim_steps,
                     "vehicle_steps_eval": res.vehicle_steps, "sumo_command_eval": res.command}
    else:
        from benchmark.protocols import run_reward_protocol

        t1 = time.perf_counter()
        by_label = run_reward_protocol(task, prof, method, pol, ctx, spec.seeds["eval"],
                                       scenario)
        eval_steps = int(sum(m.pop("sim_steps", 0.0) for m in by_label.values()))
        eval_info = {"eval_time": time.perf_counter() - t1, "sim_steps_eval": eval_steps}
    progress.stage = "store"
    # Wall time stays in the manifest, not in the metric rows: rows are deterministic.
    # A run may report several rows (dynamics transfer: "<method>" and "<method> (D)").
    rows = [{"run_id": spec.run_id, "task_id": spec.task_id, "method": label,
             "rep": spec.rep, "seed": spec.seeds["eval"], "metric": name,
             "value": float(value)}
            for label, metrics in by_label.items() for name, value in metrics.items()]
    main_metrics = by_label.get(spec.method) or next(iter(by_label.values()), {})
    manifest.update({
        "status": "finished", "metrics": main_metrics,
        "metrics_by_row": by_label if len(by_label) > 1 else None, "fit_time": fit_time,
        "sim_steps_train": ctx.sim_steps_used,
        "sim_steps": ctx.sim_steps_used + eval_info["sim_steps_eval"], **eval_info,
    })
    return rows


#: Columns of every run's metrics.parquet / metrics.csv.
METRIC_COLUMNS = ["run_id", "task_id", "method", "rep", "seed", "metric", "value"]


def _write_metrics(folder: Path, rows: list[dict[str, Any]]) -> None:
    """Write a run's metric rows (parquet and CSV) into ``folder``."""
    import pandas as pd

    df = pd.DataFrame(rows, columns=METRIC_COLUMNS)
    df.to_parquet(folder / "metrics.parquet", index=False)
    df.to_csv(folder / "metrics.csv", index=False)


def _store(tmp: Path, final: Path, rows: list[dict[str, Any]], manifest: dict[str, Any]) -> None:
    """Write metric rows and the manifest (last), then move the folder into place."""
    _write_metrics(tmp, rows)
    _write_json(tmp / "manifest.json", manifest)
    for f in (tmp / "manifest.json", tmp / "metrics.parquet"):
        with open(f, "rb") as fh:
            os.fsync(fh.fileno())
    old = None
    if final.exists():
        old = final.parent / f".{final.name}.old-{uuid.uuid4().hex[:8]}"
        os.replace(final, old)
    os.replace(tmp, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def record_failure(spec: RunSpec, manifest: dict[str, Any]) -> dict[str, Any]:
    """Store a failed (or timed-out) run's manifest with no metric rows, atomically.

    A finished run of the same configuration already in place is kept (and returned): a
    failure never replaces a good result.

    Raises:
        OSError: if the record cannot be written (e.g. the disk is still full).
    """
    final = Path(spec.run_dir)
    have = read_manifest(final)
    if have and have.get("config_hash") == spec.config_hash and have.get("status") == "finished":
        return have
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.parent / f".{final.name}.tmp-{uuid.uuid4().hex[:8]}"
    try:
        tmp.mkdir()
        _store(tmp, final, [], manifest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return manifest


def _record_failure_or_note(spec: RunSpec, manifest: dict[str, Any]) -> dict[str, Any]:
    """Store a run's failure record; returns the failure manifest, with a note when it could
    not be written or a finished result of the same configuration was kept instead."""
    try:
        kept = record_failure(spec, manifest)
    except BaseException as exc:
        why = "the disk is still full" if _is_disk_full(exc) else f"{type(exc).__name__}: {exc}"
        manifest["error"] += f" [this failure could not be recorded in {spec.run_dir} either: {why}]"
        manifest["stored"] = False
        return manifest
    if kept is not manifest:
        manifest["error"] += " [the finished result of the same configuration was kept]"
        manifest["stored"] = False
    return manifest


def record_crash(spec: RunSpec, reason: str, *, status: str = "failed",
                 wall_time: float | None = None, max_rss_mb: float | None = None,
                 ) -> dict[str, Any]:
    """Record a run whose worker died or was killed (it could not record itself).

    Both backends' dead workers are recorded here, so a crash looks the same locally and on
    Ray. A finished run of the same configuration in place is kept. The dead worker's
    temporary folder is removed (the caller holds the run's lock, so no live worker owns it).

    Returns:
        The manifest now in place (or the one that could not be written, with a note).
    """
    final = Path(spec.run_dir)
    for leftover in final.parent.glob(f".{final.name}.tmp-*"):
        shutil.rmtree(leftover, ignore_errors=True)
    manifest: dict[str, Any] = {
        "run_id": spec.run_id, "config_hash": spec.config_hash, "task_id": spec.task_id,
        "profile": spec.profile, "method": spec.method, "rep": spec.rep, "seeds": spec.seeds,
        "params": spec.params, "status": status, "error": reason, "failed_in": "worker",
        "command": spec.command,
        "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    if wall_time is not None:
        manifest["wall_time"] = wall_time
    if max_rss_mb is not None:
        manifest["max_rss_mb"] = max_rss_mb
    try:
        # A worker that stored its run and died before reporting it left a finished run in
        # place: that one is the result.
        return record_failure(spec, manifest)
    except BaseException as exc:
        why = "the disk is full" if _is_disk_full(exc) else f"{type(exc).__name__}: {exc}"
        manifest["error"] += f" [this failure could not be recorded in {spec.run_dir}: {why}]"
        manifest["stored"] = False
        return manifest


# Old name, kept for callers outside this module.
_record_crash = record_crash


# ---------------------------------------------------------------------------------------------
# The sweep
# ---------------------------------------------------------------------------------------------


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


def lock_path(run_dir: Path) -> Path:
    """The lock file of a run: ``.repK.lock`` beside its folder."""
    return run_dir.parent / f".{run_dir.name}.lock"


def _lock(run_dir: Path) -> Any:
    """Take the run's lock without blocking; None if another runner holds it.

    The lock is an ``flock`` on the lock file, so the kernel releases it when its holder dies
    however it dies (SIGKILL included): a stale lock file on disk never blocks anything.
    """
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    # "a+": opening must not truncate the holder's note before we know we hold the lock.
    fh = open(lock_path(run_dir), "a+")
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.close()
        return None
    try:
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()} on {platform.node()} since "
                 f"{time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}\n")
        fh.flush()
    except OSError:  # the note is for people; the lock itself is what counts
        pass
    return fh


def lock_holder(run_dir: Path) -> str:
    """Who holds a run's lock, as its holder noted it (e.g. ``pid 123 on host since ...``)."""
    try:
        return lock_path(run_dir).read_text().strip() or "unknown"
    except OSError:
        return "unknown"


def _is_free(run_dir: Path) -> Any:
    """The run's lock if nobody holds it (the caller closes it), else None."""
    try:
        return _lock(run_dir)
    except OSError:
        return None


def clean_orphans(results: Path) -> int:
    """Remove temporary folders left by interrupted runs (never a finished run).

    A temporary folder whose run is locked belongs to a runner that is alive and still
    writing it (a concurrent runner on the same results folder), so it is left alone.
    """
    n = 0
    if not results.is_dir():
        return 0
    for pattern in (".rep*.tmp-*", ".rep*.old-*"):
        for p in results.rglob(pattern):
            if not p.is_dir():
                continue
            run_dir = p.parent / p.name[1:].split(".", 1)[0]
            lock = _is_free(run_dir)
            if lock is None:
                continue
            try:
                shutil.rmtree(p, ignore_errors=True)
                n += 1
            finally:
                lock.close()
    return n


def _manifest_bytes(run_dir: Path) -> bytes | None:
    try:
        return (run_dir / "manifest.json").read_bytes()
    except OSError:
        return None


def prepare_task(tasks_path: str, task_id: str, profile: str, demo_seed: int) -> str:
    """Build a task's shared data (runs in a worker process): the scenario, the expert
    demonstrations at the profile's horizon and, for reward protocols, the learned expert.

    Returns:
        "" on success, else the error (the runs will hit it again and record it).
    """
    try:
        from benchmark.evaluate import demonstrations_for
        from benchmark.scenario import build
        from benchmark.tasks import load_tasks

        task = load_tasks(tasks_path).get(task_id)
        if task.expert == "reward-optimal":
            # One torch thread, as in the runs (run_one): the reward-optimal expert's
            # training (PS-TRPO, 32x32 networks) is all small ops, where extra intra-op
            # threads only contend with the other workers, and torch's float results depend
            # on the thread count (measured: the same ci expert scored -0.138 with 1 thread,
            # -0.118 with 2), so the cached expert would depend on the core count. Other
            # tasks never import torch here: it would add seconds to every prepare.
            import torch

            torch.set_num_threads(1)
        prof = task.profile(profile)
        scenario = build(task.dataset)
        demonstrations_for(task, prof.horizon, demo_seed, scenario=scenario)
        if task.expert == "reward-optimal":
            from benchmark.protocols import learned_expert

            learned_expert(task, prof.horizon, demo_seed, scenario=scenario)
        return ""
    except BaseException as exc:  # the runs record it with their own context
        return f"{type(exc).__name__}: {exc}"


def prepare_tasks(specs: list[RunSpec], *, jobs: int = 1,
                  on_event: Callable[..., None] | None = None) -> dict[str, str]:
    """Prepare every distinct (task, profile, demonstration seed) of ``specs`` in parallel
    worker processes (one simulation per process). Returns task id -> error ("" if fine)."""
    keys = sorted({(s.tasks_path, s.task_id, s.profile, s.seeds["demo"]) for s in specs})
    out: dict[str, str] = {}
    if not keys:
        return out
    from benchmark.backends import _exit_with_parent

    ctx = mp.get_context("spawn")
    # Prepare workers die with the runner, as run workers do: one left behind would go on
    # writing a task's cache after the runner was killed.
    with cf.ProcessPoolExecutor(max_workers=min(jobs, len(keys)), mp_context=ctx,
                                max_tasks_per_child=1, initializer=_exit_with_parent,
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
        from benchmark.backends import LocalBackend

        backend = LocalBackend(jobs)
    running: dict[str, tuple[PlannedRun, Any]] = {}
    # Runs another runner holds: run id -> (run, its manifest's bytes when first seen locked).
    waiting: dict[str, tuple[PlannedRun, bytes | None]] = {}
    retry_at = 0.0

    def start(pr: PlannedRun) -> None:
        rid, rdir = pr.spec.run_id, Path(pr.spec.run_dir)
        try:
            lock = _lock(rdir)
        except OSError as exc:  # e.g. a read-only or full results folder: say so, go on
            error = (f"cannot create the run's lock file {lock_path(rdir)}: "
                     f"{type(exc).__name__}: {exc}")
            out.failed.append((rid, error))
            emit("done", pr, {"status": "failed", "error": error, "stored": False})
            return
        if lock is None:
            if rid not in waiting:
                waiting[rid] = (pr, _manifest_bytes(rdir))
                emit("locked", pr, None)
            return
        seen = waiting.pop(rid, None)
        man = read_manifest(rdir)
        same = bool(man) and man.get("config_hash") == pr.spec.config_hash
        if seen is not None and same and _manifest_bytes(rdir) != seen[1]:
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


def iter_manifests(results: Path, profile: str | None = None) -> Iterable[tuple[Path, dict[str, Any]]]:
    """Every stored run (folder, manifest), in sorted order."""
    base = results / profile if profile else results
    for man_path in sorted(base.rglob("manifest.json")):
        if any(part.startswith(".") for part in man_path.relative_to(results).parts):
            continue  # temporary or old folders
        man = read_manifest(man_path.parent)
        if man is not None:
            yield man_path.parent, man


__all__ = ["RunSpec", "PlannedRun", "SkippedCell", "plan", "execute", "sweep", "SweepResult",
           "iter_manifests", "clean_orphans", "run_dir_for", "DEFAULT_RESULTS", "EVAL_VERSION",
           "AVAILABLE_PROTOCOLS", "record_crash", "record_failure", "lock_path", "lock_holder",
           "network_problem", "peak_rss_mb", "ScenarioLoadError", "RunTimeout", "sys"]
