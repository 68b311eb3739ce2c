"""Crash safety of the results store: SIGKILL at random points, concurrent runners, stale locks.

* The runner is SIGKILLed at random moments of a sweep (delays drawn from a fixed-seed numpy
  Generator), three times, each time followed by a rerun; after the last rerun the store
  equals that of an uninterrupted sweep: the same metric rows, each run exactly once, nothing
  half-written, no temporary folders. Only the runner process is killed: its workers must die
  with it (they would otherwise go on writing while the rerun redoes their run).
* Two runners started at once on the same grid and folder share the work: every run ends up
  finished exactly once and none is executed twice (a test plugin appends every execution
  to a counter file under a lock).
* A lock whose holder died never blocks: the kernel drops an flock with its holder.

Runs are the ``tiny`` trajectory tasks at the ``smoke`` profile, into ``tmp_path``.
"""

from __future__ import annotations

import json
import os
import platform
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from helpers import REPO, TEST_PLUGINS, leftovers, metric_frames, run_folders, strict_json

from benchmark.plugins import discover
from benchmark.run.plan import plan
from benchmark.run.procinfo import descendants
from benchmark.run.spec import PlannedRun
from benchmark.run.store import clean_orphans, iter_manifests, lock_holder, lock_path, read_manifest
from benchmark.run.store import take_lock as _lock
from benchmark.run.sweep import sweep
from benchmark.tasks import load_tasks

PROFILE = "smoke"
TINY = ["tiny/trajectory-v0", "tiny/krauss-sanity-v0"]
REFERENCE = ["Expert", "CFM-default"]
#: Seed of the kill delays: fixed, so a failure can be replayed.
KILL_SEED = 20240611
N_KILLS = 3


# ---------------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------------


def run_args(results: Path, *extra: str, methods: list[str] = REFERENCE) -> list[str]:
    return [sys.executable, "-m", "benchmark", "run", "--profile", PROFILE, "--tasks", *TINY,
            "--methods", *methods, "--results", str(results), *extra]


def alive(pid: int) -> bool:
    """True if the process exists and is not a zombie (a dead child nobody reaped yet)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def assert_store_is_whole(results: Path, expected: set[str]) -> None:
    """Every run folder exists once, holds a complete strict-JSON finished manifest, and no
    temporary or replaced folder is left."""
    assert {str(d.relative_to(results)) for d in run_folders(results)} == expected
    assert leftovers(results) == []
    manifests = sorted(results.rglob("manifest.json"))  # hidden folders included
    assert len(manifests) == len(expected)
    for p in manifests:
        man = strict_json(p)
        assert man["status"] == "finished", (p, man.get("error"))
        assert (p.parent / "metrics.parquet").is_file()


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[PlannedRun]]:
    """An uninterrupted sweep of the grid."""
    results = tmp_path_factory.mktemp("reference") / "results"
    runs, _ = plan(load_tasks(), discover(), profile=PROFILE, tasks=TINY, methods=REFERENCE,
                   results=results)
    assert len(runs) == 4
    res = sweep(runs, jobs=2)
    assert len(res.finished) == 4, res.failed
    return results, runs


# ---------------------------------------------------------------------------------------------
# SIGKILL at random points
# ---------------------------------------------------------------------------------------------


def wait_for_line(log: Path, pattern: str, proc: subprocess.Popen[bytes], timeout: float) -> bool:
    """Wait until the runner wrote a line matching ``pattern``; False if it exited first."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if re.search(pattern, log.read_text(), re.M):
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.05)
    raise AssertionError(f"no {pattern!r} within {timeout} s: {log.read_text()}")


@pytest.mark.sumo
@pytest.mark.slow
def test_repeated_sigkill_then_rerun_equals_an_uninterrupted_sweep(
        tmp_path: Path, reference: tuple[Path, list[PlannedRun]]) -> None:
    results = tmp_path / "results"
    expected = {str(Path(r.spec.run_dir).relative_to(reference[0])) for r in reference[1]}
    rng = np.random.default_rng(KILL_SEED)
    # Seconds after the sweep started (its plan line): worker start-up, mid-run, storing,
    # between runs. A sweep of the 4 runs with 2 jobs takes ~8-15 s.
    delays = rng.uniform(0.0, 8.0, size=N_KILLS)
    killed_mid_run = 0
    for k, delay in enumerate(delays):
        log_path = tmp_path / f"killed{k}.log"
        with open(log_path, "w") as log:
            proc = subprocess.Popen(run_args(results, "--jobs", "2"), cwd=REPO, stdout=log,
                                    stderr=subprocess.STDOUT, start_new_session=True)
        try:
            if not wait_for_line(log_path, r"^4 runs: ", proc, 300):
                continue
            if k == 0:
                # The first kill lands once a run is being written (its temporary folder
                # exists), however long start-up takes on this machine: a fixed delay can fall
                # before every run or between runs. The other kills keep random delays.
                t_end = time.monotonic() + 300
                while (time.monotonic() < t_end and proc.poll() is None
                       and not [p for p in leftovers(results) if ".tmp-" in p.name]):
                    time.sleep(0.01)
            else:
                t_end = time.monotonic() + delay
                while time.monotonic() < t_end and proc.poll() is None:
                    time.sleep(0.02)
            if proc.poll() is not None:
                continue  # the sweep ended first: nothing left to interrupt
            workers = descendants(proc.pid)
            in_progress = [p for p in leftovers(results) if ".tmp-" in p.name]
            os.kill(proc.pid, signal.SIGKILL)  # the runner only, not its process group
            proc.wait(timeout=30)
            killed_mid_run += bool(in_progress)
            # Its workers die with it (PR_SET_PDEATHSIG), at once.
            t_dead = time.monotonic() + 15
            while any(alive(w) for w in workers) and time.monotonic() < t_dead:
                time.sleep(0.05)
            assert not any(alive(w) for w in workers), "a worker outlived its runner"
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        # Between kills, whatever is in place is complete: never a half-written run.
        for d in run_folders(results) if results.exists() else []:
            assert strict_json(d / "manifest.json")["status"] == "finished", d
    assert killed_mid_run >= 1, f"no kill landed while a run was being written ({delays})"

    final = subprocess.run(run_args(results, "--jobs", "2"), cwd=REPO, capture_output=True,
                           text=True, timeout=600)
    assert final.returncode == 0, final.stdout + final.stderr
    m = re.search(r"^4 runs: (\d) cached, (\d) to run", final.stdout, re.M)
    assert m, final.stdout
    cached = int(m.group(1))
    assert (f"{4 - cached} finished, {cached} cached, 0 failed, 0 locked by another runner, "
            f"0 finished by another runner") in final.stdout
    assert_store_is_whole(results, expected)
    got, want = metric_frames(results), metric_frames(reference[0])
    assert sorted(got) == sorted(want)
    for run_id in want:
        pd.testing.assert_frame_equal(got[run_id], want[run_id], check_exact=True)
        assert "wall_time" not in set(got[run_id]["metric"])  # not a metric row
    for rel in expected:  # the very same bytes, even
        assert (results / rel / "metrics.parquet").read_bytes() == \
            (reference[0] / rel / "metrics.parquet").read_bytes(), rel


# ---------------------------------------------------------------------------------------------
# Concurrent runners
# ---------------------------------------------------------------------------------------------


def counting_plugins(folder: Path, names: list[str]) -> list[str]:
    """Copies of the counting plugin, one per method name."""
    folder.mkdir(parents=True, exist_ok=True)
    src = (TEST_PLUGINS / "counting.py").read_text()
    assert src.count('name = "Test-Counting"') == 1
    out = []
    for n in names:
        p = folder / f"{n.lower().replace('-', '_')}.py"
        p.write_text(src.replace('name = "Test-Counting"', f'name = "{n}"'))
        out.append(str(p))
    return out


@pytest.mark.sumo
@pytest.mark.slow
def test_two_runners_on_one_folder_share_the_grid_and_run_nothing_twice(tmp_path: Path) -> None:
    names = ["Test-Counting-A", "Test-Counting-B"]
    plugins = counting_plugins(tmp_path / "plugins", names)
    results = tmp_path / "results"
    counter = tmp_path / "executions.txt"
    env = {**os.environ, "LEARNSIM_TEST_COUNTER": str(counter)}
    args = run_args(results, "--jobs", "1", *[a for p in plugins for a in ("--plugin", p)],
                    methods=names)
    logs = [open(tmp_path / f"runner{k}.log", "w+") for k in range(2)]
    procs = [subprocess.Popen(args, cwd=REPO, env=env, stdout=fh, stderr=subprocess.STDOUT,
                              start_new_session=True) for fh in logs]
    try:
        for p in procs:
            p.wait(timeout=600)
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
    outs = []
    for fh in logs:
        fh.seek(0)
        outs.append(fh.read())
        fh.close()
    assert [p.returncode for p in procs] == [0, 0], outs
    expected_ids = {f"{PROFILE}/{t}/{n}/rep0" for t in TINY for n in names}
    done = [set(re.findall(r"^  done    (\S+) ", out, re.M)) for out in outs]
    # The runners split the grid: each executed some runs, together all, none both.
    assert done[0] | done[1] == expected_ids, outs
    assert not done[0] & done[1], outs
    assert done[0] and done[1], f"one runner did all the work: {outs}"
    for out, mine in zip(outs, done, strict=True):
        m = re.search(r"^(\d+) finished, (\d+) cached, 0 failed, 0 locked by another runner, "
                      r"(\d+) finished by another runner", out, re.M)
        assert m, out
        assert int(m.group(1)) == len(mine)
        assert int(m.group(1)) + int(m.group(2)) + int(m.group(3)) == len(expected_ids), out
    # Every execution of a fit is in the counter file: exactly one per run.
    lines = counter.read_text().splitlines()
    cells = [tuple(ln.split()[:2]) for ln in lines]
    assert sorted(cells) == sorted({(t, n) for t in TINY for n in names}), lines
    pids = {int(ln.split()[3]) for ln in lines}
    assert len(pids) == len(lines)  # one worker process per run
    # The store is whole, and each manifest is from the worker that counted it.
    assert_store_is_whole(results, {f"{PROFILE}/{t.replace('/', '__')}/{n}/rep0"
                                    for t in TINY for n in names})
    for folder, man in iter_manifests(results):
        assert man["worker_pid"] in pids, folder


# ---------------------------------------------------------------------------------------------
# Locks
# ---------------------------------------------------------------------------------------------

_HOLDER = """
import sys, time
from pathlib import Path
from benchmark.run.store import take_lock as _lock
fh = _lock(Path(sys.argv[1]))
print("held" if fh else "busy", flush=True)
time.sleep(600)
"""


def hold_lock(run_dir: Path) -> subprocess.Popen[str]:
    """A process that takes the run's lock and keeps it until it is killed (stop it with
    :func:`release`)."""
    proc = subprocess.Popen([sys.executable, "-c", _HOLDER, str(run_dir)], cwd=REPO,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
    return proc


def release(holder: subprocess.Popen[str]) -> None:
    """Kill the lock holder and reap it, its pipe closed (an open one is a ResourceWarning)."""
    holder.kill()
    holder.wait()
    if holder.stdout is not None:
        holder.stdout.close()


def on_first(event: str, action: Callable[[], None], events: list[Any],
             delay: float) -> Callable[[str, Any, Any], None]:
    """A sweep callback that records events and runs ``action`` ``delay`` seconds after the
    first ``event``: the test acts once the sweep is known to be waiting, however long the
    sweep took to get there on a busy machine."""
    timers: list[threading.Timer] = []

    def callback(e: str, r: Any, m: Any) -> None:
        events.append((e, (m or {}).get("status")))
        if e == event and not timers:
            timers.append(threading.Timer(delay, action))
            timers[0].start()
    return callback


@pytest.mark.sumo
def test_lock_of_a_dead_holder_never_blocks(tmp_path: Path) -> None:
    results = tmp_path / "results"
    runs, _ = plan(load_tasks(), discover(), profile=PROFILE, tasks=[TINY[0]],
                   methods=["Expert"], results=results)
    run_dir = Path(runs[0].spec.run_dir)
    rid = runs[0].spec.run_id
    holder = hold_lock(run_dir)
    try:
        assert _lock(run_dir) is None  # held by a live process
        assert lock_holder(run_dir).startswith(f"pid {holder.pid} on {platform.node()} since ")
        # A temporary folder of a run that is being written is left alone by the cleanup.
        busy_tmp = run_dir.parent / f".{run_dir.name}.tmp-0123abcd"
        busy_tmp.mkdir(parents=True)
        assert clean_orphans(results) == 0 and busy_tmp.is_dir()
        # Without waiting, a sweep leaves the run to its holder and says so.
        res = sweep(runs, wait_locked=False)
        assert res.locked == [rid] and not res.finished and not res.failed
        assert not run_dir.exists()
        proc = subprocess.run([sys.executable, "-m", "benchmark", "run", "--profile", PROFILE,
                               "--tasks", TINY[0], "--methods", "Expert", "--results",
                               str(results), "--no-wait"],
                              cwd=REPO, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr
        assert re.search(
            rf"^  locked  {re.escape(rid)}: another runner holds it \(pid {holder.pid} on "
            rf"{re.escape(platform.node())} since \d{{4}}-\d\d-\d\dT\d\d:\d\d:\d\dZ\); skipped$",
            proc.stdout, re.M), proc.stdout
        assert ("0 finished, 0 cached, 0 failed, 1 locked by another runner, 0 finished by "
                "another runner") in proc.stdout
        assert ("  the locked runs are another runner's; run the same command again once it "
                "is done to pick up any it did not finish") in proc.stdout
    finally:
        release(holder)
    # The holder is dead (SIGKILL: it could not clean up). Its lock file is still on disk,
    # but the kernel dropped the flock with it: nothing is blocked.
    assert lock_path(run_dir).is_file()
    fh = _lock(run_dir)
    assert fh is not None
    fh.close()
    assert clean_orphans(results) == 1 and not busy_tmp.exists()
    res = sweep(runs)
    assert res.finished == [rid], res.failed
    assert read_manifest(run_dir)["status"] == "finished"


@pytest.mark.sumo
def test_a_sweep_waits_for_a_locked_run_and_runs_it_when_the_holder_dies(tmp_path: Path) -> None:
    results = tmp_path / "results"
    runs, _ = plan(load_tasks(), discover(), profile=PROFILE, tasks=[TINY[0]],
                   methods=["Expert"], results=results)
    run_dir = Path(runs[0].spec.run_dir)
    holder = hold_lock(run_dir)
    events: list[tuple[str, str | None]] = []
    try:
        t0 = time.monotonic()
        res = sweep(runs, on_event=on_first("locked", holder.kill, events, 2.0))
        waited = time.monotonic() - t0
    finally:
        release(holder)
    # It waited for the holder (never ran the run beside it), then ran it itself: the holder
    # died without recording anything.
    assert [e for e, _ in events] == ["locked", "start", "done"]
    assert waited >= 2.0
    assert res.finished == [runs[0].spec.run_id] and not res.locked and not res.by_other
    assert_store_is_whole(results, {str(run_dir.relative_to(results))})


@pytest.mark.sumo
def test_a_sweep_takes_a_run_another_runner_finished_while_it_waited(tmp_path: Path) -> None:
    results = tmp_path / "results"
    runs, _ = plan(load_tasks(), discover(), profile=PROFILE, tasks=[TINY[0]],
                   methods=["Expert"], results=results)
    pr = runs[0]
    run_dir = Path(pr.spec.run_dir)
    holder = hold_lock(run_dir)
    events: list[tuple[str, str | None]] = []

    def other_runner_finishes() -> None:
        # What the holder would do: store a finished run, then release the lock (by dying).
        run_dir.mkdir(parents=True)
        man = {"run_id": pr.spec.run_id, "config_hash": pr.spec.config_hash,
               "status": "finished", "metrics": {}}
        (run_dir / "manifest.json").write_text(json.dumps(man))
        holder.kill()

    try:
        res = sweep(runs, on_event=on_first("locked", other_runner_finishes, events, 1.5))
    finally:
        release(holder)
    assert events == [("locked", None), ("other", "finished")]
    assert res.by_other == [pr.spec.run_id] and not res.finished and not res.failed
    assert not leftovers(results)
