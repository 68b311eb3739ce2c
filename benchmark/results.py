"""The results store: collect stored runs into tables, and render reports from them.

Tables and the leaderboard are a pure function of the stored run folders: nothing here
trains or simulates, so ``python -m benchmark report`` (``nox -s tables``) regenerates
everything from ``results/`` alone.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pandas as pd

from benchmark.atomicio import atomic_path
from benchmark.datasets import DATASETS
from benchmark.figures import StoredRun, task_figures
from benchmark.report import aggregate, render_all
from benchmark.report.aggregate import seed_values
from benchmark.report.common import order_methods
from benchmark.report.render import TaskFigures
from benchmark.run.plan import plan, task_unavailable_reason
from benchmark.run.store import METRIC_COLUMNS, scan

RUN_COLUMNS = ["run_id", "task_id", "method", "rep", "status", "error", "wall_time",
               "sim_steps", "vehicle_steps", "manifest_path", "command", "config_hash"]


class ReportError(ValueError):
    """A report or collect that would only write something empty or misleading (e.g. from
    a results folder that does not exist); the message says what to do."""


def _get(man: dict[str, Any] | None, key: str, kind: type | tuple[type, ...], default: Any) -> Any:
    """``man[key]`` if it has type ``kind``, else ``default`` (a damaged manifest's fields
    may be anything)."""
    value = (man or {}).get(key, default)
    return value if isinstance(value, kind) and not isinstance(value, bool) else default


def collect(results: Path, profile: str | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Merge stored runs into (metric rows of finished runs, one row per run).

    Args:
        results: The results root.
        profile: Only this profile's runs (None: all).
    """
    metric_frames = []
    runs: list[dict[str, Any]] = []
    for entry in scan(results, profile):
        man, folder = entry.manifest, entry.folder
        ok = entry.state == "ok"
        # A damaged or stray entry is listed with what is wrong (status "damaged" or
        # "stray"), never dropped and never a crash: `doctor` says how to repair it.
        runs.append({
            "run_id": _get(man, "run_id", str, str(folder.relative_to(results))),
            "task_id": _get(man, "task_id", str, ""),
            "method": _get(man, "method", str, ""), "rep": _get(man, "rep", int, -1),
            "status": _get(man, "status", str, "unknown") if ok else entry.state,
            "error": _get(man, "error", str, "") if ok else entry.problem,
            "wall_time": _get(man, "wall_time", (int, float), None),
            "sim_steps": _get(man, "sim_steps", int, None),
            "vehicle_steps": _get(man, "vehicle_steps_eval", int, None),
            "manifest_path": str(folder / "manifest.json"),
            "command": _get(man, "command", str, ""),
            "config_hash": _get(man, "config_hash", str, ""),
            "profile": _get(man, "profile", str, ""),
        })
        if ok and man is not None and man.get("status") == "finished":
            metric_frames.append(pd.read_parquet(folder / "metrics.parquet"))
    rows = (pd.concat(metric_frames, ignore_index=True) if metric_frames
            else pd.DataFrame(columns=METRIC_COLUMNS))
    run_df = pd.DataFrame(runs, columns=RUN_COLUMNS + ["profile"])
    return rows, run_df.sort_values(["task_id", "method", "rep"]).reset_index(drop=True)


def drop_stale(rows: pd.DataFrame, runs: pd.DataFrame, results: Path, *, profile: str,
               registry: Any, plugins: dict[str, Any]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Mark runs the current code would not reproduce as ``stale``; keep only current metrics.

    A stored run is stale when the configuration hash the runner would give its cell today
    (task, profile, plugin file, parameters, seeds, and the harness and shared learner code
    they depend on) differs from the one in its manifest: ``python -m benchmark run`` would
    rerun it. Reporting such a run beside current ones would put numbers from different code
    (e.g. another reward definition) into one mean. Its row stays in the runs table, with
    status ``stale`` and the reason, so nothing disappears silently; runs of plugins that
    are not found now are kept as they are (there is nothing to compare them with).
    """
    if not len(runs):
        return rows, runs
    known = sorted(set(runs["method"]) & set(plugins))
    if not known:
        return rows, runs
    planned, _ = plan(registry, plugins, profile=profile, tasks=None, methods=known,
                      results=results)
    # Compared as resolved paths: the plan's run folders are absolute, a --results given
    # relative makes the collected ones relative.
    current = {str((Path(p.spec.run_dir) / "manifest.json").resolve()): p.spec.config_hash
               for p in planned}
    runs = runs.copy()
    stale = [bool(h) and st in ("finished", "failed", "timeout")
             and str(Path(mp).resolve()) in current and current[str(Path(mp).resolve())] != h
             for mp, h, st in zip(runs["manifest_path"], runs["config_hash"], runs["status"],
                                  strict=True)]
    stale_ids = set(runs.loc[stale, "run_id"])
    runs.loc[stale, "error"] = ("stale: made by other code or settings than the current ones "
                                "(python -m benchmark run reruns it)")
    runs.loc[stale, "status"] = "stale"
    if stale_ids and len(rows):
        rows = rows[~rows["run_id"].isin(stale_ids)].reset_index(drop=True)
    return rows, runs


def export_csv(results: Path, out: Path, profile: str | None = None) -> Path:
    """Write the collected metric rows as one CSV."""
    rows, _ = collect(results, profile)
    with atomic_path(out) as tmp:
        rows.sort_values(METRIC_COLUMNS[:6]).to_csv(tmp, index=False)
    return out


def report(results: Path, out_dir: Path, *, profile: str, registry: Any, plugins: dict[str, Any],
           figures: bool = True, include_stale: bool = False,
           allow_empty: bool = False) -> list[Path]:
    """Aggregate a profile's stored runs and render the LaTeX tables and the HTML site.

    Everything is read from the stored run folders (manifests, metrics, trajectories,
    diagnostics, artifacts) and the demonstration cache; nothing is simulated, so the output
    is a pure function of them and two calls write byte-identical files.

    Args:
        results: The results root.
        out_dir: The report folder (``reports/<profile>``).
        profile: Profile whose runs are reported.
        registry: The task registry.
        plugins: Discovered plugins (name -> PluginInfo).
        figures: Draw the task pages' figures (matplotlib, no SUMO needed).
        include_stale: Keep runs the current code would not reproduce in the tables
            (:func:`drop_stale`); by default they are listed as ``stale`` only.
        allow_empty: Render even if ``results`` holds no run of ``profile`` (else that is
            an error: an empty report would replace a good one, e.g. after a typo in
            ``--results``).

    Returns:
        Written paths (see :func:`benchmark.report.render_all`).

    Raises:
        ReportError: if ``results`` does not exist or holds no run of ``profile`` (unless
            ``allow_empty``).
    """
    import json

    if not allow_empty:
        if not Path(results).is_dir():
            raise ReportError(f"results folder {results} does not exist; give the folder "
                              "`run --results` wrote to (or --allow-empty for an empty report)")
    rows, runs = collect(results, profile)
    if not allow_empty and not len(runs):
        raise ReportError(f"{results} holds no run of profile {profile!r}; check --results "
                          "and --profile (or pass --allow-empty for an empty report)")
    if not include_stale:
        rows, runs = drop_stale(rows, runs, results, profile=profile, registry=registry,
                                plugins=plugins)
    out_dir.mkdir(parents=True, exist_ok=True)
    methods_meta: dict[str, dict[str, Any]] = {}
    have = set(runs["method"]) if len(runs) else set()
    for info in plugins.values():
        # Unlisted plugins (the template) appear only when they have stored runs.
        if info.available and (info.cls.listed or info.name in have):
            methods_meta[info.name] = info.meta()
    for m in sorted(set(runs["method"])):
        methods_meta.setdefault(m, {"description": "(plugin not found now)", "cite": "",
                                    "notes": "", "params": {}, "reference": False})
    tasks_meta = {}
    for t in registry.tasks.values():
        why = task_unavailable_reason(t)
        ds = DATASETS.get(t.dataset)
        tasks_meta[t.id] = {
            "dataset": t.dataset, "paper_name": ds.paper_name if ds else t.dataset,
            "protocol": t.protocol, "primary": list(t.metrics.primary),
            "secondary": list(t.metrics.secondary), "description": t.description,
            "available": not why, "unavailable_reason": why,
            "paper_table": t.paper.table if t.paper else None,
            "control": t.control,
            "test_dataset": t.test_dataset,
        }
    # Manifests are read once more for what collect() does not keep: the evaluation time
    # (vehicle-steps per second are evaluation vehicle-steps over it) and, for the figures,
    # the folders of the finished runs.
    manifests: dict[str, dict[str, Any]] = {}
    for p in runs["manifest_path"] if len(runs) else []:
        try:
            manifests[p] = json.loads(Path(p).read_text())
        except (OSError, json.JSONDecodeError):
            manifests[p] = {}
    runs = runs.copy()
    runs["eval_time"] = [manifests.get(p, {}).get("eval_time") for p in runs["manifest_path"]]
    finished: dict[str, list[Any]] = {}
    if figures:
        for r in runs.itertuples(index=False):
            if r.status == "finished":
                folder = Path(r.manifest_path).parent
                finished.setdefault(str(r.task_id), []).append(StoredRun(
                    str(r.method), int(r.rep), folder, manifests.get(r.manifest_path, {})))
    # Manifest links relative to the report folder, so the site works from disk.
    if len(runs):
        runs["manifest_path"] = [
            os.path.relpath(p, out_dir).replace(os.sep, "/") for p in runs["manifest_path"]]
    agg = aggregate(rows)

    def make_figures(task_id: str, folder: Path) -> Any:
        meta = tasks_meta.get(task_id, {})
        try:
            return task_figures(task_id, str(meta.get("protocol", "")),
                                finished.get(task_id, []), folder,
                                method_order=order_methods(methods_meta, methods_meta),
                                method_colors={m: str(v.get("color", ""))
                                               for m, v in methods_meta.items()})
        except Exception as exc:  # one unreadable run must not take the whole site down
            return TaskFigures(notes=(f"Figures could not be drawn: {type(exc).__name__}: "
                                      f"{exc}",))

    return render_all(agg, runs, methods_meta, tasks_meta, out_dir, values=seed_values(rows),
                      title=f"LearnSim Bench leaderboard ({profile} profile)",
                      figures=make_figures if figures else None)
