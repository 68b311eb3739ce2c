"""``python -m benchmark doctor``: what in a results store is not a sound run, and, with
``--fix``, moving it aside so that ``run`` can redo it. Nothing is ever deleted.

Findings, by kind:

* ``damaged`` -- a run folder whose files do not check out (:func:`benchmark.run.store.check_run`:
  a missing, truncated or mistyped manifest, a metrics file that does not read back or does
  not match its recorded hash and row count, a manifest in the wrong folder). ``run``
  reruns it whether or not it is moved.
* ``stray`` -- a ``manifest.json`` outside any ``profile/task/method/repK`` folder (a copy
  left by hand): it would otherwise be mistaken for a run.
* ``orphaned`` -- what an interrupted runner left: temporary ``.repK.tmp-*`` and replaced
  ``.repK.old-*`` folders that no live runner holds. (Lock files ``.repK.lock`` are not
  findings: a free one means nothing, and every run start creates one.)
* ``stale`` -- an intact run that the current code or settings would not reproduce (its
  configuration hash differs): ``run`` reruns it; ``--fix`` leaves it in place, since it is
  a real result of other code (``report --include-stale`` shows it).

``--fix`` moves every damaged, stray and orphaned entry to
``<results>/.doctor/<UTC time>/<its path in the store>``, where it can be inspected or moved
back by hand; hidden folders are never read as runs.
"""

from __future__ import annotations

import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmark.run.store import scan, take_lock

#: Where ``--fix`` moves entries (inside the results folder, hidden).
DOCTOR_DIR = ".doctor"


@dataclass(frozen=True)
class Finding:
    """One entry of the store that is not a sound, current run.

    Attributes:
        kind: ``damaged``, ``stray``, ``orphaned`` or ``stale``.
        path: The folder or file.
        problem: What is wrong.
    """

    kind: str
    path: Path
    problem: str


def _orphans(results: Path) -> list[Finding]:
    out: list[Finding] = []
    for pattern, what in ((".rep*.tmp-*", "temporary folder of an interrupted run"),
                          (".rep*.old-*", "replaced folder left by an interrupted store")):
        for p in sorted(results.rglob(pattern)):
            if DOCTOR_DIR in p.relative_to(results).parts:
                continue
            run_dir = p.parent / p.name[1:].split(".", 1)[0]
            lock = take_lock(run_dir) if run_dir.parent.is_dir() else None
            if lock is None:
                continue  # held: a live runner owns it
            lock.close()
            out.append(Finding("orphaned", p, what))
    return out


def examine(results: Path, *, registry: Any = None, plugins: dict[str, Any] | None = None,
            profile: str | None = None) -> list[Finding]:
    """Every finding in ``results`` (``stale`` ones only if ``registry`` and ``plugins``
    are given: staleness is judged against the current code and task settings)."""
    from benchmark.run.plan import plan

    results = Path(results)
    if not results.is_dir():
        return []
    found: list[Finding] = []
    intact: dict[str, tuple[Path, dict[str, Any]]] = {}
    for entry in scan(results, profile):
        if entry.state == "ok" and entry.manifest is not None:
            intact[str(entry.folder.resolve())] = (entry.folder, entry.manifest)
        else:
            found.append(Finding(entry.state, entry.folder if entry.state == "damaged"
                                 else entry.folder / "manifest.json", entry.problem))
    found += _orphans(results)
    if registry is not None and plugins is not None and intact:
        profiles = sorted({str(m.get("profile")) for _, m in intact.values()})
        methods = sorted({str(m.get("method")) for _, m in intact.values()} & set(plugins))
        for prof in profiles:
            if not methods or prof not in ("smoke", "ci", "paper"):
                continue
            planned, _ = plan(registry, plugins, profile=prof, tasks=None, methods=methods,
                              results=results)
            for pr in planned:
                have = intact.get(str(Path(pr.spec.run_dir).resolve()))
                if have is not None and have[1].get("config_hash") != pr.spec.config_hash:
                    found.append(Finding("stale", have[0], "made by other code or settings "
                                         "than the current ones (run reruns it)"))
    return sorted(found, key=lambda f: (f.kind, str(f.path)))


def fix(results: Path, findings: list[Finding]) -> list[tuple[Finding, Path]]:
    """Move every damaged, stray and orphaned finding aside (see the module docstring).

    Returns:
        ``(finding, where it went)`` for each entry moved.
    """
    results = Path(results)
    dest_root = results / DOCTOR_DIR / time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    moved: list[tuple[Finding, Path]] = []
    for f in findings:
        if f.kind == "stale" or not f.path.exists():
            continue
        dest = dest_root / f.path.relative_to(results)
        dest.parent.mkdir(parents=True, exist_ok=True)
        if dest.exists():  # the same entry twice in one second: keep both
            dest = dest.with_name(dest.name + f".{os.getpid()}-{len(moved)}")
        shutil.move(str(f.path), str(dest))
        moved.append((f, dest))
    return moved
