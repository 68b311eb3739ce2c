"""The results store: one folder per run (``profile/task/method/repK``) with its manifest and
metric rows, written atomically, failure records, the per-run ``flock`` locks that let
several runners share one store, and iteration over what is stored.

* **Atomic**: a run is written into a hidden temporary folder and renamed into place when
  complete, so an interrupted run never looks finished.
* **Locks**: a run's lock file is taken just before it starts and held until it is recorded;
  the kernel drops the lock of a runner that dies however it dies.
* **Failures** never replace a finished result of the same configuration.
* **Checked**: a run counts as finished only if its manifest parses as
  :class:`ManifestSchema`, sits in the folder its fields name, and its ``metrics.parquet``
  reads back with the row count and sha256 the manifest records (``metrics_file``). Anything
  else is *damaged* (``run`` reruns it; ``collect``, ``report`` and ``doctor`` list it with
  the reason) or *stray* (a manifest outside any run folder). :func:`scan` is that check.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import os
import platform
import shutil
import time
import uuid
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, StrictInt, ValidationError

from benchmark.run.spec import RunSpec, slug

#: Columns of every run's metrics.parquet / metrics.csv.
METRIC_COLUMNS = ["run_id", "task_id", "method", "rep", "seed", "metric", "value"]
#: Statuses a stored run may have.
STATUSES = ("finished", "failed", "timeout")


class MetricsFile(BaseModel):
    """What a manifest records of its ``metrics.parquet``, to check it reads back whole."""

    model_config = ConfigDict(extra="forbid")
    rows: StrictInt = Field(ge=0)
    sha256: str = Field(min_length=64, max_length=64)


class ManifestSchema(BaseModel):
    """The fields every stored manifest must have, with their types (others are free).

    Manifests written before ``metrics_file`` existed have none; their metrics file is then
    only checked to read back with the expected columns.
    """

    model_config = ConfigDict(extra="allow")
    run_id: str = Field(min_length=1)
    task_id: str = Field(min_length=1)
    profile: str = Field(min_length=1)
    method: str = Field(min_length=1)
    rep: StrictInt = Field(ge=0)
    status: Literal["finished", "failed", "timeout"]
    config_hash: str
    metrics_file: MetricsFile | None = None


def read_manifest(run_dir: Path) -> dict[str, Any] | None:
    """The manifest of a stored run, or None if there is none (or it is unreadable, or not
    a JSON object)."""
    p = run_dir / "manifest.json"
    try:
        man = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    return man if isinstance(man, dict) else None


@dataclass(frozen=True)
class StoredRun:
    """One entry of the results store, as :func:`scan` found it.

    Attributes:
        folder: The run folder (or, for a stray manifest, the folder that holds it).
        manifest: The parsed manifest (None if it is missing or unreadable).
        state: ``"ok"`` (intact), ``"damaged"`` (a run folder whose files do not check
            out: ``run`` reruns it) or ``"stray"`` (a manifest outside any run folder).
        problem: What is wrong, for people ("" when ok).
    """

    folder: Path
    manifest: dict[str, Any] | None
    state: str
    problem: str = ""


def file_sha256(path: Path) -> str:
    """sha256 of a file's bytes, read in blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _metrics_problem(folder: Path, man: dict[str, Any]) -> str:
    """Why a finished run's metrics file does not check out ("" if it does)."""
    path = folder / "metrics.parquet"
    if not path.is_file():
        return "metrics.parquet is missing"
    recorded = man.get("metrics_file")
    if recorded is not None:
        try:
            digest = file_sha256(path)
        except OSError as exc:
            return f"metrics.parquet cannot be read ({exc})"
        if digest != recorded["sha256"]:
            return "metrics.parquet does not match the sha256 its manifest records"
    try:
        df = pd.read_parquet(path)
    except Exception as exc:  # pyarrow's errors are many and untyped: any is damage
        return f"metrics.parquet does not read back ({type(exc).__name__}: {exc})"
    if list(df.columns) != METRIC_COLUMNS:
        return f"metrics.parquet has columns {list(df.columns)}, not {METRIC_COLUMNS}"
    if recorded is not None and len(df) != recorded["rows"]:
        return f"metrics.parquet has {len(df)} rows, its manifest records {recorded['rows']}"
    return ""


def check_run(folder: Path, results: Path | None = None) -> StoredRun:
    """Check one run folder: manifest schema, place in the store (the folder must be the
    one the manifest's own fields name), metrics file.

    Args:
        folder: The run folder (``profile/task/method/repK``).
        results: The store's root (unused: the place is checked from the folder's own last
            four parts; kept so callers can say which store they mean).
    """
    p = folder / "manifest.json"
    if not p.exists():
        return StoredRun(folder, None, "damaged", "manifest.json is missing")
    try:
        raw = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        return StoredRun(folder, None, "damaged", f"manifest.json is not valid JSON ({exc})")
    if not isinstance(raw, dict):
        return StoredRun(folder, None, "damaged",
                         f"manifest.json holds a {type(raw).__name__}, not an object")
    try:
        ManifestSchema.model_validate(raw)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(x) for x in first["loc"]) or "(top)"
        return StoredRun(folder, raw, "damaged",
                         f"manifest.json field {where!r}: {first['msg']} "
                         f"(got {first.get('input')!r})"[:300])
    want = (raw["profile"], slug(raw["task_id"]), slug(raw["method"]), f"rep{raw['rep']}")
    if folder.absolute().parts[-4:] != want:
        return StoredRun(folder, raw, "damaged",
                         f"manifest.json describes {raw['run_id']}, whose folder is "
                         f"{'/'.join(want)}, not this one")
    if raw["status"] == "finished":
        problem = _metrics_problem(folder, raw)
        if problem:
            return StoredRun(folder, raw, "damaged", problem)
    return StoredRun(folder, raw, "ok")


def _is_run_folder(rel: tuple[str, ...]) -> bool:
    """True for ``profile/task/method/repK`` (relative to the store's root)."""
    return len(rel) == 4 and rel[3].startswith("rep") and rel[3][3:].isdigit()


def scan(results: Path, profile: str | None = None) -> list[StoredRun]:
    """Every entry of the store, checked (:func:`check_run`), in sorted order: each run
    folder (``profile/task/method/repK``, with or without a manifest) and each stray
    ``manifest.json`` elsewhere. Hidden entries (temporary and old folders, ``.doctor``)
    are skipped."""
    base = results / profile if profile else results
    if not base.is_dir():
        return []
    out: list[StoredRun] = []
    seen: set[Path] = set()
    pattern = "*/*/rep*" if profile else "*/*/*/rep*"
    for rep_dir in sorted(base.glob(pattern)):
        rel = rep_dir.relative_to(results).parts
        if (rep_dir.is_dir() and _is_run_folder(rel)
                and not any(part.startswith(".") for part in rel)):
            seen.add(rep_dir)
            out.append(check_run(rep_dir, results))
    for man_path in sorted(base.rglob("manifest.json")):
        rel = man_path.relative_to(results).parts
        if any(part.startswith(".") for part in rel) or man_path.parent in seen:
            continue
        out.append(StoredRun(man_path.parent, read_manifest(man_path.parent), "stray",
                             "a manifest.json outside any run folder "
                             "(profile/task/method/repK)"))
    return sorted(out, key=lambda r: str(r.folder))


def iter_manifests(results: Path, profile: str | None = None) -> Iterable[tuple[Path, dict[str, Any]]]:
    """Every intact stored run (folder, manifest), in sorted order (:func:`scan`; damaged
    and stray entries are left out: :func:`scan` lists them)."""
    for run in scan(results, profile):
        if run.state == "ok" and run.manifest is not None:
            yield run.folder, run.manifest


def intact_finished(run_dir: Path, config_hash: str | None = None) -> dict[str, Any] | None:
    """The manifest of a finished run whose files check out (and whose configuration hash
    is ``config_hash``, if given), else None."""
    run = check_run(run_dir)
    man = run.manifest
    if run.state != "ok" or man is None or man.get("status") != "finished":
        return None
    if config_hash is not None and man.get("config_hash") != config_hash:
        return None
    return man


def _json_safe(obj: Any) -> Any:
    """``obj`` with NaN/inf floats as None (null): strict JSON has no NaN literal."""
    if isinstance(obj, float):
        return obj if obj == obj and obj not in (float("inf"), float("-inf")) else None
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_json_safe(v) for v in obj]
    return obj


def write_json(path: Path, obj: Any) -> None:
    path.write_text(json.dumps(_json_safe(obj), indent=1, sort_keys=True, default=str,
                               allow_nan=False) + "\n")


def write_metrics(folder: Path, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Write a run's metric rows (parquet and CSV) into ``folder``; returns what the
    manifest records of them (``metrics_file``: row count and the parquet's sha256)."""

    df = pd.DataFrame(rows, columns=METRIC_COLUMNS)
    df.to_parquet(folder / "metrics.parquet", index=False)
    df.to_csv(folder / "metrics.csv", index=False)
    return {"rows": len(df), "sha256": file_sha256(folder / "metrics.parquet")}


def store_run(tmp: Path, final: Path, rows: list[dict[str, Any]],
              manifest: dict[str, Any]) -> None:
    """Write metric rows (none for a failure record), then the manifest, with what it
    records of them (``metrics_file``), then move the folder into place."""
    manifest["metrics_file"] = write_metrics(tmp, rows)
    write_json(tmp / "manifest.json", manifest)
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


def is_disk_full(exc: BaseException) -> bool:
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


def record_failure(spec: RunSpec, manifest: dict[str, Any]) -> dict[str, Any]:
    """Store a failed (or timed-out) run's manifest with no metric rows, atomically.

    A finished run of the same configuration already in place is kept (and returned): a
    failure never replaces a good result.

    Raises:
        OSError: if the record cannot be written (e.g. the disk is still full).
    """
    final = Path(spec.run_dir)
    have = intact_finished(final, spec.config_hash)
    if have is not None:
        return have
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.parent / f".{final.name}.tmp-{uuid.uuid4().hex[:8]}"
    try:
        tmp.mkdir()
        store_run(tmp, final, [], manifest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return manifest


def record_failure_or_note(spec: RunSpec, manifest: dict[str, Any]) -> dict[str, Any]:
    """Store a run's failure record; returns the failure manifest, with a note when it could
    not be written or a finished result of the same configuration was kept instead."""
    try:
        kept = record_failure(spec, manifest)
    except BaseException as exc:
        why = "the disk is still full" if is_disk_full(exc) else f"{type(exc).__name__}: {exc}"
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
        why = "the disk is full" if is_disk_full(exc) else f"{type(exc).__name__}: {exc}"
        manifest["error"] += f" [this failure could not be recorded in {spec.run_dir}: {why}]"
        manifest["stored"] = False
        return manifest


def lock_path(run_dir: Path) -> Path:
    """The lock file of a run: ``.repK.lock`` beside its folder."""
    return run_dir.parent / f".{run_dir.name}.lock"


def progress_path(run_dir: Path) -> Path:
    """A running run's progress note: ``.repK.progress`` beside its folder (hidden, so the
    store's checks never see it; removed when the run is recorded)."""
    return run_dir.parent / f".{run_dir.name}.progress"


def write_progress(run_dir: Path, stage: str, fraction: float | None) -> None:
    """Note where a running run is: its stage and, in ``fit``, the fraction the method
    reported (``ctx.progress``). Best effort: a note that cannot be written is skipped, it
    must never fail the run."""
    note = {"stage": stage, "fraction": fraction, "time": time.time()}
    path = progress_path(run_dir)
    tmp = path.parent / f"{path.name}.tmp-{os.getpid()}"
    try:
        tmp.write_text(json.dumps(note))
        os.replace(tmp, path)  # readers see the old note or the new one
    except OSError:
        with contextlib.suppress(OSError):
            tmp.unlink()


def read_progress(run_dir: Path) -> tuple[str, float | None] | None:
    """``(stage, fraction)`` of a running run's progress note, or None if there is none."""
    try:
        note = json.loads(progress_path(run_dir).read_text())
        frac = note.get("fraction")
        return str(note["stage"]), (None if frac is None else float(frac))
    except (OSError, ValueError, KeyError, TypeError):
        return None


def clear_progress(run_dir: Path) -> None:
    """Remove a run's progress note (the run is recorded, or its worker is gone)."""
    with contextlib.suppress(OSError):
        progress_path(run_dir).unlink()


def take_lock(run_dir: Path) -> Any:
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
        return take_lock(run_dir)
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


def manifest_bytes(run_dir: Path) -> bytes | None:
    try:
        return (run_dir / "manifest.json").read_bytes()
    except OSError:
        return None
