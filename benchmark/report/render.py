"""Render aggregated results as the paper's LaTeX tables and a static HTML leaderboard site.

This module writes the files (:func:`render_all`); what goes into them is built elsewhere, in
two layers, so the site can grow without touching the templates' logic:

* *view builders* turn the data frames and metadata into small frozen dataclasses in which
  every number is already formatted and every ordering already decided:
  :mod:`benchmark.report.latex` for the paper's tables, :mod:`benchmark.report.html` for the
  site's pages, :mod:`benchmark.report.views` for what both share;
* *templates* (``templates/*.j2``) only lay those views out.

The site written by :func:`render_all` (all links relative, so it works from disk and served)::

    index.html                 overview of every task, paper-claim summary, method cards
    tasks/<task>.html          one page per task: results, compute cost, runs, figures
    tasks/<task>/*.svg         the task's figures (made by the ``figures`` callback)
    paper.html                 the paper's Tables 1-3 next to ours, and its claims checked
    table{1,2,3}_*.tex         our ceiling-control results in the layout of the paper's
                               Tables 1-3 (the paper's semantics)
    table{1,2,3}_*_direct.tex  the same layout for the direct-control tasks (beyond the paper)
    paper_vs_ours_table{N}.tex the paper's numbers beside ours (ceiling control), per table
    paper_vs_ours_table{N}_direct.tex  the same beside our direct-control results
    paper_claims.txt           one line per claim of the paper's orderings, with a verdict

Control: a task is ``ceiling`` (the paper's semantics: a policy's speed is a ceiling under
SUMO's safety layer) or ``direct`` (the speed is applied as is; a task without the key). Only
ceiling tasks make the paper's tables and its comparison; direct-control tasks go into the
``_direct`` files, written only when they have data, and never stand in for the paper's
columns, even when no ceiling task has data. The index groups its task sections by control,
ceiling first.

Determinism is a requirement: rendering the same input twice yields byte-identical files. No
clock is read (a timestamp is printed only when the caller passes one), every collection is
iterated in a sorted order, and floats are formatted with the fixed format spec of their
metric from :mod:`benchmark.metric_registry`.

Escaping: the HTML environment autoescapes every expression; the LaTeX one escapes every
expression through :func:`latex_escape` unless it is marked :class:`LatexSafe`; links built
from data are percent-quoted (see :mod:`benchmark.report.html` and
:mod:`benchmark.report.latex`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from benchmark.atomicio import atomic_write
from benchmark.report.aggregate import AGG_COLUMNS
from benchmark.report.common import (
    CONTROL_ORDER,
    MISSING,
    LatexSafe,
    format_value,
    latex_escape,
    protocol_order,
    protocol_title,
    stat_index,
    unique_slugs,
)
from benchmark.report.compare import claims_text
from benchmark.report.html import (
    TASKS_DIR,
    FigureMaker,
    FigureRef,
    Page,
    TaskFigures,
    _build_site,
    _site_tasks,
    html_environment,
)
from benchmark.report.latex import (
    LatexTableSpec,
    _build_tex_table,
    latex_environment,
    latex_tables,
)
from benchmark.report.views import TEMPLATE_DIR

__all__ = [
    "FigureRef", "latex_tables", "LatexSafe", "LatexTableSpec", "MISSING", "protocol_order",
    "protocol_title", "TaskFigures", "format_value", "html_environment", "latex_environment",
    "latex_escape", "render_all",
    # Defined in the view modules; re-exported so code that found them here keeps working.
    "FigureMaker", "TASKS_DIR", "TEMPLATE_DIR",
]

#: Columns ``render_all`` needs in the run metadata; the others are optional.
RUN_REQUIRED_COLUMNS: tuple[str, ...] = ("run_id", "task_id", "method", "rep", "status")
RUN_OPTIONAL_COLUMNS: tuple[str, ...] = (
    "wall_time", "sim_steps", "vehicle_steps", "eval_time", "manifest_path", "command", "error",
)

#: Hidden file listing what the last render wrote, so files of tasks or figures that no
#: longer exist are removed on the next render (and nothing the report did not write is).
LISTING_FILE = ".report-files"


def _check_columns(df: pd.DataFrame, required: Sequence[str], what: str) -> None:
    missing = [c for c in required if c not in df.columns]
    if missing:
        raise ValueError(
            f"render_all(): {what} is missing column(s) {', '.join(missing)}; expected "
            f"{', '.join(required)}."
        )


def _write(path: Path, text: str) -> Path:
    # Atomic (a killed or failed render leaves the previous page whole), and UTF-8 bytes
    # with "\n" line ends written as they are: the same on every OS (golden files compare
    # bytes).
    return atomic_write(path, text)


def _safe_relative(path: str) -> bool:
    """Whether a figure path stays inside its folder (relative, no ``..``, no backslash)."""
    parts = path.split("/")
    return bool(path) and not path.startswith("/") and "\\" not in path \
        and all(p not in ("", ".", "..") for p in parts)


def _prune_stale(out_dir: Path, written: Sequence[Path]) -> None:
    """Remove files the previous render listed but this one did not write.

    Only files named in the listing are ever deleted, so anything a user put into the output
    folder stays; folders emptied by the removal are removed too.
    """
    listing = out_dir / LISTING_FILE
    now = sorted({p.resolve().relative_to(out_dir.resolve()).as_posix() for p in written})
    try:
        before = [ln for ln in listing.read_text(encoding="utf-8").splitlines() if ln]
    except OSError:
        before = []
    keep = set(now)
    for rel in before:
        if rel in keep or not _safe_relative(rel):
            continue
        stale = out_dir / rel
        if stale.is_file():
            stale.unlink()
            parent = stale.parent
            while parent != out_dir and parent.is_dir() and not any(parent.iterdir()):
                parent.rmdir()
                parent = parent.parent
    _write(listing, "".join(f"{rel}\n" for rel in now))


def render_all(
    agg: pd.DataFrame,
    runs: pd.DataFrame,
    methods_meta: Mapping[str, Mapping[str, Any]],
    tasks_meta: Mapping[str, Mapping[str, Any]],
    out_dir: Path,
    *,
    title: str = "LearnSim Bench leaderboard",
    generated_at: str | None = None,
    link_prefix: str = "",
    ci: float = 0.95,
    figures: FigureMaker | None = None,
    values: Mapping[tuple[str, str, str], Mapping[int, float]] | None = None,
) -> list[Path]:
    """Write the paper's Tables 1-3 (LaTeX), the paper comparison and the HTML site.

    Each paper table is split by the tasks' ``control``: the ceiling-control tasks (the
    paper's semantics) make ``table{N}_*.tex``, the direct-control ones (beyond the paper)
    ``table{N}_*_direct.tex`` in the same layout. Either file is written only when at least
    one *available* task of its protocol and control has results; unavailable tasks of that
    protocol and control get a note in its caption. The paper comparison (``paper.html``,
    ``paper_vs_ours_table{1,2,3}.tex``, ``paper_claims.txt``) uses the ceiling-control tasks
    only and is always written: it shows the published numbers even where ours are not
    measured yet. ``paper_vs_ours_table{N}_direct.tex`` (and a section of ``paper.html``)
    compares the paper with the direct-control tasks, when they have results.

    Args:
        agg: Output of :func:`benchmark.report.aggregate`.
        runs: Run metadata, one row per run (finished and failed): ``run_id, task_id,
            method, rep, status`` and optionally ``wall_time, sim_steps, vehicle_steps,
            eval_time, manifest_path, command``.
        methods_meta: Method name -> metadata (``description, cite, notes, params,
            reference`` and optionally ``protocols``, a list of supported protocols, and
            ``order``, an integer placing the method before alphabetical order).
        tasks_meta: Task id -> metadata (``dataset, paper_name, protocol, primary,
            secondary, description, available, unavailable_reason`` and optionally
            ``paper_table``, the number of the paper table the task reproduces, and
            ``control``, ``"ceiling"`` or ``"direct"``; missing means ``"direct"``).
        out_dir: Directory to write into (created if needed).
        title: Title of the HTML pages.
        generated_at: Optional timestamp text printed in the page footer; nothing
            time-dependent is printed when it is ``None``.
        link_prefix: Prefix prepended to every ``manifest_path`` to make it relative to
            ``out_dir`` (e.g. ``"../"`` when the report lives one level below the results).
        ci: Confidence level the intervals in ``agg`` were computed with; only printed.
        figures: Optional :data:`FigureMaker` called once per task, in page order, with the
            folder ``out_dir/tasks/<task>/`` beside the task's page; the figures it returns
            are embedded in that page.
        values: Per-seed results (:func:`benchmark.report.aggregate.seed_values`), which
            the paper claims' paired tests need; without them every claim is "not
            measured".

    Returns:
        The written paths, in order: the LaTeX results tables that were rendered (per paper
        table, the ceiling one then the direct one), the three ``paper_vs_ours_table{N}.tex``
        (each followed by its ``_direct`` twin when written), ``paper_claims.txt``,
        ``index.html``, ``paper.html``, then each task page followed by its figure files.

    Raises:
        ValueError: if ``agg`` or ``runs`` lacks required columns, or a figure path leaves
            its folder.
        KeyError: if a metric is not in the metric registry.
    """
    _check_columns(agg, AGG_COLUMNS, "agg")
    _check_columns(runs, RUN_REQUIRED_COLUMNS, "runs")
    runs = runs.copy()
    for col in RUN_OPTIONAL_COLUMNS:
        if col not in runs.columns:
            runs[col] = None
    for col in ("run_id", "task_id", "method", "status"):
        runs[col] = runs[col].astype(str)

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stats = stat_index(agg)
    written: list[Path] = []

    tex_env = latex_environment()
    tex_template = tex_env.get_template("results_table.tex.j2")
    for spec in latex_tables():
        for control in CONTROL_ORDER:
            table = _build_tex_table(spec, stats, methods_meta, tasks_meta, control)
            if table is not None:
                written.append(_write(out_dir / table.filename, tex_template.render(t=table)))

    task_ids = _site_tasks(stats, runs, tasks_meta)
    page_slugs = unique_slugs(task_ids)
    task_figures: dict[str, TaskFigures] = {}
    figure_files: dict[str, list[Path]] = {}
    for t in task_ids:
        if figures is None:
            continue
        folder = out_dir / TASKS_DIR / page_slugs[t]
        made = figures(t, folder)
        for f in made.figures:
            if not _safe_relative(f.path):
                raise ValueError(f"render_all(): figure path {f.path!r} of task {t!r} must be "
                                 f"relative to its folder, without '..'")
        task_figures[t] = made
        figure_files[t] = [folder / f.path for f in made.figures]

    site = _build_site(stats, runs, methods_meta, tasks_meta, title=title,
                       generated_at=generated_at, link_prefix=link_prefix, ci=ci,
                       page_slugs=page_slugs, figures=task_figures, values=values)

    compare_template = tex_env.get_template("paper_compare.tex.j2")
    direct_of = {c.number: c for c in site.direct_comparisons}
    for comp in site.comparisons:
        written.append(_write(out_dir / comp.filename, compare_template.render(t=comp)))
        if comp.number in direct_of:
            extra = direct_of[comp.number]
            written.append(_write(out_dir / extra.filename, compare_template.render(t=extra)))
    written.append(_write(out_dir / "paper_claims.txt", claims_text(site.comparisons)))

    html_env = html_environment()
    written.append(_write(out_dir / "index.html", html_env.get_template("index.html.j2").render(
        site=site, page=Page(root="", title=title))))
    written.append(_write(out_dir / "paper.html", html_env.get_template("paper.html.j2").render(
        site=site, page=Page(root="", title=f"Paper vs reproduced - {title}"))))
    task_template = html_env.get_template("task.html.j2")
    for tv in site.tasks:
        written.append(_write(out_dir / tv.page, task_template.render(
            site=site, task=tv, page=Page(root="../", title=f"{tv.task_id} - {title}"))))
        written += figure_files.get(tv.task_id, [])
    _prune_stale(out_dir, written)
    return written

