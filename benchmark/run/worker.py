"""Inside a worker process: execute one run (scenario, demonstrations, fit, save, evaluate,
store) under its wall-time budget, and record every failure with the stage it stopped in.

One simulation per process: every run executes in a fresh worker (see
:mod:`benchmark.run.backends`), so libsumo's global state, memory and a crash stay inside it.
A run over its budget is stopped by SIGALRM here (and killed by the backend if it is stuck in
native code) and recorded as ``timeout``.
"""

from __future__ import annotations

import gc
import importlib.abc
import importlib.util
import json
import math
import os
import platform
import shutil
import signal
import subprocess
import sys
import threading
import time
import traceback
import uuid
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from benchmark import __version__
from benchmark import sumo as _sumo
from benchmark.api import BudgetExceeded, FitContext
from benchmark.datasets import get_dataset
from benchmark.env.make import build
from benchmark.experts import expert_for
from benchmark.plugins import load_file, load_spec
from benchmark.protocols import ProtocolRun, get_protocol
from benchmark.run.paths import REPO_ROOT
from benchmark.run.plan import run_code_hash
from benchmark.run.procinfo import ChildMemory, memory_fields
from benchmark.run.spec import EVAL_VERSION, RunSpec
from benchmark.run.store import (
    clear_progress,
    disk_full_message,
    is_disk_full,
    record_failure_or_note,
    store_run,
    write_progress,
)
from benchmark.tasks import load_tasks


class RunTimeout(BaseException):
    """A run exceeded its wall-time budget.

    A BaseException (like KeyboardInterrupt), so a plugin's ``except Exception`` (e.g. around
    one calibration trial) cannot swallow it and let the run go on past its budget.
    """


class ScenarioLoadError(RuntimeError):
    """SUMO cannot load a scenario's network; the message names the file and SUMO's error."""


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


#: Environment variables that can change a run's numbers or speed, recorded in its manifest.
RECORDED_ENV = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                "NUMEXPR_NUM_THREADS", "PYTHONHASHSEED", "LEARNSIM_CACHE",
                "LEARNSIM_NGSIM_CSV", "LEARNSIM_PROTOCOL_PATH", "LEARNSIM_EXPERT_PATH",
                "LEARNSIM_WALL_TIME_SCALE", "SUMO_HOME", "CUDA_VISIBLE_DEVICES")


def _environment() -> dict[str, Any]:
    """The recorded environment variables (unset ones as None), the CPU count and the cache
    root, so a manifest says under which settings its numbers were made."""
    from benchmark.scenario import CACHE_ROOT

    return {"variables": {k: os.environ.get(k) for k in RECORDED_ENV},
            "cpu_count": os.cpu_count(), "cache_root": str(CACHE_ROOT)}


class _OnImport(importlib.abc.MetaPathFinder):
    """Calls ``then(module)`` once, right after the module ``name`` is first imported (a
    post-import hook: this finder finds the module as the others would, and wraps its
    loader's ``exec_module``)."""

    def __init__(self, name: str, then: Callable[[ModuleType], None]) -> None:
        self.name, self.then = name, then

    def find_spec(self, fullname: str, path: Any, target: Any = None) -> Any:
        if fullname != self.name:
            return None
        self.remove()  # once, and the lookup below must not find this finder again
        spec = importlib.util.find_spec(fullname)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        run, then = spec.loader.exec_module, self.then

        def exec_module(module: ModuleType) -> None:
            run(module)
            then(module)

        spec.loader.exec_module = exec_module  # type: ignore[method-assign]
        return spec

    def remove(self) -> None:
        """Uninstall (a no-op once it has fired)."""
        if self in sys.meta_path:
            sys.meta_path.remove(self)


def _seed_torch(seed: int, manifest: dict[str, Any]) -> None:
    """Seed torch and pin it to one thread: now if it is imported (a plugin that imports it
    at module level), else the moment anything imports it (a plugin that imports it inside
    ``fit``, or never). Importing torch takes about 3 s, more than a whole reference run on
    the toy or tiny tasks, so the worker no longer imports it for methods that never use
    it; the numbers are the same, since nothing can draw from torch's generator before the
    seed. ``environment.torch_threads`` is None in the manifest of a run that never
    imported torch."""

    def configure(torch: ModuleType) -> None:
        torch.manual_seed(seed)
        torch.set_num_threads(1)
        manifest["environment"]["torch_threads"] = torch.get_num_threads()

    if "torch" in sys.modules:
        configure(sys.modules["torch"])
        return
    manifest["environment"]["torch_threads"] = None
    # Removed when the run ends (_execute), should it run inside a longer-lived process.
    sys.meta_path.insert(0, _OnImport("torch", configure))


def _remove_torch_hook() -> None:
    """Uninstall a :func:`_seed_torch` hook that has not fired."""
    for finder in [f for f in sys.meta_path if isinstance(f, _OnImport) and f.name == "torch"]:
        finder.remove()


def _cpu_seconds() -> float:
    """CPU seconds (user + system) used so far by this process and its reaped children."""
    import resource

    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _load_average() -> float | None:
    """The 1-minute load average, or None where the platform has none."""
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None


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


def _cache_relative(source: Any) -> Any:
    """A demonstrations source below the cache root as ``cache:<relative path>`` (the
    content is addressed by its sha256 beside it; absolute temporary paths do not last)."""
    from benchmark.scenario import CACHE_ROOT

    try:
        return f"cache:{Path(str(source)).resolve().relative_to(CACHE_ROOT.resolve())}"
    except (ValueError, OSError):
        return source


def _alarm(signum: int, frame: Any) -> None:
    raise RunTimeout("wall-time budget exceeded")


def network_problem(net_file: Path) -> str | None:
    """Why SUMO cannot load a network file, in SUMO's own words, or None if it loads.

    Runs the ``sumo`` binary on the network alone (a fraction of a second); libsumo only says
    "Process Error" and sumolib's parser errors name no file for a well-formed but invalid net.

    Returns:
        SUMO's error lines joined into one, or None if the network loads (or SUMO's binary is
        missing, in which case nothing can be said).
    """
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


class _Progress:
    """What a run has reached: its stage, for failure messages (``failed_in``), and, noted
    beside the run folder for the sweep's live status line, the stage and the fraction of
    ``fit`` the method reports through ``ctx.progress``.

    Args:
        run_dir: The run's final folder (the note is ``.repK.progress`` beside it); None
            keeps no note.
        every: Seconds between two notes of the fraction (a method may report per step).
    """

    def __init__(self, run_dir: Path | None = None, every: float = 1.0) -> None:
        self._stage = "setup"
        self.scenario: Any = None
        self.fraction: float | None = None
        self._run_dir = run_dir
        self._every = every
        self._noted = -math.inf

    @property
    def stage(self) -> str:
        """The stage the run is in (setup, scenario, demonstrations, fit, save, evaluate,
        store)."""
        return self._stage

    @stage.setter
    def stage(self, value: str) -> None:
        self._stage, self.fraction = value, None
        self._note()

    def report(self, fraction: float) -> None:
        """``ctx.progress``: the fraction of fit done (clipped to [0, 1]; a non-number is
        ignored, a progress bar must never fail a run)."""
        try:
            frac = min(max(float(fraction), 0.0), 1.0)
        except (TypeError, ValueError):
            return
        if not math.isfinite(frac):
            return
        # The first fraction of a stage is always noted (the stage's own note, a moment
        # ago, had none), then at most one every ``every`` s, and the end. Else a fit that
        # reports once, soon after it starts, and then works for an hour would show no
        # fraction all that time (it once did: the 3 s torch import used to sit between
        # the stage's note and the first report).
        first = self.fraction is None
        self.fraction = frac
        if first or frac >= 1.0 or time.monotonic() - self._noted >= self._every:
            self._note()

    def _note(self) -> None:
        if self._run_dir is not None:
            self._noted = time.monotonic()
            write_progress(self._run_dir, self._stage, self.fraction)

    def close(self) -> None:
        """The run is recorded: remove its note."""
        if self._run_dir is not None:
            clear_progress(self._run_dir)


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
    final = Path(spec.run_dir).absolute()
    try:
        return _execute(spec, final)
    finally:
        clear_progress(final)  # the run is recorded (or could not be): no live note is left


def _execute(spec: RunSpec, final: Path) -> dict[str, Any]:
    """:func:`execute`'s body; ``final`` is the run's absolute folder."""
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.parent / f".{final.name}.tmp-{uuid.uuid4().hex[:8]}"
    # A plugin may change the working directory in fit; it is put back before the run is
    # stored, and every path here is absolute already.
    cwd = os.getcwd()
    t_start = time.time()
    cpu_start = _cpu_seconds()
    load_start = _load_average()
    manifest: dict[str, Any] = {
        "run_id": spec.run_id, "config_hash": spec.config_hash, "task_id": spec.task_id,
        "profile": spec.profile, "method": spec.method, "rep": spec.rep, "seeds": spec.seeds,
        "params": spec.params, "plugin": {"source": spec.plugin_source, "sha256": spec.plugin_hash},
        "git_commit": git_commit(), "versions": _versions(), "host": platform.node(),
        "platform": platform.platform(), "command": spec.command,
        "sweep_command": spec.sweep_command, "environment": _environment(),
        "eval_version": EVAL_VERSION,
        "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t_start)),
        "worker_pid": os.getpid(),
        # The cap this run had (the profile's wall_time times --wall-time-scale).
        "wall_time_cap": spec.wall_time,
        "status": "running",
    }
    rows: list[dict[str, Any]] = []
    progress = _Progress(final)
    memory = ChildMemory()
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
        if isinstance(exc, MemoryError):
            # The traceback's frames hold what filled memory: release them before anything
            # else, so that formatting and storing the failure has memory to work with.
            traceback.clear_frames(exc.__traceback__)
            rows = []
            gc.collect()
            error = (f"MemoryError: out of memory in {progress.stage}"
                     + (f" ({exc})" if str(exc) else "")
                     + " (the process reached its memory limit: a smaller profile, fewer "
                       "--jobs, or more memory)")
            tb = "".join(traceback.format_exception(exc))
        elif is_disk_full(exc):
            error, tb = disk_full_message(exc, final), traceback.format_exc()
        else:
            clear = _explain(exc, progress.stage, progress.scenario)
            error = f"{type(clear).__name__}: {clear}"
            tb = "".join(traceback.format_exception(clear))
        manifest.pop("metrics", None)
        manifest.update({"status": "failed", "error": error, "failed_in": progress.stage,
                         "traceback": tb})
    finally:
        _remove_torch_hook()
        if use_alarm:
            signal.signal(signal.SIGALRM, previous_handler)
        try:
            os.chdir(cwd)
        except OSError:
            pass
        if diag is not None:
            try:
                diag.close()
            except OSError:  # a full disk fails the flush; the run has failed already
                pass
        memory.stop()
    manifest["wall_time"] = time.time() - t_start
    # CPU seconds (this process's threads, libsumo's included, and its waited-for children):
    # what the run cost whatever else the machine was doing, the cost estimate's basis.
    manifest["cpu_time"] = _cpu_seconds() - cpu_start
    # The machine's 1-minute load average at the start and the end: a wall time measured
    # beside other work reads as such.
    manifest["load_average"] = [load_start, _load_average()]
    manifest["finished"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    manifest.update(memory_fields(memory))
    if manifest["status"] == "failed" and manifest.get("error", "").startswith("disk full"):
        # Nothing of the run may be kept: free its space so the failure record fits.
        shutil.rmtree(tmp, ignore_errors=True)
        return record_failure_or_note(spec, manifest)
    try:
        store_run(tmp, final, rows if manifest["status"] == "finished" else [], manifest)
    except BaseException as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        error = (disk_full_message(exc, final) if is_disk_full(exc)
                 else f"could not store results: {type(exc).__name__}: {exc}")
        manifest.pop("metrics", None)  # nothing of the result was kept
        manifest.update({"status": "failed", "error": error, "failed_in": "store",
                         "traceback": traceback.format_exc()})
        return record_failure_or_note(spec, manifest)
    return manifest


def _run(spec: RunSpec, tmp: Path, manifest: dict[str, Any], diag: Any,
         progress: _Progress) -> list[dict[str, Any]]:
    """The stages of one run, inside ``tmp``; updates ``manifest``, returns the metric rows."""
    registry = load_tasks(spec.tasks_path)
    task = registry.get(spec.task_id)
    prof = task.profile(spec.profile)
    manifest["task"] = task.model_dump(mode="json")
    manifest["task_config_hash"] = task.config_hash()
    manifest["code_hash"] = run_code_hash(task)
    manifest["resolved_profile"] = prof.model_dump(mode="json")
    manifest["sumo_version"] = _sumo.sumo_version()
    info = (load_file(Path(spec.plugin_source)) if spec.plugin_source.endswith(".py")
            else load_spec(spec.plugin_source))
    if not info.available:
        raise RuntimeError(f"plugin {spec.method} is unavailable: {info.error}")
    progress.stage = "scenario"
    scenario = build(task.dataset)
    progress.scenario = scenario
    manifest["scenario"] = {"key": scenario.key, "files": scenario.file_hashes(),
                            **scenario.summary}
    # Where the data came from and its checksums: a user's dataset is reproduced from the
    # task file in ``command`` (which declares it), and these say whether it is still the same.
    manifest["dataset"] = get_dataset(task.dataset).to_manifest()
    progress.stage = "demonstrations"
    expert = expert_for(task)
    demos = expert.demonstrations(task, prof.horizon, spec.seeds["demo"], scenario=scenario)
    manifest["demonstrations"] = {"rows": demos.n_rows, "source": _cache_relative(demos.source),
                                  "sha256": demos.meta.get("arrays_sha256")}
    expert_policy = None
    built = expert.policy(task, prof.horizon, spec.seeds["demo"], scenario=scenario)
    if built is not None:  # a learned expert (reward-optimal): the Expert row drives with it
        expert_policy, manifest["expert"] = built
    progress.stage = "fit"
    cls = info.require_cls()
    method = cls(cls.Params(**spec.params))

    def log(row: dict[str, Any]) -> None:
        diag.write(json.dumps(row, default=float) + "\n")
        diag.flush()

    ctx = FitContext(task=task, profile_name=spec.profile, profile=prof, scenario=scenario,
                     demos=demos, expert_route_file=expert.route_file(task, scenario),
                     seed=spec.seeds["train"], workdir=tmp / "artifacts",
                     n_workers=spec.n_workers, log=log, expert_policy=expert_policy,
                     progress=progress.report)
    # Methods draw from their own seeded generators; global seeds make stray library
    # randomness reproducible too.
    np.random.seed(spec.seeds["train"] % (2**32))
    _seed_torch(spec.seeds["train"], manifest)
    t0 = time.perf_counter()
    method.fit(ctx)
    fit_time = time.perf_counter() - t0
    ctx.check_budget()  # again: a plugin may have caught the BudgetExceeded raised in fit
    if ctx.budget == 0 and ctx.sim_steps_used > 0:  # sim_steps: 0 is no simulation at all
        raise BudgetExceeded(f"the method spent {ctx.sim_steps_used} training simulator steps "
                             "and the profile's sim_steps is 0: no training simulation")
    progress.stage = "save"
    method.save(tmp / "artifacts")
    progress.stage = "evaluate"
    pol = method.policy()
    t1 = time.perf_counter()
    evaluation = get_protocol(task.protocol).evaluate(
        ProtocolRun(task, prof, method, pol, ctx, spec.seeds["eval"], scenario, tmp,
                    dict(spec.seeds)))
    by_label = evaluation.rows
    eval_info = {"eval_time": time.perf_counter() - t1, "sim_steps_eval": evaluation.sim_steps,
                 **evaluation.info}
    ctx.check_budget()  # a protocol's retraining (dynamics transfer) is charged to the run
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


def prepare_task(tasks_path: str, task_id: str, profile: str, demo_seed: int) -> str:
    """Build a task's shared data (runs in a worker process): the scenario, the expert
    demonstrations at the profile's horizon, for reward protocols the learned expert, and
    what the protocol shares across runs (:meth:`~benchmark.protocols.base.Protocol.prepare`;
    generalization: the test dataset's demonstrations).

    Returns:
        "" on success, else the error (the runs will hit it again and record it).
    """
    try:
        registry = load_tasks(tasks_path)
        task = registry.get(task_id)
        prof = task.profile(profile)
        scenario = build(task.dataset)
        expert = expert_for(task)
        if expert.is_learned:
            # One torch thread, as in the runs: a learned expert's training (PS-TRPO, 32x32
            # networks) is all small ops, where extra intra-op threads only contend with the
            # other workers, and torch's float results depend on the thread count (measured:
            # the same ci expert scored -0.138 with 1 thread, -0.118 with 2), so the cached
            # expert would depend on the core count. Other tasks never import torch here: it
            # would add seconds to every prepare.
            import torch

            torch.set_num_threads(1)
        expert.demonstrations(task, prof.horizon, demo_seed, scenario=scenario)
        expert.policy(task, prof.horizon, demo_seed, scenario=scenario)
        protocol = get_protocol(task.protocol)
        protocol.prepare(task, prof, {"demo": demo_seed,
                                      **protocol.extra_seeds(registry.base_seed, task)})
        return ""
    except BaseException as exc:  # the runs record it with their own context
        return f"{type(exc).__name__}: {exc}"
