"""Planning a sweep: the grid of tasks x methods x repetitions, each cell's derived seeds and
configuration hash, and what the store already holds of it.

* **Seeds** are derived from (base seed, purpose, task, repetition): the demonstration seed
  is the task's, the evaluation seed depends on the repetition but never on the method.
* **Resume**: a run whose stored manifest is ``finished`` with the same configuration hash
  (task entry, profile, method, parameters, plugin file hash, evaluation version, code) is
  planned as ``cached`` and skipped.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Any

from benchmark.api import PluginError
from benchmark.datasets import find_dataset, sha256_file
from benchmark.experts import expert_for
from benchmark.plugins import get_plugin
from benchmark.protocols import get_protocol
from benchmark.run.spec import EVAL_VERSION, PlannedRun, RunSpec, SkippedCell, run_dir_for
from benchmark.run.store import check_run
from benchmark.seeding import PURPOSE_DEMO, PURPOSE_EVAL, PURPOSE_TRAIN, derive_seed
from benchmark.versioning import hash_files, module_closure


#: Protocols implemented so far; tasks of other protocols are listed but not run.
def task_unavailable_reason(task: Any) -> str:
    """Why a task cannot run now ("" if it can): an unknown protocol or expert, or missing
    data (the NGSIM task without the NGSIM file, with the download instructions)."""
    try:
        get_protocol(task.protocol)
        expert = expert_for(task)
    except KeyError as exc:
        return str(exc.args[0])
    return expert.unavailable_reason(task)


#: Seconds past a flow's last departure a horizon may reach (time for the network to drain).
DRAIN_SECONDS = 7200.0


def horizon_problem(task: Any, profile: str) -> str:
    """Why a profile's horizon does not fit the task's flow ("" if it does): more than
    :data:`DRAIN_SECONDS` past the last departure, the simulation would run empty while
    every step still costs time and memory."""
    from benchmark.run.estimate import last_departure

    end = last_departure(task.dataset)
    horizon = float(task.profile(profile).horizon)
    if end is not None and horizon > end + DRAIN_SECONDS:
        return (f"the {profile} horizon {horizon:g} s is more than {DRAIN_SECONDS:g} s past the "
                f"last departure of {task.dataset}'s flow ({end:g} s): the network would be "
                "empty; shorten it in tasks.yaml")
    return ""


def run_code_hash(task: Any) -> str:
    """Hash of the code a run of ``task`` depends on: the import closures of its protocol's
    module and its expert's (:mod:`benchmark.versioning`). A trajectory task with a SUMO
    expert does not depend on the reward code; a reward task depends on the learner code its
    expert trains with."""
    files = module_closure(get_protocol(task.protocol).module_file(),
                           expert_for(task).module_file())
    return hash_files(files)


def canonical(value: Any, where: str = "params") -> Any:
    """``value`` as plain JSON data with one spelling per value, for hashing.

    Mappings keep string keys (sorted when dumped), tuples become lists, and sets and
    frozensets become lists sorted by their elements' canonical JSON: a set's iteration
    order follows PYTHONHASHSEED, so hashing it as it iterates would give every process a
    different configuration hash. Paths and enums hash by their text.

    Raises:
        PluginError: for a value of any other type (an object's ``str`` may hold a memory
            address), naming where it is.
    """
    import enum

    if value is None or isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        return value
    if isinstance(value, dict):
        return {str(k): canonical(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [canonical(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, set | frozenset):
        items = [canonical(v, f"{where}{{}}") for v in value]
        return sorted(items, key=lambda v: json.dumps(v, sort_keys=True))
    if isinstance(value, Path | enum.Enum):
        return str(value.value if isinstance(value, enum.Enum) else value)
    raise PluginError(f"{where} is a {type(value).__name__}, which has no canonical form to "
                      "hash; give parameters as numbers, strings, booleans, None, lists, "
                      "tuples, sets or dicts of them")


def config_hash(task: Any, profile: str, method: str, plugin_hash: str, params: dict[str, Any],
                rep: int, seeds: dict[str, int]) -> str:
    """Hash of everything that determines a run's result (parameters by :func:`canonical`;
    for plain data that is the JSON they always hashed as, so stored runs stay current)."""
    key = {"task": task.config_hash(), "profile": profile, "method": method,
           "plugin": plugin_hash, "params": canonical(params), "rep": rep, "seeds": seeds,
           "eval": EVAL_VERSION, "code": run_code_hash(task)}
    spec = find_dataset(task.dataset)
    if spec is not None and spec.user:
        # A shipped dataset's files are pinned in the code (its checksums), a user's only by
        # their lock file, which the user may reset: their content keys the run, so a run of
        # changed files is never taken for a cached one. (Shipped keys stay as they were.)
        key["data"] = {n: sha256_file(spec.path / n) for n in spec.file_names()}
    blob = json.dumps(key, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def reproduce_command(profile: str, task_id: str, method: str, rep: int, results: Path,
                      tasks_file: str | None, plugins: list[str]) -> str:
    """The command that reruns exactly one run, from the repository root: its task file,
    plugins, results folder and repetition, with ``--force`` (the run itself is cached)."""
    import shlex

    head = ["python", "-m", "benchmark"]
    if tasks_file:
        head += ["--tasks-file", str(Path(tasks_file).absolute())]
    args = ["run", "--profile", profile, "--tasks", task_id, "--methods", method,
            "--rep", str(rep), "--results", str(results), "--force"]
    for p in plugins:
        args += ["--plugin", str(Path(p).absolute()) if p.endswith(".py") else p]
    return shlex.join(head + args)


def plan(registry: Any, plugins: dict[str, Any], *, profile: str, tasks: list[str] | None,
         methods: list[str] | None, results: Path, n_workers: int = 1,
         extra_plugins: list[str] | None = None,
         max_reps: int | None = None,
         only_rep: int | None = None, tasks_file: str | None = None,
         sweep_command: str = "",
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
        only_rep: Plan only repetition ``only_rep`` of each task (None: as ``max_reps``
            says); how a manifest's reproduce command names its one run.
        tasks_file: The ``--tasks-file`` given (recorded in the reproduce command; None:
            the repository's tasks.yaml).
        sweep_command: The command line of the sweep, recorded in each manifest.
        max_reps: Plan only repetitions ``0 .. max_reps - 1`` of each task (None: all the
            profile's seeds). Seeds do not depend on it, so a later full plan reuses these
            runs and adds the rest.
        wall_time_scale: Multiplies every run's ``wall_time`` cap. The caps are budgets for
            an idle reference machine (2 cores); on a slower or busier one (CI beside other
            jobs) a larger factor keeps "timeout" meaning "hung", not "slower". Results do
            not depend on it (runs are deterministic), so it is in no configuration hash.
    """
    # Absolute: a run's folder must not depend on the working directory, which a plugin's
    # fit may change (os.chdir) before the run is stored.
    results = Path(results).absolute()
    selected = registry.select(tasks)
    if methods:
        infos = [get_plugin(m, plugins) for m in methods]
    else:
        infos = [p for p in plugins.values() if p.available and p.cls.listed]
    runs: list[PlannedRun] = []
    skipped: list[SkippedCell] = []
    for task in selected:
        prof = task.profile(profile)
        why = task_unavailable_reason(task) or horizon_problem(task, profile)
        for info in infos:
            cls = info.require_cls()
            if why:
                skipped.append(SkippedCell(task.id, cls.name, why))
                continue
            if not get_protocol(task.protocol).admits(cls.protocols):
                skipped.append(SkippedCell(task.id, cls.name,
                                           f"{cls.name} does not take part in {task.protocol}"))
                continue
            unsupported = cls.unsupported(task)
            if unsupported:
                skipped.append(SkippedCell(task.id, cls.name, unsupported))
                continue
            params = dataclasses.asdict(cls.make_params(profile=profile))
            reps = range(prof.seeds if max_reps is None else min(prof.seeds, max_reps))
            if only_rep is not None:
                reps = range(only_rep, only_rep + 1) if only_rep < prof.seeds else range(0)
            for rep in reps:
                seeds = {
                    "demo": derive_seed(registry.base_seed, PURPOSE_DEMO, task.id, 0),
                    "train": derive_seed(registry.base_seed, PURPOSE_TRAIN, task.id, rep),
                    "eval": derive_seed(registry.base_seed, PURPOSE_EVAL, task.id, rep),
                    # e.g. generalization: the test dataset's demonstrations
                    **get_protocol(task.protocol).extra_seeds(registry.base_seed, task),
                }
                h = config_hash(task, profile, cls.name, info.file_hash, params, rep, seeds)
                rdir = run_dir_for(results, profile, task.id, cls.name, rep)
                cmd = reproduce_command(profile, task.id, cls.name, rep, results,
                                        tasks_file, extra_plugins or [])
                spec = RunSpec(task.id, profile, cls.name, info.source, info.file_hash, rep,
                               seeds, params, h, str(rdir), str(registry.path),
                               float(prof.wall_time) * float(wall_time_scale), n_workers, cmd,
                               sweep_command)
                stored = check_run(rdir, results) if rdir.exists() else None
                man = None if stored is None else stored.manifest
                if stored is None:
                    state = "todo"
                elif stored.state != "ok" or man is None:
                    state = "damaged"  # rerun: its files do not check out (store.check_run)
                elif man.get("config_hash") != h:
                    state = "stale"
                elif man.get("status") == "finished":
                    state = "cached"
                else:
                    state = "retry"
                runs.append(PlannedRun(spec, state))
    return runs, skipped
