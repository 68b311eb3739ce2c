"""Tests of benchmark.run.backends: the local process backend and the Ray backend.

Local: a worker that dies is recorded as failed and the sweep goes on; a worker stuck in
native code is killed from the parent side and recorded as timeout; memory per worker (its
own peak, not the runner's, and its subprocesses' peak) lands in the manifest.

Ray (``slow``; skipped with the reason where Ray is not installed): a local Ray instance that
this module starts (2 CPUs, bound to 127.0.0.1, no dashboard, no usage reporting) runs the
same tiny smoke grid as the local backend and must store byte-for-byte the same metric rows;
a Ray worker that dies, or hangs, is recorded and the others finish.

Everything runs the ``tiny`` trajectory tasks at the ``smoke`` profile into ``tmp_path``.
"""

from __future__ import annotations

import importlib.util
import os
import resource
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
from helpers import REPO, calibrated_wall_time, copy_plugins, metric_frames, tasks_copy

from benchmark.plugins import discover
from benchmark.run.backends import (
    BackendError,
    LocalBackend,
    describe_exit,
    make_backend,
)
from benchmark.run.plan import plan
from benchmark.run.spec import PlannedRun
from benchmark.run.store import read_manifest
from benchmark.run.sweep import sweep
from benchmark.tasks import load_tasks

PROFILE = "smoke"
#: The tiny trajectory tasks (tiny/* also holds reward-protocol tasks, slower and not needed).
TINY = ["tiny/trajectory-v0", "tiny/krauss-sanity-v0"]
REFERENCE = ["Expert", "CFM-default"]
#: Budget of tiny/krauss-sanity-v0 in this module's tasks.yaml copy, at least: the stuck run
#: must reach fit before it (imports and setup take seconds on a busy machine), so the
#: `wall` fixture raises it to twice a measured Expert run when the machine is slower; the
#: other runs of the sweep use the second slot meanwhile.
WALL = 12
GRACE = 3.0
#: Memory the test process holds while the local backend spawns workers (MiB).
BALLAST_MB = 1536
CHILD_MB = 600


def layout(results: Path) -> set[str]:
    """Relative paths of every file below results, except lock files."""
    return {str(p.relative_to(results)) for p in results.rglob("*")
            if p.is_file() and not p.name.endswith(".lock")}


@pytest.fixture(scope="module", autouse=True)
def _restore_process_state(restore_process_state: None) -> None:
    """execute() runs in this process here: undo its process-wide settings afterwards
    (tests/conftest.py)."""


# ---------------------------------------------------------------------------------------------
# The interface
# ---------------------------------------------------------------------------------------------


def test_make_backend_refuses_bad_combinations() -> None:
    with pytest.raises(BackendError) as info:
        make_backend("local", address="auto")
    assert str(info.value) == ("--address only applies to --backend ray; the local backend "
                               "runs on this machine")
    with pytest.raises(BackendError) as info:
        make_backend("slurm")
    assert str(info.value) == "unknown backend 'slurm'; choose one of: local, ray"
    with pytest.raises(ValueError, match=r"^--jobs must be >= 1, got 0$"):
        LocalBackend(0)
    assert make_backend("local").slots == 1 and make_backend("local", jobs=3).slots == 3


def test_exit_codes_are_described() -> None:
    assert describe_exit(-signal.SIGKILL) == "killed by SIGKILL: out of memory, or killed from outside"
    assert describe_exit(-signal.SIGSEGV) == "killed by SIGSEGV"
    assert describe_exit(3) == "exited with code 3"
    assert describe_exit(0) == "exited without returning a result"


# ---------------------------------------------------------------------------------------------
# The local backend: dead and stuck workers, memory
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def wall(tmp_path_factory: pytest.TempPathFactory) -> int:
    """The stuck runs' wall-time budget: WALL s, or twice a measured Expert run if more."""
    return calibrated_wall_time(tmp_path_factory.mktemp("calibration"), WALL)


@pytest.fixture(scope="module")
def local_faults(tmp_path_factory: pytest.TempPathFactory, wall: int) -> dict[str, Any]:
    """One local sweep, 2 jobs: a worker stuck in native code (tiny/krauss-sanity-v0, WALL s),
    a worker that SIGKILLs itself, one whose subprocess holds CHILD_MB, and Expert after them,
    all while this process holds BALLAST_MB (the workers must not report it as theirs)."""
    base = tmp_path_factory.mktemp("local")
    paths = copy_plugins(base / "plugins", "hang_in_native.py", "die_in_fit.py",
                         "memory_child.py")
    reg = load_tasks(tasks_copy(base, wall))
    plugins = discover(extra=paths)
    results = base / "results"
    a, _ = plan(reg, plugins, profile=PROFILE, tasks=[TINY[1]], methods=["Test-HangInNative"],
                results=results)
    b, _ = plan(reg, plugins, profile=PROFILE, tasks=[TINY[0]],
                methods=["Test-DieInFit", "Test-MemoryChild", "Expert"], results=results)
    ballast = bytearray(BALLAST_MB * 1024 * 1024)
    for i in range(0, len(ballast), 4096):
        ballast[i] = 1
    events: list[tuple[str, str]] = []
    try:
        res = sweep(a + b, backend=LocalBackend(2, grace=GRACE),
                    on_event=lambda e, r, m: events.append((e, r.spec.method)))
    finally:
        del ballast
    mans = {r.spec.method: read_manifest(Path(r.spec.run_dir)) for r in a + b}
    return {"res": res, "mans": mans, "runs": a + b, "reg": reg, "plugins": plugins,
            "results": results, "events": events, "wall": wall}


@pytest.mark.sumo
@pytest.mark.slow
def test_dead_worker_is_recorded_failed_and_the_sweep_goes_on(local_faults: dict[str, Any]) -> None:
    man = local_faults["mans"]["Test-DieInFit"]
    assert man["status"] == "failed"
    assert man["error"] == ("worker process died (killed by SIGKILL: out of memory, or killed "
                            "from outside) before the run could be recorded")
    assert man["failed_in"] == "worker" and man["wall_time"] > 0
    res = local_faults["res"]
    assert sorted(res.finished) == [f"{PROFILE}/{TINY[0]}/Expert/rep0",
                                    f"{PROFILE}/{TINY[0]}/Test-MemoryChild/rep0"], res.failed
    assert dict(res.failed)[f"{PROFILE}/{TINY[0]}/Test-DieInFit/rep0"] == man["error"]
    # Only the dead worker's run failed (a broken process pool used to fail its neighbours).
    assert len(res.failed) == 2
    # Recorded runs are retried by the next plan; nothing temporary is left.
    states = {r.spec.method: r.state for r in plan(
        local_faults["reg"], local_faults["plugins"], profile=PROFILE, tasks=[TINY[0]],
        methods=["Test-DieInFit", "Expert"], results=local_faults["results"])[0]}
    assert states == {"Test-DieInFit": "retry", "Expert": "cached"}
    assert not [p for p in local_faults["results"].rglob("*") if ".tmp-" in p.name]


@pytest.mark.sumo
@pytest.mark.slow
def test_worker_stuck_in_native_code_is_killed_and_recorded_as_timeout(
        local_faults: dict[str, Any]) -> None:
    wall = local_faults["wall"]
    man = local_faults["mans"]["Test-HangInNative"]
    assert man["status"] == "timeout"
    assert man["error"] == (f"wall-time budget exceeded ({wall} s); the worker did not stop "
                            f"within {GRACE:g} s more (stuck in native code?) and was killed")
    # Killed soon after budget + grace (counted from the worker's start), not after the
    # plugin's 600 s.
    assert wall + GRACE <= man["wall_time"] < wall + GRACE + 20
    assert man["max_rss_mb"] > 50  # measured just before the kill
    assert ("done", "Expert") in local_faults["events"]


@pytest.mark.sumo
@pytest.mark.slow
def test_memory_per_worker_is_its_own_and_its_subprocesses(local_faults: dict[str, Any]) -> None:
    # The runner held BALLAST_MB while spawning: getrusage(RUSAGE_SELF) in the worker would
    # have reported at least that (Linux carries the parent's peak over exec).
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 >= BALLAST_MB
    expert = local_faults["mans"]["Expert"]
    assert 50 < expert["max_rss_mb"] < BALLAST_MB - 300, expert["max_rss_mb"]
    assert expert["max_rss_children_mb"] < 200  # it starts no subprocess of note
    child = local_faults["mans"]["Test-MemoryChild"]
    assert child["status"] == "finished"
    assert child["max_rss_children_mb"] >= CHILD_MB, child
    assert child["max_rss_mb"] < BALLAST_MB - 300
    assert child["max_rss_total_mb"] >= CHILD_MB + 50  # worker and child together


# ---------------------------------------------------------------------------------------------
# Ray
# ---------------------------------------------------------------------------------------------

# Not imported here: Ray reads RAY_ENV below when it is first imported.
RAY_MISSING = "" if importlib.util.find_spec("ray") else (
    "Ray is not installed; install it with pip install 'learnsim-bench[ray]' to run the Ray "
    "backend tests")

needs_ray = pytest.mark.skipif(bool(RAY_MISSING), reason=RAY_MISSING or "ray importable")

#: Environment of the local Ray instance: every address on loopback (Ray otherwise binds to
#: the machine's first network address; this variable makes it use 127.0.0.1) and no
#: usage-stats reporting.
#: RAY_worker_niceness=0: Ray's default nice 15 starves the runs on a busy machine (what
#: benchmark.run.backends.RayBackend sets for the instances it starts).
RAY_ENV = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0",
           "RAY_worker_niceness": "0"}


@pytest.fixture(scope="module")
def ray_cluster() -> Any:
    """A local Ray instance (2 CPUs, on 127.0.0.1) for this module; yields its address."""
    if "ray" in sys.modules:  # pragma: no cover - imported before RAY_ENV could apply
        pytest.skip("ray was imported before this module could pin it to 127.0.0.1")
    os.environ.update(RAY_ENV)
    import ray

    if ray.is_initialized():  # pragma: no cover - another module left one running
        ray.shutdown()
    ctx = ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
                   object_store_memory=256 * 1024 * 1024)
    try:
        address = ctx.address_info["gcs_address"]
        assert address.startswith("127.0.0.1:"), address
        yield address
    finally:
        ray.shutdown()


@pytest.fixture(scope="module")
def local_reference(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[PlannedRun]]:
    """The tiny trajectory tasks x reference methods on the local backend."""
    results = tmp_path_factory.mktemp("local_ref") / "results"
    runs, _ = plan(load_tasks(), discover(), profile=PROFILE, tasks=TINY, methods=REFERENCE,
                   results=results)
    res = sweep(runs, jobs=2)
    assert len(res.finished) == 4, res.failed
    return results, runs


@needs_ray
@pytest.mark.sumo
@pytest.mark.slow
def test_ray_backend_stores_the_same_results_as_local(
        ray_cluster: str, local_reference: tuple[Path, list[PlannedRun]], tmp_path: Path) -> None:
    from benchmark.run.backends import RayBackend

    results = tmp_path / "results"
    runs, _ = plan(load_tasks(), discover(), profile=PROFILE, tasks=TINY, methods=REFERENCE,
                   results=results)
    assert [r.spec.seeds for r in runs] == [r.spec.seeds for r in local_reference[1]]
    backend = RayBackend()  # joins the running instance; slots = its 2 CPUs
    assert backend.slots == 2
    res = sweep(runs, backend=backend)
    assert len(res.finished) == 4 and not res.failed, res.failed
    # Same layout (same files in the same folders) and the same metric rows, exactly.
    assert layout(results) == layout(local_reference[0])
    got, want = metric_frames(results), metric_frames(local_reference[0])
    assert sorted(got) == sorted(want) and len(got) == 4
    for run_id in want:
        pd.testing.assert_frame_equal(got[run_id], want[run_id], check_exact=True)
    for r, ref in zip(runs, local_reference[1], strict=True):  # the very same bytes, even
        assert (Path(r.spec.run_dir) / "metrics.parquet").read_bytes() == \
            (Path(ref.spec.run_dir) / "metrics.parquet").read_bytes()
    # Each run had its own Ray worker process (max_calls=1).
    pids = {read_manifest(Path(r.spec.run_dir))["worker_pid"] for r in runs}
    assert len(pids) == 4 and os.getpid() not in pids


@needs_ray
@pytest.mark.sumo
@pytest.mark.slow
def test_ray_worker_that_dies_or_hangs_is_recorded_and_the_others_finish(
        ray_cluster: str, tmp_path: Path, wall: int) -> None:
    from benchmark.run.backends import RayBackend

    paths = copy_plugins(tmp_path / "plugins", "die_in_fit.py", "hang_in_native.py")
    reg = load_tasks(tasks_copy(tmp_path, wall))
    plugins = discover(extra=paths)
    results = tmp_path / "results"
    a, _ = plan(reg, plugins, profile=PROFILE, tasks=[TINY[1]], methods=["Test-HangInNative"],
                results=results)
    b, _ = plan(reg, plugins, profile=PROFILE, tasks=[TINY[0]],
                methods=["Test-DieInFit", "Expert"], results=results)
    # On Ray the hard deadline counts from submission: the grace also covers worker start-up.
    grace = 5.0
    res = sweep(a + b, backend=RayBackend(grace=grace))
    mans = {r.spec.method: read_manifest(Path(r.spec.run_dir)) for r in a + b}
    assert res.finished == [f"{PROFILE}/{TINY[0]}/Expert/rep0"], res.failed
    die = mans["Test-DieInFit"]
    assert die["status"] == "failed" and die["failed_in"] == "worker"
    assert die["error"] == (
        "Ray worker died (WorkerCrashedError: The worker died unexpectedly while executing "
        "this task. Check python-core-worker-*.log files for more information.) before the "
        "run could be recorded")
    hang = mans["Test-HangInNative"]
    assert hang["status"] == "timeout"
    # Who records the timeout is a race on Ray: the backend's hard kill, or the worker itself
    # when Ray's cancellation lets the pending (blocked) SIGALRM through first. Both are the
    # exact messages of a stopped, recorded run.
    assert hang["error"] in (
        f"wall-time budget exceeded ({wall} s); the worker did not stop within {grace:g} s "
        f"more (stuck in native code?) and was killed",
        f"wall-time budget exceeded ({wall} s)"), hang["error"]
    assert mans["Expert"]["status"] == "finished"
    states = {r.spec.method: r.state for r in plan(reg, plugins, profile=PROFILE, tasks=TINY,
                                                   methods=["Test-DieInFit", "Expert"],
                                                   results=results)[0]
              if r.spec.task_id == TINY[0]}
    assert states == {"Test-DieInFit": "retry", "Expert": "cached"}


@needs_ray
@pytest.mark.sumo
@pytest.mark.slow
def test_cli_runs_on_a_ray_cluster_by_address(
        ray_cluster: str, local_reference: tuple[Path, list[PlannedRun]], tmp_path: Path) -> None:
    results = tmp_path / "results"
    env = {**os.environ, **RAY_ENV}
    env.pop("RAY_ADDRESS", None)
    proc = subprocess.run(
        [sys.executable, "-m", "benchmark", "run", "--profile", PROFILE, "--tasks", TINY[0],
         "--methods", "Expert", "--results", str(results), "--backend", "ray",
         "--address", ray_cluster],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert ("1 runs: 0 cached, 1 to run with 2 Ray task(s) at once on a cluster with 2 CPU(s); "
            f"results in {results}") in proc.stdout
    assert "1 finished, 0 cached, 0 failed" in proc.stdout
    got = metric_frames(results)
    rid = f"{PROFILE}/{TINY[0]}/Expert/rep0"
    pd.testing.assert_frame_equal(got[rid], metric_frames(local_reference[0])[rid],
                                  check_exact=True)
