"""The bad-input catalogue: every kind of bad input, one test each, with the exact message.

Other test files check many of these loosely; this file pins the full text a user sees (or
a precise regex where a value is machine-dependent), so a message can only change on
purpose. The README's Troubleshooting table lists the same cases. Lists that grow with the
project (known datasets, methods) are computed, not copied.

Registry errors use a small tasks.yaml of this file (``MINI``), so line numbers stay fixed
whatever happens to the repository's tasks.yaml. Runs go to ``tmp_path``.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import io
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from helpers import REPO, calibrated_wall_time, copy_plugins

from benchmark import scenario as scenario_mod
from benchmark.cli import main
from benchmark.datasets import DATASETS, DatasetError, get_dataset
from benchmark.demos import DemonstrationError, Demonstrations
from benchmark.env import make as make_mod
from benchmark.plugins import discover
from benchmark.run import store as store_mod
from benchmark.run import worker as worker_mod
from benchmark.run.plan import plan
from benchmark.run.store import read_manifest
from benchmark.run.worker import execute
from benchmark.tasks import known_datasets, load_tasks

PROFILE = "smoke"
#: Wall-time budget of tiny/krauss-sanity-v0 in MINI (s), and the kill grace of the faulty
#: sweep. The faulty sweep raises the budget to twice a measured Expert run if the machine is
#: busy (helpers.calibrated_wall_time): every run must reach fit before it.
WALL = 12
GRACE = 3

# Line numbers matter below: keep this text's layout, or update the expected lines.
MINI = """\
schema_version: 1
base_seed: 20210819
defaults:
  step_length: 1.0
  dynamics: {accel: 2.0, decel: 4.0}
  metrics:
    primary: [rmse_position, rmse_speed]
    secondary: [collisions]
  profiles:
    smoke: {horizon: 30, seeds: 1, sim_steps: 150, wall_time: 60}
    ci: {horizon: 60, seeds: 1, sim_steps: 300, wall_time: 60}
    paper: {horizon: 60, seeds: 1, sim_steps: 300, wall_time: 60}
tasks:
  tiny/trajectory-v0:
    dataset: tiny
    protocol: trajectory
    expert: idm
    description: "Tiny scenario, IDM expert."
  tiny/krauss-sanity-v0:
    dataset: tiny
    protocol: trajectory
    expert: krauss-sanity
    description: "Tiny scenario, Krauss expert."
    profiles:
      smoke: {horizon: 30, sim_steps: 150, wall_time: 12}
"""


def edit(old: str, new: str) -> str:
    assert MINI.count(old) == 1, f"{old!r} occurs {MINI.count(old)} times"
    return MINI.replace(old, new)


def cli_in(folder: Path, *argv: str, text: str = MINI) -> tuple[int, str, str]:
    """``python -m benchmark --tasks-file tasks.yaml ARGV`` in this process, inside folder
    (so the file is shown as ``tasks.yaml``): (exit code, stdout, stderr)."""
    (folder / "tasks.yaml").write_text(text)
    out, err = io.StringIO(), io.StringIO()
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(["--tasks-file", "tasks.yaml", *argv])
            except SystemExit as exc:  # argparse's own usage errors
                code = int(exc.code or 0)
    finally:
        os.chdir(cwd)
    return code, out.getvalue(), err.getvalue()


def only_error(code: int, out: str, err: str) -> str:
    """The single error line of a refused command (exit 2, nothing on stdout, no traceback)."""
    assert code == 2, (code, out, err)
    assert out == "" and "Traceback" not in err, (out, err)
    assert err.endswith("\n") and err.count("\n") == 1, err
    return err[:-1]


@pytest.fixture(scope="module", autouse=True)
def _restore_process_state(restore_process_state: None) -> None:
    """execute() runs in this process here: undo its process-wide settings afterwards
    (tests/conftest.py)."""


# ---------------------------------------------------------------------------------------------
# The task registry
# ---------------------------------------------------------------------------------------------


def test_malformed_yaml_names_line_and_column(tmp_path: Path) -> None:
    msg = only_error(*cli_in(tmp_path, "validate", text=edit("    expert: idm\n",
                                                              "    expert: [idm\n")))
    assert msg == ("error: tasks.yaml:18:16: malformed YAML: expected ',' or ']', but got ':' "
                   "(while parsing a flow sequence that started at line 17, column 13)")


def test_unknown_key_suggests_the_known_one(tmp_path: Path) -> None:
    msg = only_error(*cli_in(tmp_path, "validate", text=edit(
        "    protocol: trajectory\n    expert: idm", "    protocl: trajectory\n    expert: idm")))
    assert msg == ("error: tasks.yaml:16: tasks.tiny/trajectory-v0.protocl: unknown key "
                   "'protocl'; did you mean 'protocol'?")


def test_wrong_type_names_the_field_and_the_value(tmp_path: Path) -> None:
    msg = only_error(*cli_in(tmp_path, "validate", text=edit(
        "smoke: {horizon: 30, sim_steps: 150, wall_time: 12}",
        'smoke: {horizon: "30", sim_steps: 150, wall_time: 12}')))
    assert msg == ("error: tasks.yaml:25: tasks.tiny/krauss-sanity-v0.profiles.smoke.horizon: "
                   "expected a number, got string '30'")


def test_unknown_dataset_in_the_registry_suggests(tmp_path: Path) -> None:
    msg = only_error(*cli_in(tmp_path, "validate", text=edit(
        "    dataset: tiny\n    protocol: trajectory\n    expert: idm",
        "    dataset: tinyy\n    protocol: trajectory\n    expert: idm")))
    assert msg == ("error: tasks.yaml:15: tasks.tiny/trajectory-v0.dataset: unknown dataset "
                   f"'tinyy'; did you mean 'tiny'? Valid datasets: {', '.join(known_datasets())}")


def test_unknown_dataset_on_the_command_line_suggests(tmp_path: Path) -> None:
    msg = only_error(*cli_in(tmp_path, "scenarios", "tinyy"))
    assert msg == ("error: unknown dataset 'tinyy'. Did you mean 'tiny'? Known datasets: "
                   f"{', '.join(DATASETS)}. A dataset of your own is declared under "
                   "`datasets:` in a task file (README, \"Adding a scenario\"), or built "
                   "directly with `python -m benchmark scenarios PATH --build`.")


def test_unknown_task_suggests(tmp_path: Path) -> None:
    msg = only_error(*cli_in(tmp_path, "run", "--tasks", "tiny/trajectory-v9", "--dry-run"))
    assert msg == ("error: tasks.yaml: no task matches 'tiny/trajectory-v9'; did you mean "
                   "'tiny/trajectory-v0' or '*/trajectory-v0'? Valid tasks: tiny/trajectory-v0, "
                   "tiny/krauss-sanity-v0")


def test_unknown_method_suggests(tmp_path: Path) -> None:
    msg = only_error(*cli_in(tmp_path, "run", "--tasks", "tiny/trajectory-v0", "--methods",
                             "Expertt", "--dry-run"))
    known = ", ".join(discover())
    assert msg == f"error: unknown method 'Expertt'. Did you mean 'Expert'? Known: {known}."


# ---------------------------------------------------------------------------------------------
# Data files
# ---------------------------------------------------------------------------------------------


def test_dataset_checksum_mismatch_names_file_and_hashes(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    spec = get_dataset("tiny")
    data = tmp_path / "datasets"
    shutil.copytree(spec.path, data / spec.folder)
    flow = data / spec.folder / spec.flow
    flow.write_text(flow.read_text().replace("[", "[ ", 1))  # one byte more, still valid JSON
    got = hashlib.sha256(flow.read_bytes()).hexdigest()
    monkeypatch.setattr("benchmark.datasets.DATA_ROOT", data)
    msg = only_error(*cli_in(tmp_path, "scenarios", "tiny", "--build"))
    assert msg == (
        f"error: dataset 'tiny': checksum mismatch for {flow}: expected sha256 "
        f"{spec.sha256[spec.flow]}, got {got}. The file was changed or corrupted; restore it "
        f"from git, or if the change is intended register the new hash in "
        f"benchmark/datasets.py and document it in the PROVENANCE.md.")
    with pytest.raises(DatasetError):
        spec.verify()


def _tiny_demos(folder: Path) -> Path:
    """A small valid demonstration set saved to folder."""
    k = 6
    demos = Demonstrations(
        t=np.arange(k, dtype=float), vehicle=np.zeros(k, dtype=np.int32),
        lane=np.zeros(k, dtype=np.int32), position=np.arange(k, dtype=float),
        speed=np.ones(k), obs=np.zeros((k, 12), dtype=np.float32), action=np.ones(k),
        terminal=np.zeros(k, dtype=bool), truncated=np.zeros(k, dtype=bool),
        meta={"obs_dim": 12, "vehicle_ids": ["v0"]})
    return demos.save(folder)


def _poison_speed(folder: Path) -> None:
    """Put a NaN into the stored speeds and re-sign the file, so only validation can tell."""
    with np.load(folder / "arrays.npz") as z:
        arrays = {name: z[name].copy() for name in z.files}
    arrays["speed"][0] = np.nan
    np.savez_compressed(folder / "arrays.npz", **arrays)
    meta = json.loads((folder / "manifest.json").read_text())
    meta["arrays_sha256"] = hashlib.sha256((folder / "arrays.npz").read_bytes()).hexdigest()
    (folder / "manifest.json").write_text(json.dumps(meta))


def test_demonstrations_that_fail_validation_name_the_folder_and_field(tmp_path: Path) -> None:
    folder = _tiny_demos(tmp_path / "demos")
    _poison_speed(folder)
    with pytest.raises(DemonstrationError) as info:
        Demonstrations.load(folder)
    assert str(info.value) == f"{folder}: field 'speed' contains NaN or inf"
    # A truncated file fails its checksum first.
    raw = (folder / "arrays.npz").read_bytes()
    (folder / "arrays.npz").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(DemonstrationError) as info:
        Demonstrations.load(folder)
    assert str(info.value) == (
        f"{folder / 'arrays.npz'}: sha256 does not match the manifest's arrays_sha256; the file "
        f"is corrupt or was edited. Delete the folder and rebuild it.")


def _spec(tmp_path: Path, task: str = "tiny/trajectory-v0", method: str = "Expert",
          plugins: dict[str, Any] | None = None) -> Any:
    (tmp_path / "tasks.yaml").write_text(MINI)
    runs, _ = plan(load_tasks(tmp_path / "tasks.yaml"), plugins or discover(), profile=PROFILE,
                   tasks=[task], methods=[method], results=tmp_path / "results")
    assert len(runs) == 1
    return runs[0].spec


@pytest.mark.sumo
def test_invalid_cached_demonstrations_fail_the_run_saying_what_to_do(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cache = tmp_path / "cache"
    cache.mkdir()
    # Scenario builds are shared with the real cache; the demonstrations are this test's.
    (cache / "scenarios").symlink_to(scenario_mod.CACHE_ROOT / "scenarios",
                                     target_is_directory=True)
    monkeypatch.setattr(scenario_mod, "CACHE_ROOT", cache)
    make_mod.build("tiny")
    spec = _spec(tmp_path)
    assert execute(spec)["status"] == "finished"
    (folder,) = (cache / "demos").iterdir()
    _poison_speed(folder)
    man = execute(spec)
    assert man["status"] == "failed" and man["failed_in"] == "demonstrations"
    assert man["error"] == (
        f"DemonstrationError: {folder}: field 'speed' contains NaN or inf [the task's cached "
        f"demonstrations are invalid: delete that folder and rerun, they are recorded again]")
    # ... and it is so: without the folder the next run records them again and finishes.
    shutil.rmtree(folder)
    assert execute(spec)["status"] == "finished"


# ---------------------------------------------------------------------------------------------
# A SUMO network that does not load
# ---------------------------------------------------------------------------------------------

#: Cut off inside an element: not XML any more.
BROKEN_NET = '<net version="1.20">\n  <edge id="e1" from="a"\n'


def _damaged_copy(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, how: str) -> Path:
    """A private cache holding a copy of the tiny build whose network is damaged."""
    real = make_mod.build("tiny")
    cache = tmp_path / "cache"
    shutil.copytree(real.folder, cache / "scenarios" / real.folder.name)
    monkeypatch.setattr(scenario_mod, "CACHE_ROOT", cache)
    net = cache / "scenarios" / real.folder.name / "net.net.xml"
    if how == "not-xml":
        net.write_text(BROKEN_NET)
    else:  # well-formed XML that SUMO rejects: a lane shape that is not a list of positions
        text = net.read_text()
        net.write_text(text.replace('shape="', 'shape="abc ', 1))
    assert make_mod.build("tiny").net_file == net
    return net


@pytest.mark.sumo
def test_damaged_network_names_the_file_at_reset(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from xml.sax import SAXParseException

    from benchmark.env.core import TrafficSim

    net = _damaged_copy(tmp_path, monkeypatch, "not-xml")
    sim = TrafficSim(make_mod.build("tiny"), seed=1, horizon=10)
    with pytest.raises(SAXParseException) as info:
        sim.reset()
    assert str(info.value) == f"{net}:2:2: unclosed token"
    # SUMO's own words (the harness shows them where libsumo only says "Process Error").
    assert worker_mod.network_problem(net) == (
        f"Error: unexpected end of input In file '{net}' At line/column 4/1.")


@pytest.mark.sumo
@pytest.mark.parametrize("how", ["not-xml", "invalid-shape"])
def test_damaged_network_fails_the_run_with_sumos_reason(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, how: str) -> None:
    net = _damaged_copy(tmp_path, monkeypatch, how)
    man = execute(_spec(tmp_path))
    assert man["status"] == "failed" and man["failed_in"] == "demonstrations"
    if how == "not-xml":
        reason = f"Error: unexpected end of input In file '{net}' At line/column 4/1."
    else:
        # sumolib alone would say "ValueError: could not convert string to float: 'abc'".
        reason = ("Error: Attribute 'shape' in definition of lane ':intersection_1_1_0_0' is "
                  "not a valid list of positions. Error: Shape of lane ':intersection_1_1_0_0' "
                  "is broken. Can not build according edge. Error: An unknown lane "
                  "(':intersection_1_1_0_0') was tried to be set as incoming to junction "
                  "'intersection_1_1'. (and 4 more errors)")
    assert man["error"] == (
        f"ScenarioLoadError: SUMO cannot load the network {net}: {reason} The scenario build is "
        f"damaged: rebuild it with `python -m benchmark scenarios tiny --build --force`")
    assert "The above exception was the direct cause" in man["traceback"]  # original kept


# ---------------------------------------------------------------------------------------------
# Plugins that misbehave, and runs over budget: one sweep through the command line
# ---------------------------------------------------------------------------------------------

FAULTY = {"hang_in_native.py": "Test-HangInNative", "sleepy.py": "Test-Sleepy",
          "raise_in_fit.py": "Test-RaiseInFit", "nan_actions.py": "Test-NaNActions",
          "out_of_range_actions.py": "Test-OutOfRange"}


@pytest.fixture(scope="module")
def faulty_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """``run`` on tiny/krauss-sanity-v0 (wall_time WALL s, or twice a measured Expert run
    if more) with every faulty plugin, then Expert; 2 jobs, kill grace GRACE s."""
    base = tmp_path_factory.mktemp("faulty")
    paths = copy_plugins(base / "plugins", *FAULTY)
    wall = calibrated_wall_time(base / "calibration", WALL)
    budget = "smoke: {horizon: 30, sim_steps: 150, wall_time: %s}"
    text = edit(budget % WALL, budget % wall)
    results = base / "results"
    args = ["run", "--profile", PROFILE, "--tasks", "tiny/krauss-sanity-v0", "--methods",
            *FAULTY.values(), "Expert", "--results", str(results), "--jobs", "2",
            "--kill-grace", str(GRACE), *[a for p in paths for a in ("--plugin", p)]]
    code, out, err = cli_in(base, *args, text=text)
    rdir = results / PROFILE / "tiny__krauss-sanity-v0"
    mans = {m: read_manifest(rdir / m / "rep0") for m in [*FAULTY.values(), "Expert"]}
    return {"code": code, "out": out, "err": err, "mans": mans, "rdir": rdir, "wall": wall}


def _line(out: str, method: str) -> str:
    rid = f"{PROFILE}/tiny/krauss-sanity-v0/{method}/rep0"
    (line,) = [ln for ln in out.splitlines() if f" {rid}" in ln]
    return line


@pytest.mark.sumo
@pytest.mark.slow
def test_plugin_raising_in_fit_is_recorded_with_where_and_the_sweep_goes_on(
        faulty_run: dict[str, Any]) -> None:
    assert faulty_run["code"] == 0, faulty_run["err"]
    man = faulty_run["mans"]["Test-RaiseInFit"]
    assert man["status"] == "failed" and man["failed_in"] == "fit"
    assert man["error"] == "RuntimeError: deliberate failure in fit (test plugin)"
    path = faulty_run["rdir"] / "Test-RaiseInFit" / "rep0" / "manifest.json"
    assert _line(faulty_run["out"], "Test-RaiseInFit") == (
        f"  failed  {PROFILE}/tiny/krauss-sanity-v0/Test-RaiseInFit/rep0 in fit: RuntimeError: "
        f"deliberate failure in fit (test plugin) (details: {path})")
    assert faulty_run["mans"]["Expert"]["status"] == "finished"
    assert "1 finished, 0 cached, 5 failed" in faulty_run["out"]


@pytest.mark.sumo
@pytest.mark.slow
@pytest.mark.parametrize("method", ["Test-NaNActions", "Test-OutOfRange"])
def test_plugin_returning_bad_actions_names_the_vehicle_and_value(
        faulty_run: dict[str, Any], method: str) -> None:
    man = faulty_run["mans"][method]
    assert man["status"] == "failed" and man["failed_in"] == "evaluate"
    vehicle = (faulty_run["rdir"] / method / "rep0" / "artifacts" / "poisoned.txt").read_text()
    if method == "Test-NaNActions":
        assert man["error"] == (f"ActionError: policy returned a non-finite action nan for "
                                f"vehicle {vehicle!r}")
    else:
        assert re.fullmatch(rf"ActionError: policy returned speed 1000 m/s for vehicle "
                            rf"{re.escape(repr(vehicle))}, outside the action space "
                            rf"\[0, \d+(\.\d+)?\]", man["error"]), man["error"]


@pytest.mark.sumo
@pytest.mark.slow
def test_run_over_its_time_budget_is_stopped_and_recorded(faulty_run: dict[str, Any]) -> None:
    wall = faulty_run["wall"]
    sleepy = faulty_run["mans"]["Test-Sleepy"]
    assert sleepy["status"] == "timeout"
    assert sleepy["error"] == f"wall-time budget exceeded ({wall} s)"
    assert wall <= sleepy["wall_time"] < wall + 10
    hang = faulty_run["mans"]["Test-HangInNative"]
    assert hang["status"] == "timeout" and hang["failed_in"] == "worker"
    assert hang["error"] == (f"wall-time budget exceeded ({wall} s); the worker did not stop "
                             f"within {GRACE} s more (stuck in native code?) and was killed")
    assert _line(faulty_run["out"], "Test-HangInNative").startswith(
        f"  timeout {PROFILE}/tiny/krauss-sanity-v0/Test-HangInNative/rep0 in worker: "
        f"wall-time budget exceeded ({wall} s); the worker did not stop")
    assert faulty_run["mans"]["Expert"]["status"] == "finished"  # the sweep went on


# ---------------------------------------------------------------------------------------------
# Disk full
# ---------------------------------------------------------------------------------------------


def _enospc(path: Any = None) -> OSError:
    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), path)


@pytest.mark.sumo
def test_disk_full_while_storing_is_recorded_and_nothing_looks_finished(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    spec = _spec(tmp_path)
    final = Path(spec.run_dir)
    real = store_mod.write_metrics
    calls = {"n": 0}

    def full_once(folder: Path, rows: list[dict[str, Any]]) -> None:
        # The disk is full while the run's results are written; removing the run's
        # temporary folder frees enough for the (small) failure record.
        calls["n"] += 1
        if calls["n"] == 1:
            (folder / "metrics.parquet").write_bytes(b"PAR1 half")  # a half-written file
            raise _enospc(str(folder / "metrics.parquet"))
        real(folder, rows)

    monkeypatch.setattr(store_mod, "write_metrics", full_once)
    man = execute(spec)
    assert man["status"] == "failed" and man["failed_in"] == "store"
    assert man["error"] == (f"disk full (No space left on device) while writing {final}; free "
                            f"space on that filesystem and rerun: this run will be retried")
    assert "metrics" not in man
    stored = read_manifest(final)
    assert stored == json.loads(json.dumps(man))  # the failure is what is on disk
    assert len(pd.read_parquet(final / "metrics.parquet")) == 0  # no half-written rows
    assert not [p for p in final.parent.iterdir() if ".tmp-" in p.name]
    (tmp_path / "tasks.yaml").write_text(MINI)
    again, _ = plan(load_tasks(tmp_path / "tasks.yaml"), discover(), profile=PROFILE,
                    tasks=["tiny/trajectory-v0"], methods=["Expert"], results=tmp_path / "results")
    assert again[0].state == "retry"


@pytest.mark.sumo
def test_disk_still_full_leaves_no_record_and_says_so(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    spec = _spec(tmp_path)
    final = Path(spec.run_dir)

    def always_full(folder: Path, rows: list[dict[str, Any]]) -> None:
        raise _enospc()

    monkeypatch.setattr(store_mod, "write_metrics", always_full)
    man = execute(spec)
    assert man["status"] == "failed" and man["stored"] is False
    assert man["error"] == (
        f"disk full (No space left on device) while writing {final}; free space on that "
        f"filesystem and rerun: this run will be retried [this failure could not be recorded "
        f"in {final} either: the disk is still full]")
    # Nothing of the run is on disk, so nothing can look finished; the next plan runs it.
    assert not final.exists()
    assert not [p for p in final.parent.iterdir() if ".tmp-" in p.name]


@pytest.mark.sumo
def test_disk_full_on_a_real_full_filesystem(tmp_path: Path) -> None:
    mnt = tmp_path / "small"
    mnt.mkdir()
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {proc.stderr.strip()}")
    try:
        (tmp_path / "tasks.yaml").write_text(MINI)
        runs, _ = plan(load_tasks(tmp_path / "tasks.yaml"), discover(), profile=PROFILE,
                       tasks=["tiny/trajectory-v0"], methods=["Expert"], results=mnt / "results")
        spec = runs[0].spec
        final = Path(spec.run_dir)
        filler = mnt / "filler"
        with contextlib.suppress(OSError), open(filler, "wb", buffering=0) as fh:
            while True:  # fill the filesystem to the last block
                fh.write(b"\0" * 4096)
        man = execute(spec)
        assert man["status"] == "failed" and man.get("stored") is False, man.get("error")
        # Where it filled up depends on the file sizes; the message is otherwise exact.
        assert re.fullmatch(
            rf"disk full \(No space left on device\) while writing {re.escape(str(mnt))}/\S+; "
            rf"free space on that filesystem and rerun: this run will be retried \[this failure "
            rf"could not be recorded in {re.escape(str(final))} either: the disk is still "
            rf"full\]", man["error"]), man["error"]
        assert not final.exists() and not list(final.parent.glob(".*.tmp-*"))
        filler.unlink()  # space again: the rerun finishes
        assert execute(spec)["status"] == "finished"
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


# ---------------------------------------------------------------------------------------------
# Command-line values
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("value", "shown"), [("0", "0"), ("-1", "-1"), ("abc", "'abc'"),
                                              ("1.5", "'1.5'")])
def test_invalid_jobs_is_refused(tmp_path: Path, value: str, shown: str) -> None:
    results = tmp_path / "results"
    msg = only_error(*cli_in(tmp_path, "run", "--tasks", "tiny/trajectory-v0", "--jobs", value,
                             "--results", str(results)))
    assert msg == f"error: --jobs must be a whole number >= 1, got {shown}"
    assert not results.exists()


def test_invalid_workers_and_kill_grace_are_refused(tmp_path: Path) -> None:
    assert only_error(*cli_in(tmp_path, "run", "--workers", "0")) == (
        "error: --workers must be a whole number >= 1, got 0")
    assert only_error(*cli_in(tmp_path, "run", "--kill-grace", "soon")) == (
        "error: --kill-grace must be a number of seconds >= 0, got 'soon'")


def test_address_without_the_ray_backend_is_refused(tmp_path: Path) -> None:
    assert only_error(*cli_in(tmp_path, "run", "--address", "auto")) == (
        "error: --address only applies to --backend ray; the local backend runs on this "
        "machine")


def test_ray_backend_without_ray_fails_at_once_saying_what_to_install(tmp_path: Path) -> None:
    blocker = tmp_path / "no_ray"
    blocker.mkdir()
    (blocker / "ray.py").write_text("raise ImportError('ray is blocked by the test')\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(blocker), *[p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]])}
    results = tmp_path / "results"
    proc = subprocess.run([sys.executable, "-m", "benchmark", "run", "--tasks",
                           "tiny/trajectory-v0", "--backend", "ray", "--results", str(results)],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr == ("error: --backend ray needs Ray, which is not installed in this "
                           "environment (ray is blocked by the test). Install it with: pip "
                           "install 'learnsim-bench[ray]'\n")
    assert not results.exists()
