"""The results store checks itself (issue #25): a damaged, truncated, misplaced or stray file
is named, listed and repaired, never a crash and never a silent loss; reports and collect
outputs are written atomically; a report from nothing is an error.

On the toy simulation (no SUMO): one sweep of nine real runs, copied for each test.
"""

from __future__ import annotations

import json
import random
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest
from helpers import REPO, TOY_TASKS, cli, file_bytes

from benchmark.atomicio import atomic_path, atomic_write
from benchmark.plugins import discover
from benchmark.results import collect
from benchmark.run.doctor import examine, fix
from benchmark.run.plan import plan
from benchmark.run.store import check_run, scan
from benchmark.run.sweep import sweep
from benchmark.tasks import load_tasks

PROFILE = "smoke"
TASKS = ["toy/trajectory-v0", "toy/trajectory-v1", "toy/krauss-sanity-v0"]
METHODS = ["Expert", "Const-Vmax", "CFM-default"]


def _plan(results: Path) -> list[Any]:
    runs, _ = plan(load_tasks(TOY_TASKS), discover(), profile=PROFILE, tasks=TASKS,
                   methods=METHODS, results=results)
    return runs


@pytest.fixture(scope="module")
def pristine(tmp_path_factory: pytest.TempPathFactory) -> Path:
    results = tmp_path_factory.mktemp("store") / "results"
    res = sweep(_plan(results), jobs=2)
    assert len(res.finished) == 9 and not res.failed, res.failed
    return results


@pytest.fixture
def store(pristine: Path, tmp_path: Path) -> Path:
    """A private copy of the swept store."""
    dest = tmp_path / "results"
    shutil.copytree(pristine, dest)
    return dest


def _run_dir(results: Path, task: str, method: str) -> Path:
    return results / PROFILE / task.replace("/", "__") / method / "rep0"


def _states(results: Path) -> dict[str, str]:
    return {p.spec.run_id: p.state for p in _plan(results)}


# ---------------------------------------------------------------------------------------------
# A run is finished only if its files check out
# ---------------------------------------------------------------------------------------------


def test_an_intact_store_checks_out_and_records_metric_hashes(store: Path) -> None:
    entries = scan(store)
    assert len(entries) == 9 and all(e.state == "ok" for e in entries), entries
    man = entries[0].manifest
    assert man is not None and set(man["metrics_file"]) == {"rows", "sha256"}
    assert man["metrics_file"]["rows"] > 0
    assert set(_states(store).values()) == {"cached"}
    assert examine(store, registry=load_tasks(TOY_TASKS), plugins=discover()) == []


DAMAGE = {
    # name: (how to damage the Expert run of toy/trajectory-v0, the reason check_run gives)
    "empty parquet": (lambda d: (d / "metrics.parquet").write_bytes(b""),
                      "metrics.parquet does not match the sha256"),
    "garbage parquet": (lambda d: (d / "metrics.parquet").write_bytes(b"PAR1 garbage PAR1"),
                        "metrics.parquet does not match the sha256"),
    "missing parquet": (lambda d: (d / "metrics.parquet").unlink(),
                        "metrics.parquet is missing"),
    "truncated manifest": (lambda d: (d / "manifest.json").write_text(
        (d / "manifest.json").read_text()[:100]), "manifest.json is not valid JSON"),
    "manifest a list": (lambda d: (d / "manifest.json").write_text("[1, 2]"),
                        "manifest.json holds a list, not an object"),
    "rep not a number": (lambda d: _edit(d, rep="x"), "manifest.json field 'rep'"),
    "unknown status": (lambda d: _edit(d, status="great"), "manifest.json field 'status'"),
    "missing manifest": (lambda d: (d / "manifest.json").unlink(), "manifest.json is missing"),
    "wrong folder": (lambda d: _edit(d, method="Const-Vmax"),
                     "describes smoke/toy/trajectory-v0/Expert/rep0, whose folder is"),
}


def _edit(folder: Path, **fields: Any) -> None:
    man = json.loads((folder / "manifest.json").read_text())
    man.update(fields)
    (folder / "manifest.json").write_text(json.dumps(man))


@pytest.mark.parametrize("kind", list(DAMAGE))
def test_damage_is_named_listed_and_rerun(store: Path, kind: str) -> None:
    damage, reason = DAMAGE[kind]
    rdir = _run_dir(store, "toy/trajectory-v0", "Expert")
    damage(rdir)
    entry = check_run(rdir, store)
    assert entry.state == "damaged" and reason in entry.problem, entry.problem
    # run --dry-run: damaged (to be rerun), never "cached".
    states = _states(store)
    assert states["smoke/toy/trajectory-v0/Expert/rep0"] == "damaged"
    assert sum(s == "cached" for s in states.values()) == 8
    # collect: listed with the reason, the other eight intact.
    rows, runs = collect(store, PROFILE)
    bad = runs[runs["status"] == "damaged"]
    assert len(bad) == 1 and reason in bad.iloc[0]["error"]
    assert set(rows["run_id"]) == {r for r, s in states.items() if s == "cached"}
    # doctor names it; run reruns it and the store is whole again.
    (found,) = examine(store)
    assert found.kind == "damaged" and reason in found.problem
    res = sweep(_plan(store), jobs=1)
    assert res.finished == ["smoke/toy/trajectory-v0/Expert/rep0"] and len(res.cached) == 8
    assert all(e.state == "ok" for e in scan(store))


def test_a_tampered_metrics_file_is_caught_by_its_hash(store: Path) -> None:
    import pandas as pd

    rdir = _run_dir(store, "toy/trajectory-v1", "Const-Vmax")
    df = pd.read_parquet(rdir / "metrics.parquet")
    df["value"] = df["value"] * 0.5  # a better score, written as a valid parquet file
    df.to_parquet(rdir / "metrics.parquet", index=False)
    assert "does not match the sha256" in check_run(rdir, store).problem


def test_stray_manifests_are_listed_not_counted(store: Path) -> None:
    src = _run_dir(store, "toy/trajectory-v0", "Expert") / "manifest.json"
    stray = store / PROFILE / "manifest.json"
    shutil.copy(src, stray)
    kinds = {e.state for e in scan(store)}
    assert kinds == {"ok", "stray"}
    _, runs = collect(store, PROFILE)
    assert (runs["status"] == "stray").sum() == 1 and (runs["status"] == "finished").sum() == 9
    (found,) = examine(store)
    assert found.kind == "stray" and found.path == stray


def test_doctor_cli_lists_and_fix_moves_aside_without_deleting(store: Path) -> None:
    rdir = _run_dir(store, "toy/krauss-sanity-v0", "CFM-default")
    (rdir / "metrics.parquet").write_bytes(b"")
    shutil.copy(rdir / "manifest.json", store / PROFILE / "manifest.json")
    orphan = rdir.parent / ".rep0.tmp-deadbeef"
    orphan.mkdir()
    (orphan / "partial.txt").write_text("left by a killed worker")
    def files() -> dict[str, bytes]:  # lock notes are rewritten by whoever probes a lock
        return {k: v for k, v in file_bytes(store).items() if not k.endswith(".lock")}

    before = files()
    args = ["--tasks-file", str(TOY_TASKS), "doctor", "--results", str(store)]
    r = cli(*args)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "1 damaged, 1 stray, 1 orphaned, 0 stale" in r.stdout
    assert "metrics.parquet does not match the sha256" in r.stdout
    r = cli(*args, "--fix")
    assert r.returncode == 0 and "moved 3 entries aside (nothing deleted)" in r.stdout
    after = files()
    # Every byte is still there: what moved is under .doctor/<time>/ at its old path.
    moved = {k.split("/", 2)[2]: v for k, v in after.items() if k.startswith(".doctor/")}
    kept = {k: v for k, v in after.items() if not k.startswith(".doctor/")}
    assert {**kept, **moved} == before
    r = cli(*args)
    assert r.returncode == 0 and "0 damaged, 0 stray, 0 orphaned, 0 stale" in r.stdout
    assert _states(store)["smoke/toy/krauss-sanity-v0/CFM-default/rep0"] == "todo"


# ---------------------------------------------------------------------------------------------
# Atomic writes, and no report from nothing
# ---------------------------------------------------------------------------------------------


def test_a_failed_write_leaves_the_previous_file_whole(tmp_path: Path) -> None:
    target = tmp_path / "index.html"
    atomic_write(target, "good report\n")
    with pytest.raises(OSError, match="No space left"), atomic_path(target) as tmp:
        tmp.write_text("half a rep")
        raise OSError(28, "No space left on device")
    assert target.read_text() == "good report\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["index.html"]


KILLED_WRITER = textwrap.dedent("""
    import os, signal, sys
    from pathlib import Path
    from benchmark.atomicio import atomic_path
    with atomic_path(Path(sys.argv[1])) as tmp:
        with open(tmp, "w") as fh:
            fh.write("half a rep")
            fh.flush()
            os.kill(os.getpid(), signal.SIGKILL)
""")


def test_a_writer_killed_mid_write_leaves_the_previous_file_whole(tmp_path: Path) -> None:
    target = tmp_path / "index.html"
    atomic_write(target, "good report\n")
    r = subprocess.run([sys.executable, "-c", KILLED_WRITER, str(target)], cwd=REPO)
    assert r.returncode == -signal.SIGKILL
    assert target.read_text() == "good report\n"
    atomic_write(target, "next report\n")  # the next write clears the leftover
    assert sorted(p.name for p in tmp_path.iterdir()) == ["index.html"]


def test_report_from_a_missing_or_empty_folder_is_an_error(store: Path, tmp_path: Path) -> None:
    out = tmp_path / "site"
    atomic_write(out / "index.html", "good report\n")
    common = ["--tasks-file", str(TOY_TASKS), "report", "--profile", PROFILE, "--out", str(out)]
    r = cli(*common, "--results", str(tmp_path / "typo"))
    assert r.returncode == 2 and "does not exist" in r.stderr and "--allow-empty" in r.stderr
    empty = tmp_path / "empty"
    empty.mkdir()
    r = cli(*common, "--results", str(empty))
    assert r.returncode == 2 and "holds no run of profile 'smoke'" in r.stderr
    assert (out / "index.html").read_text() == "good report\n"
    r = cli(*common, "--results", str(empty), "--allow-empty")
    assert r.returncode == 0, r.stderr


def test_collect_into_a_file_is_an_error(store: Path, tmp_path: Path) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    r = cli("collect", "--results", str(store), "--out", str(afile))
    assert r.returncode == 2 and "is a file" in r.stderr and "Traceback" not in r.stderr
    r = cli("collect", "--results", str(store), "--out", str(tmp_path / "out"))
    assert r.returncode == 0 and "9 runs (9 finished)" in r.stdout


def test_report_lists_damaged_runs_instead_of_crashing(store: Path, tmp_path: Path) -> None:
    (_run_dir(store, "toy/trajectory-v0", "Expert") / "metrics.parquet").write_bytes(b"junk")
    out = tmp_path / "site"
    r = cli("--tasks-file", str(TOY_TASKS), "report", "--profile", PROFILE, "--results",
            str(store), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "damaged" in (out / "index.html").read_text()


# ---------------------------------------------------------------------------------------------
# Random damage: everything recoverable is recovered, nothing intact is lost
# ---------------------------------------------------------------------------------------------


def _damage_at_random(results: Path, rng: random.Random) -> set[Path]:
    """Corrupt, truncate, delete or duplicate files of some runs; the run folders hit."""
    folders = sorted({p.parent for p in results.rglob("manifest.json")})
    hit: set[Path] = set()
    for folder in rng.sample(folders, 5):
        files = sorted(p for p in folder.rglob("*") if p.is_file()
                       and p.name in ("manifest.json", "metrics.parquet"))
        f = rng.choice(files)
        op = rng.choice(["corrupt", "truncate", "delete", "duplicate"])
        if op == "corrupt":
            data = bytearray(f.read_bytes())
            for _ in range(4):
                data[rng.randrange(len(data))] ^= 0xFF
            f.write_bytes(bytes(data))
        elif op == "truncate":
            f.write_bytes(f.read_bytes()[: rng.randrange(len(f.read_bytes()))])
        elif op == "delete":
            f.unlink()
        else:  # a copy of this run's file put where another run's belongs
            other = rng.choice([d for d in folders if d != folder])
            shutil.copy(f, other / f.name)
            hit.add(other)
        hit.add(folder)
    return hit


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_damage_is_recovered_and_nothing_intact_is_lost(store: Path, tmp_path: Path,
                                                               seed: int) -> None:
    rng = random.Random(seed)
    before = {p: file_bytes(p) for p in sorted({m.parent for m in store.rglob("manifest.json")})}
    _damage_at_random(store, rng)
    intact = {e.folder for e in scan(store) if e.state == "ok"}
    # doctor --fix, report, run: in that order, as a user would.
    moved = fix(store, examine(store))
    assert all(".doctor" in str(dest) for _, dest in moved)
    r = cli("--tasks-file", str(TOY_TASKS), "report", "--profile", PROFILE, "--results",
            str(store), "--out", str(tmp_path / "site"))
    assert r.returncode == 0, r.stderr
    res = sweep(_plan(store), jobs=2)
    assert not res.failed, res.failed
    # Every run is whole again, and every run that was intact was not touched.
    assert len(scan(store)) == 9 and all(e.state == "ok" for e in scan(store))
    for folder in intact:
        assert file_bytes(folder) == before[folder], folder
    assert len(res.finished) == 9 - len(intact)
