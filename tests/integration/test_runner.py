"""Tests of benchmark.run (plan, worker, store, sweep): seeds, resume, staleness, failures, timeouts, SIGKILL safety,
manifests and argument checks.

Everything runs the ``tiny`` tasks at the ``smoke`` profile into ``tmp_path`` (never the
repository's ``results/``). Faulty plugins come from ``tests/plugins_for_tests/`` and are
copied into ``tmp_path`` before use.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from importlib.metadata import version
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
from helpers import (
    REPO,
    TEST_PLUGINS,
    calibrated_wall_time,
    cli,
    leftovers,
    run_folders,
    strict_json,
    tasks_copy,
)

from benchmark.plugins import _file_hash, discover
from benchmark.run.plan import plan
from benchmark.run.spec import EVAL_VERSION, PlannedRun
from benchmark.run.store import iter_manifests, read_manifest
from benchmark.run.sweep import sweep
from benchmark.run.worker import execute
from benchmark.seeding import PURPOSE_DEMO, PURPOSE_EVAL, PURPOSE_TRAIN, derive_seed
from benchmark.tasks import DEFAULT_TASKS_PATH, load_tasks

PROFILE = "smoke"
TINY = ["tiny/trajectory-v0", "tiny/krauss-sanity-v0"]
REFERENCE = ["Expert", "CFM-default"]
#: Wall-time budget of tiny/krauss-sanity-v0 in the timeout test's tasks.yaml copy (s).
TINY_WALL_TIME = 5
#: How long Test-Sleepy sleeps in fit (tests/plugins_for_tests/sleepy.py).
SLEEPY_SECONDS = 120.0
#: Bookkeeping metrics that differ between otherwise identical runs.
NONDETERMINISTIC_METRICS = {"wall_time"}


# ---------------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------------


def snapshot(root: Path) -> dict[str, tuple[bytes, int]]:
    """Every file below root (hidden ones included): relative path -> (bytes, mtime_ns)."""
    return {str(p.relative_to(root)): (p.read_bytes(), p.stat().st_mtime_ns)
            for p in sorted(root.rglob("*")) if p.is_file()}


def copy_plugin(name: str, folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    return Path(shutil.copy(TEST_PLUGINS / name, folder / name))


def finished_metrics(results: Path) -> dict[str, pd.DataFrame]:
    """run_id -> metric rows (deterministic metrics only) of every finished run."""
    out = {}
    for folder, man in iter_manifests(results):
        if man["status"] == "finished":
            df = pd.read_parquet(folder / "metrics.parquet")
            df = df[~df["metric"].isin(NONDETERMINISTIC_METRICS)]
            out[man["run_id"]] = df.sort_values("metric").reset_index(drop=True)
    return out


@pytest.fixture(scope="module", autouse=True)
def _restore_process_state(restore_process_state: None) -> None:
    """execute() runs in this process here: undo its process-wide settings afterwards
    (tests/conftest.py)."""


@pytest.fixture(scope="module")
def clean_sweep(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[PlannedRun], Any]:
    """An uninterrupted sweep of the reference methods over the tiny tasks."""
    root = tmp_path_factory.mktemp("clean") / "results"
    runs, _ = plan(load_tasks(), discover(), profile=PROFILE, tasks=TINY,
                   methods=REFERENCE, results=root)
    assert len(runs) == 4 and {r.state for r in runs} == {"todo"}
    res = sweep(runs, jobs=2)
    assert sorted(res.finished) == sorted(r.spec.run_id for r in runs), res.failed
    return root, runs, res


# ---------------------------------------------------------------------------------------------
# Seeds
# ---------------------------------------------------------------------------------------------


def test_seeds_independent_of_method_and_distinct_across_reps(tmp_path: Path) -> None:
    reg = load_tasks()
    plugins = discover()
    # The ci profile has 2 repetitions; nothing is run.
    runs, _ = plan(reg, plugins, profile="ci", tasks=TINY, methods=REFERENCE, results=tmp_path)
    assert len(runs) == 2 * 2 * 2
    by_cell: dict[tuple[str, int], dict[str, dict[str, int]]] = {}
    for r in runs:
        by_cell.setdefault((r.spec.task_id, r.spec.rep), {})[r.spec.method] = r.spec.seeds
    for (task, rep), seeds in by_cell.items():
        assert seeds["Expert"] == seeds["CFM-default"], (task, rep, seeds)
        s = seeds["Expert"]
        assert s == {"demo": derive_seed(reg.base_seed, PURPOSE_DEMO, task, 0),
                     "train": derive_seed(reg.base_seed, PURPOSE_TRAIN, task, rep),
                     "eval": derive_seed(reg.base_seed, PURPOSE_EVAL, task, rep)}
    for task in TINY:
        r0, r1 = by_cell[(task, 0)]["Expert"], by_cell[(task, 1)]["Expert"]
        assert r0["eval"] != r1["eval"] and r0["train"] != r1["train"]
        assert r0["demo"] == r1["demo"]  # one set of demonstrations per task
    assert by_cell[(TINY[0], 0)]["Expert"]["eval"] != by_cell[(TINY[1], 0)]["Expert"]["eval"]
    # Selecting a single method (or other methods) does not shift anything.
    alone, _ = plan(reg, plugins, profile="ci", tasks=[TINY[0]], methods=["CFM-default"],
                    results=tmp_path)
    assert [r.spec.seeds for r in alone] == [by_cell[(TINY[0], k)]["Expert"] for k in (0, 1)]
    # The config hash does depend on the method; run folders are per method.
    hashes = {r.spec.config_hash for r in runs}
    assert len(hashes) == len(runs)
    assert len({r.spec.run_dir for r in runs}) == len(runs)


# ---------------------------------------------------------------------------------------------
# Resume and staleness
# ---------------------------------------------------------------------------------------------


@pytest.mark.sumo
def test_resume_runs_nothing_and_leaves_files_identical(clean_sweep: Any) -> None:
    root, runs, _ = clean_sweep
    before = snapshot(root)
    assert sum(k.endswith("manifest.json") for k in before) == 4
    replanned, _ = plan(load_tasks(), discover(), profile=PROFILE, tasks=TINY,
                        methods=REFERENCE, results=root)
    assert [r.state for r in replanned] == ["cached"] * 4
    assert [r.spec.config_hash for r in replanned] == [r.spec.config_hash for r in runs]
    events: list[str] = []
    res = sweep(replanned, jobs=2, on_event=lambda e, r, m: events.append(e))
    assert res.finished == [] and res.failed == [] and len(res.cached) == 4
    assert events == ["cached"] * 4
    # The command line resumes the same way.
    proc = cli("run", "--profile", PROFILE, "--tasks", *TINY, "--methods", *REFERENCE,
               "--results", str(root), "--jobs", "2")
    assert proc.returncode == 0, proc.stderr
    assert "4 runs: 4 cached, 0 to run" in proc.stdout
    assert "0 finished, 4 cached, 0 failed" in proc.stdout
    assert snapshot(root) == before  # byte-identical, not even rewritten
    # A copy of tasks.yaml elsewhere with the same content is the same configuration.
    same, _ = plan(load_tasks(tasks_copy(root.parent / "copy")), discover(), profile=PROFILE,
                   tasks=TINY, methods=REFERENCE, results=root)
    assert [r.state for r in same] == ["cached"] * 4


@pytest.mark.sumo
def test_changed_params_plugin_file_or_task_make_runs_stale(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    plugin = copy_plugin("headway_driver.py", tmp_path / "plugins")
    results = tmp_path / "results"
    reg = load_tasks()

    def plan_one(plugins: dict[str, Any], registry: Any = reg) -> PlannedRun:
        runs, _ = plan(registry, plugins, profile=PROFILE, tasks=[TINY[0]],
                       methods=["Test-Headway"], results=results)
        assert len(runs) == 1
        return runs[0]

    plugins = discover(methods_dir=plugin.parent)
    first = plan_one(plugins)
    assert first.state == "todo"
    assert execute(first.spec)["status"] == "finished"
    assert plan_one(plugins).state == "cached"

    # 1. Parameters change (same file): stale.
    cls = plugins["Test-Headway"].cls
    with monkeypatch.context() as m:
        m.setattr(cls, "smoke", {"headway": 3.0})
        changed = plan_one(plugins)
    assert changed.state == "stale" and changed.spec.params == {"headway": 3.0}
    assert changed.spec.config_hash != first.spec.config_hash
    assert plan_one(plugins).state == "cached"

    # 2. The task entry changes: stale.
    text = DEFAULT_TASKS_PATH.read_text()
    head, tail = text.split("  tiny/trajectory-v0:\n")
    edited = head + "  tiny/trajectory-v0:\n" + tail.replace(
        "smoke: {horizon: 30, sim_steps: 150}", "smoke: {horizon: 30, sim_steps: 151}", 1)
    alt = tmp_path / "alt" / "tasks.yaml"
    alt.parent.mkdir()
    alt.write_text(edited)
    alt_reg = load_tasks(alt)
    assert alt_reg.get(TINY[0]).profile(PROFILE).sim_steps == 151
    assert plan_one(plugins, alt_reg).state == "stale"

    # 3. The plugin file changes (a comment only, same params): stale, and rerun.
    plugin.write_text(plugin.read_text() + "\n# edited\n")
    plugins2 = discover(methods_dir=plugin.parent)
    edited_run = plan_one(plugins2)
    assert edited_run.state == "stale" and edited_run.spec.params == first.spec.params
    assert edited_run.spec.plugin_hash != first.spec.plugin_hash
    res = sweep([edited_run], jobs=1)
    assert res.finished == [edited_run.spec.run_id], res.failed
    man = read_manifest(Path(edited_run.spec.run_dir))
    assert man["config_hash"] == edited_run.spec.config_hash
    # The plugin's hash: its file and the harness modules it imports (benchmark.api ...).
    assert man["plugin"]["sha256"] == _file_hash(plugin) == edited_run.spec.plugin_hash
    assert plan_one(plugins2).state == "cached"
    assert leftovers(results) == []


# ---------------------------------------------------------------------------------------------
# Failures, bad actions and timeouts
# ---------------------------------------------------------------------------------------------

FAULTY = {"raise_in_fit.py": "Test-RaiseInFit", "nan_actions.py": "Test-NaNActions",
          "out_of_range_actions.py": "Test-OutOfRange", "sleepy.py": "Test-Sleepy"}


@pytest.fixture(scope="module")
def faulty_sweep(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """One sweep with failing plugins first and a healthy run after them, in this order:

    tiny/krauss-sanity-v0 (wall_time TINY_WALL_TIME s in a tasks.yaml copy): Test-Sleepy;
    tiny/trajectory-v0 (wall_time 60 s): Test-RaiseInFit, Test-NaNActions, Test-OutOfRange,
    Expert.
    """
    base = tmp_path_factory.mktemp("faulty")
    folder = base / "plugins"
    paths = [copy_plugin(f, folder) for f in FAULTY]
    # Twice a whole Expert run here: setup must finish, so the timeout lands in fit's sleep.
    cap = calibrated_wall_time(base / "calibration", TINY_WALL_TIME)
    tasks_path = tasks_copy(base, wall_time=cap)
    reg = load_tasks(tasks_path)
    assert reg.get(TINY[1]).profile(PROFILE).wall_time == cap
    assert reg.get(TINY[0]).profile(PROFILE).wall_time == 60
    plugins = discover(extra=[str(p) for p in paths])
    results = base / "results"
    a, _ = plan(reg, plugins, profile=PROFILE, tasks=[TINY[1]], methods=["Test-Sleepy"],
                results=results)
    b, _ = plan(reg, plugins, profile=PROFILE, tasks=[TINY[0]],
                methods=["Test-RaiseInFit", "Test-NaNActions", "Test-OutOfRange", "Expert"],
                results=results)
    runs = a + b
    assert [r.spec.wall_time for r in runs] == [cap, 60, 60, 60, 60]
    t0 = time.monotonic()
    res = sweep(runs, jobs=2)
    elapsed = time.monotonic() - t0
    mans = {(r.spec.task_id, r.spec.method): read_manifest(Path(r.spec.run_dir)) for r in runs}
    return {"res": res, "runs": runs, "manifests": mans, "results": results, "reg": reg,
            "plugins": plugins, "elapsed": elapsed, "paths": paths, "cap": cap}


@pytest.mark.sumo
def test_exception_in_fit_is_recorded_and_sweep_goes_on(faulty_sweep: dict[str, Any]) -> None:
    man = faulty_sweep["manifests"][(TINY[0], "Test-RaiseInFit")]
    assert man["status"] == "failed"
    assert man["error"] == "RuntimeError: deliberate failure in fit (test plugin)"
    tb = man["traceback"]
    assert tb.startswith("Traceback") and "raise_in_fit.py" in tb and "in fit" in tb
    assert "method.fit(ctx)" in tb  # raised inside the runner's fit call
    run_dir = Path(faulty_sweep["results"]) / PROFILE / "tiny__trajectory-v0" / "Test-RaiseInFit" / "rep0"
    assert len(pd.read_parquet(run_dir / "metrics.parquet")) == 0
    res = faulty_sweep["res"]
    failed = dict(res.failed)
    assert failed[f"{PROFILE}/{TINY[0]}/Test-RaiseInFit/rep0"].startswith("RuntimeError")
    # The healthy run after the failures finished.
    assert res.finished == [f"{PROFILE}/{TINY[0]}/Expert/rep0"], res.failed
    assert len(res.failed) == 4
    # Failed runs are retried by the next sweep; finished ones are cached.
    states = {(r.spec.task_id, r.spec.method): r.state for r in plan(
        faulty_sweep["reg"], faulty_sweep["plugins"], profile=PROFILE, tasks=TINY,
        methods=list(FAULTY.values()) + ["Expert"], results=faulty_sweep["results"])[0]}
    assert states.pop((TINY[0], "Expert")) == "cached"
    assert states.pop((TINY[1], "Expert")) == "todo"
    assert set(states.values()) == {"todo", "retry"}
    assert states[(TINY[0], "Test-RaiseInFit")] == states[(TINY[1], "Test-Sleepy")] == "retry"
    assert leftovers(faulty_sweep["results"]) == []


@pytest.mark.sumo
@pytest.mark.parametrize(("method", "needle"), [
    ("Test-NaNActions", "non-finite action nan"),
    ("Test-OutOfRange", "policy returned speed 1000 m/s"),
])
def test_bad_actions_fail_the_run_naming_the_vehicle(faulty_sweep: dict[str, Any], method: str,
                                                     needle: str) -> None:
    man = faulty_sweep["manifests"][(TINY[0], method)]
    assert man["status"] == "failed"
    run_dir = Path(faulty_sweep["results"]) / PROFILE / "tiny__trajectory-v0" / method / "rep0"
    vehicle = (run_dir / "artifacts" / "poisoned.txt").read_text()
    assert vehicle
    assert man["error"].startswith("ActionError: "), man["error"]
    assert needle in man["error"]
    assert f"for vehicle {vehicle!r}" in man["error"], man["error"]
    if method == "Test-OutOfRange":
        assert "outside the action space [0, " in man["error"]
    assert "metrics" not in man


@pytest.mark.sumo
def test_timeout_is_recorded_and_sweep_goes_on(faulty_sweep: dict[str, Any]) -> None:
    man = faulty_sweep["manifests"][(TINY[1], "Test-Sleepy")]
    assert man["status"] == "timeout"
    cap = faulty_sweep["cap"]
    assert man["error"] == f"wall-time budget exceeded ({cap:g} s)"
    assert "sleepy.py" in man["traceback"]  # stopped inside fit's sleep
    assert cap <= man["wall_time"] < cap + 20  # the plugin sleeps 120 s
    # The sweep never waited out the sleep (its other four runs included).
    assert faulty_sweep["elapsed"] < SLEEPY_SECONDS
    assert faulty_sweep["manifests"][(TINY[0], "Expert")]["status"] == "finished"  # after it
    failed = dict(faulty_sweep["res"].failed)
    assert failed[f"{PROFILE}/{TINY[1]}/Test-Sleepy/rep0"].startswith("wall-time budget exceeded")


# ---------------------------------------------------------------------------------------------
# SIGKILL in the middle of a sweep
# ---------------------------------------------------------------------------------------------


def _finished_now(results: Path) -> dict[str, bytes]:
    out = {}
    for d in run_folders(results):
        p = d / "manifest.json"
        try:
            raw = p.read_bytes()
            if json.loads(raw).get("status") == "finished":
                out[str(d.relative_to(results))] = raw
        except (OSError, ValueError):
            pass
    return out


@pytest.mark.sumo
@pytest.mark.slow
def test_sigkill_mid_sweep_then_resume(tmp_path: Path, clean_sweep: Any) -> None:
    results = tmp_path / "results"
    args = ["run", "--profile", PROFILE, "--tasks", *TINY, "--methods", *REFERENCE,
            "--results", str(results), "--jobs", "1"]
    log = open(tmp_path / "killed.log", "w")
    proc = subprocess.Popen([sys.executable, "-m", "benchmark", *args], cwd=REPO, stdout=log,
                            stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 180
        # Kill while a later run is in progress (its temporary folder exists).
        while not (_finished_now(results) and leftovers(results)):
            assert proc.poll() is None, (tmp_path / "killed.log").read_text()
            assert time.monotonic() < deadline, "no run finished in time"
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        log.close()
    assert proc.returncode == -signal.SIGKILL
    time.sleep(0.2)  # let the killed workers' exits settle
    done_before = _finished_now(results)
    assert 1 <= len(done_before) < 4, f"kill landed after {len(done_before)} of 4 runs"
    assert leftovers(results), "the interrupted run left no temporary folder"

    proc2 = cli(*args)
    assert proc2.returncode == 0, proc2.stdout + proc2.stderr
    assert f"4 runs: {len(done_before)} cached, {4 - len(done_before)} to run" in proc2.stdout
    assert f"{4 - len(done_before)} finished, {len(done_before)} cached, 0 failed" in proc2.stdout
    assert "temporary folder(s) of interrupted runs" in proc2.stdout

    # Every expected run finished exactly once: one folder each, the runs finished before
    # the kill untouched (not re-executed), the others finished by the rerun.
    expected = {str(Path(r.spec.run_dir).relative_to(clean_sweep[0])) for r in clean_sweep[1]}
    assert {str(d.relative_to(results)) for d in run_folders(results)} == expected
    after = _finished_now(results)
    assert set(after) == expected
    for rel, raw in done_before.items():
        assert after[rel] == raw, f"{rel} was re-run after the kill"
    assert leftovers(results) == []
    for p in results.rglob("manifest.json"):  # every manifest (also hidden ones) is valid JSON
        assert strict_json(p)["status"] == "finished"
    # The results equal those of an uninterrupted sweep.
    got, want = finished_metrics(results), finished_metrics(clean_sweep[0])
    assert sorted(got) == sorted(want)
    for run_id in want:
        pd.testing.assert_frame_equal(got[run_id], want[run_id], check_exact=True)


# ---------------------------------------------------------------------------------------------
# Manifests and arguments
# ---------------------------------------------------------------------------------------------


@pytest.mark.sumo
def test_manifest_has_the_required_fields(clean_sweep: Any) -> None:
    root, runs, _ = clean_sweep
    reg = load_tasks()
    spec = next(r.spec for r in runs if r.spec.task_id == TINY[0] and r.spec.method == "Expert")
    man = read_manifest(Path(spec.run_dir))
    assert strict_json(Path(spec.run_dir) / "manifest.json") == man
    task = reg.get(TINY[0])
    # Resolved task and profile, parameters, seeds.
    assert man["task"] == task.model_dump(mode="json")
    assert man["task"]["profiles"]["smoke"]["horizon"] == 30  # defaults merged in
    assert man["task_config_hash"] == task.config_hash()
    assert man["resolved_profile"] == task.profile(PROFILE).model_dump(mode="json")
    assert man["params"] == spec.params == {}
    assert man["seeds"] == spec.seeds and set(man["seeds"]) == {"demo", "train", "eval"}
    assert man["rep"] == 0 and man["profile"] == PROFILE and man["method"] == "Expert"
    assert man["run_id"] == spec.run_id and man["config_hash"] == spec.config_hash
    assert man["eval_version"] == EVAL_VERSION
    # Plugin file and code versions.
    src = Path(man["plugin"]["source"])
    assert src == REPO / "methods" / "expert.py"
    # The plugin's code hash: its file and every project module it imports (the Expert row
    # uses the plugin API and the expert registry), in the order they are hashed.
    from benchmark.plugins import plugin_dependencies

    deps = plugin_dependencies(src)
    names = [d.relative_to(REPO).as_posix() for d in deps]
    assert names[0] == "methods/expert.py"
    assert {"benchmark/api.py", "benchmark/experts/__init__.py"} <= set(names)
    assert not [n for n in names[1:] if n.startswith("methods/")]
    h = hashlib.sha256()
    for d in deps:
        h.update(d.name.encode() + b"\0" + hashlib.sha256(d.read_bytes()).digest())
    assert man["plugin"]["sha256"] == h.hexdigest()
    assert isinstance(man["git_commit"], str) and man["git_commit"]
    versions = man["versions"]
    for pkg in ("python", "learnsim-bench", "numpy", "pandas", "eclipse-sumo", "libsumo"):
        assert versions.get(pkg), pkg
    assert versions["numpy"] == version("numpy")
    assert man["sumo_version"] == version("eclipse-sumo")
    # Budget actually used, status, timing, the reproducing command.
    assert man["status"] == "finished"
    assert man["wall_time"] > 0 and man["fit_time"] >= 0 and man["eval_time"] > 0
    assert man["sim_steps"] == man["sim_steps_train"] + man["sim_steps_eval"]
    assert man["sim_steps_eval"] == 30  # 30 s smoke horizon at 1 s steps
    assert man["started"] and man["finished"]
    cmd = shlex.split(man["command"])
    assert cmd[:4] == ["python", "-m", "benchmark", "run"]
    assert cmd[cmd.index("--profile") + 1] == PROFILE
    assert cmd[cmd.index("--tasks") + 1] == TINY[0]
    assert cmd[cmd.index("--methods") + 1] == "Expert"
    assert man["scenario"]["key"] and man["demonstrations"]["rows"] > 0
    assert set(man["metrics"]) >= {"rmse_position", "rmse_speed", "collisions"}
    assert "wall_time" not in man["metrics"]  # kept out of the (deterministic) metric rows
    # The metric rows agree with the manifest.
    rows = pd.read_parquet(Path(spec.run_dir) / "metrics.parquet")
    from_rows = {k: (None if math.isnan(v) else v)
                 for k, v in zip(rows["metric"], rows["value"], strict=True)}
    assert from_rows == man["metrics"]  # a NaN metric is stored as null in the manifest
    assert set(rows["seed"]) == {spec.seeds["eval"]}


@pytest.mark.parametrize("jobs", ["0", "-1"])
def test_jobs_below_one_is_refused(tmp_path: Path, jobs: str) -> None:
    results = tmp_path / "results"
    proc = cli("run", "--profile", PROFILE, "--tasks", TINY[0], "--results", str(results),
               "--jobs", jobs)
    assert proc.returncode == 2
    assert f"error: --jobs must be a whole number >= 1, got {jobs}" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not results.exists()
    with pytest.raises(ValueError, match="--jobs must be >= 1"):
        sweep([], jobs=int(jobs))


def test_prepare_task_trains_with_one_torch_thread(monkeypatch: pytest.MonkeyPatch) -> None:
    # The cached reward-optimal expert must not depend on the machine's core count: torch's
    # results change with its thread count, and prepare workers are fresh processes.
    import torch

    from benchmark.experts.reward_optimal import RewardOptimalExpert
    from benchmark.run.worker import prepare_task

    seen: list[int] = []

    def record(*args: Any, **kwargs: Any) -> None:  # stands in for the (slow) training
        seen.append(torch.get_num_threads())

    monkeypatch.setattr(RewardOptimalExpert, "demonstrations", record)
    monkeypatch.setattr(RewardOptimalExpert, "policy", record)
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        assert prepare_task(str(DEFAULT_TASKS_PATH), "tiny/reward-recovery-v0", "smoke", 1) == ""
    finally:
        torch.set_num_threads(before)
    assert seen == [1, 1]


def test_sweep_starts_runs_seed_by_seed(tmp_path: Path) -> None:
    # A sweep stopped early should leave complete single-seed tables: every cell's
    # repetition 0 starts before any repetition 1, the plan's order kept within one.
    from benchmark.run.backends import Backend, Outcome

    class Recorder(Backend):
        name = "recorder"

        def __init__(self) -> None:
            super().__init__()
            self.order: list[tuple[str, str, int]] = []
            self.pending: list[Any] = []

        @property
        def slots(self) -> int:
            return 1

        @property
        def running(self) -> int:
            return len(self.pending)

        def submit(self, spec: Any) -> None:
            self.order.append((spec.task_id, spec.method, spec.rep))
            self.pending.append(spec)

        def wait(self, timeout: float | None = None) -> list[Outcome]:
            done, self.pending = self.pending, []
            return [Outcome(s, None, reason="not executed (ordering test)") for s in done]

        def abort(self) -> None:
            self.pending = []

    runs, _ = plan(load_tasks(), discover(), profile="ci",
                   tasks=["tiny/trajectory-v0", "tiny/krauss-sanity-v0"],
                   methods=["Expert", "CFM-default"], results=tmp_path / "results")
    assert [r.spec.rep for r in runs] != sorted(r.spec.rep for r in runs)  # plan: cell by cell
    rec = Recorder()
    res = sweep(runs, backend=rec, prepare=False)
    assert len(res.failed) == len(runs) == 8
    reps = [rep for _, _, rep in rec.order]
    assert reps == sorted(reps)
    plan_order = [(r.spec.task_id, r.spec.method) for r in runs if r.spec.rep == 0]
    assert [(t, m) for t, m, rep in rec.order if rep == 0] == plan_order


def test_wall_time_scale_multiplies_the_caps_and_nothing_else(tmp_path: Path) -> None:
    """--wall-time-scale (CI on a busy machine) widens the caps; run ids, seeds and config
    hashes stay those of an unscaled plan, so scaled and unscaled runs share the cache."""
    reg, plugins = load_tasks(), discover()
    base, _ = plan(reg, plugins, profile="ci", tasks=TINY, methods=REFERENCE, results=tmp_path)
    wide, _ = plan(reg, plugins, profile="ci", tasks=TINY, methods=REFERENCE, results=tmp_path,
                   wall_time_scale=4.0)
    assert [r.spec.run_id for r in base] == [r.spec.run_id for r in wide]
    for a, b in zip(base, wide, strict=True):
        assert b.spec.wall_time == 4.0 * a.spec.wall_time == 4.0 * reg.get(
            a.spec.task_id).profile("ci").wall_time
        assert (a.spec.config_hash, a.spec.seeds) == (b.spec.config_hash, b.spec.seeds)
